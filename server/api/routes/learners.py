"""``/api/learners``: the trained learners and their summaries (DESIGN.md §5).

A summary: ``id``, ``created_at``, ``recordings`` (what it was trained on),
``dataset_sizes`` and ``transitions`` per unit, ``replay_change`` (the
action-replay convergence curve, ``q-learning`` values only), ``train_s``,
``params``, and for a practised learner ``parent_id`` and ``practice``.
``POST /api/learners/{id}/practice`` starts a practice job (:mod:`server.learning.practice`).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import SettingsDep
from server.api.routes.errors import errors
from server.api.routes.jobs import JobIdOut, JobsDep
from server.api.routes.recordings import IdPath
from server.learning.jobs import JobRequestError
from server.learning.practice import check_request, practice_job
from server.learning.training import describe_learner, list_learners

router = APIRouter(prefix="/api/learners", tags=["learners"])


class LearnerOut(BaseModel):
    """A learner's summary: ``id``, then what ``learner.json`` records of it, in its
    order (``created_at``, ``recordings``, ``dataset_sizes``, ``transitions``,
    ``replay_change``, ``train_s``; a practised learner ``parent_id`` and ``practice``),
    and ``params`` (``learner.airship.AirshipLearnerParams``)."""

    model_config = ConfigDict(extra="allow")

    id: str


@router.get("")
def get_learners(settings: SettingsDep) -> list[LearnerOut]:
    """Every trained learner, oldest first."""
    return [LearnerOut.model_validate(d) for d in list_learners(settings.learners_dir)]


class ComparisonEntry(BaseModel):
    who: str = Field(description="pilot, learner or controller")
    learner_id: str | None
    return_: float = Field(alias="return", description="undiscounted return (Eq. 2.1)")
    reached: bool = Field(description="in the task's final box at the end")
    time_to_reach_s: float | None = Field(description="first time in the final box, s")
    recording_id: str | None = Field(description="null: a practice flight (not recorded)")
    flown: str = Field(description="pilot, mission, practice, before practice or controller")
    gap_fraction: float | None = Field(
        description="(R − R_pilot) / (R_controller − R_pilot): 0 the pilot, 1 the controller"
    )


class ComparisonTask(BaseModel):
    task: str
    controller: ComparisonEntry | None = Field(
        description="the tuned controller's flight of the task: the reference"
    )
    rows: list[ComparisonEntry]


@router.get("/comparison", response_model=list[ComparisonTask])
def get_comparison(settings: SettingsDep) -> list[dict[str, Any]]:
    """Each learner × task it has flown, beside the pilot's best
    (:mod:`server.learning.comparison`)."""
    from server.learning.comparison import comparison

    return comparison(settings.recordings_dir, settings.learners_dir)


@router.get("/{learner_id}", responses=errors(400, 404))
def get_learner(learner_id: IdPath, settings: SettingsDep) -> LearnerOut:
    """One learner's summary (404 if there is none)."""
    try:
        return LearnerOut.model_validate(describe_learner(settings.learners_dir, learner_id))
    except ValueError as exc:
        raise HTTPException(400, str(exc)) from None
    except FileNotFoundError:
        raise HTTPException(404, f"no learner with id {learner_id!r}") from None


class PracticeIn(BaseModel):
    task: str | dict[str, Any] = Field(description="task id or spec (DESIGN.md §5)")
    flights: int = Field(default=30, ge=1, le=200, description="practice flights, 1-200")
    seed: int = Field(default=0, ge=0, lt=2**32, description="seed of the exploration draws")
    offset: float = Field(
        default=0.15,
        gt=0.0,
        le=0.5,
        description="largest exploratory offset, fraction of each action's range, (0, 0.5]",
    )
    window_s: tuple[float, float] = Field(
        default=(2.0, 12.0), description="(shortest, longest) exploration window, s"
    )


@router.post("/{learner_id}/practice", status_code=202, responses=errors(404, 422))
def start_practice(
    learner_id: IdPath, body: PracticeIn, settings: SettingsDep, jobs: JobsDep
) -> JobIdOut:
    """Queue a practice job → ``{"job_id"}`` (404: unknown learner or task id; 422: bad
    spec or parameters); its progress ``data.curve`` is the greedy return after each
    flight, its result names the practised learner (a new one, ``parent_id`` this one)."""
    params = body.model_dump(exclude={"task"})
    try:
        check_request(settings.learners_dir, learner_id, body.task, params)
    except JobRequestError as exc:
        raise HTTPException(exc.status, str(exc)) from None
    job = jobs.submit(
        "practice",
        practice_job,
        {
            "learners_dir": str(settings.learners_dir),
            "learner_id": learner_id,
            "task": body.task,
            "params": params,
        },
        params={"learner": learner_id, **body.model_dump()},
    )
    return JobIdOut(job_id=job.id)
