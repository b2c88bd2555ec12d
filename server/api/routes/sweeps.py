"""``POST /api/sweeps``: a sweep of learner parameters on Ray, as a job (DESIGN.md §5).

Thin: :func:`server.learning.sweeps.parse_spec` checks the spec (unknown parameter,
empty space, bad search → 422; unknown task id or recording → 404; no Ray
installed → 503) before a job is queued; the sweep runs in a job worker process
(:func:`server.learning.sweeps.sweep_job`) as a Ray driver: an embedded Ray, or
the cluster at the server's ``RAY_ADDRESS``. ``GET /api/sweeps/presets`` lists the
learner presets sweeps saved (``POST /api/training`` ``preset``).
"""

from __future__ import annotations

import importlib.util
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import SettingsDep
from server.api.routes.errors import errors
from server.api.routes.jobs import JobIdOut, JobsDep
from server.api.routes.recordings import IdItem
from server.learning.jobs import JobRequestError
from server.learning.sweeps import list_presets, parse_spec, sweep_job

router = APIRouter(prefix="/api/sweeps", tags=["sweeps"])


class SweepSpecIn(BaseModel):
    """A sweep spec's shape (DESIGN.md §8), as the OpenAPI document shows it. The body
    itself is checked by :func:`server.learning.sweeps.parse_spec` alone (the shape and
    the rules beyond it: searchable parameter names, dimension forms, a grid without
    samples), so the API and the CLI name a problem in the same words."""

    model_config = ConfigDict(extra="forbid")

    name: IdItem = Field(description="the preset the best parameters are saved as")
    space: dict[str, Any] = Field(
        min_length=1,
        description="parameter → {values: [...]}, {uniform: [lo, hi]}, {loguniform: [lo, hi]}"
        " or {int: [lo, hi]}",
    )
    tasks: list[str | dict[str, Any]] = Field(min_length=1, description="task ids or specs")
    search: Literal["grid", "random", "optuna"] = "grid"
    samples: int | None = Field(default=None, ge=1, le=1000, description="random/optuna trials")
    seed: int = Field(default=0, ge=0, lt=2**32)
    seeds: list[int] = Field(default=[0], min_length=1, description="practice seeds")
    recordings: list[IdItem] | None = None
    practice: dict[str, Any] = Field(default_factory=dict, description="flights, offset")
    compare_defaults: bool = True
    max_concurrent: int | None = Field(default=None, ge=1)


class PresetOut(BaseModel):
    """A learner preset: a sweep's best parameters."""

    name: str
    params: dict[str, Any] = Field(description="learner.airship.AirshipLearnerParams")
    practice: dict[str, Any]
    return_: float = Field(alias="return", description="the sweep's best mean return")
    defaults_return: float | None
    tasks: list[Any]
    created_at: str
    results: str = Field(description="the sweep's results folder (results.csv, results.png)")


SPEC_BODY = {
    "required": True,
    "content": {"application/json": {"schema": SweepSpecIn.model_json_schema()}},
}


@router.post(
    "",
    status_code=202,
    responses=errors(404, 422, 503),
    openapi_extra={"requestBody": SPEC_BODY},
)
def start_sweep(
    settings: SettingsDep,
    jobs: JobsDep,
    spec: Annotated[dict[str, Any], Body(description="the sweep spec (DESIGN.md §8)")],
) -> JobIdOut:
    """Queue a sweep job → ``{"job_id"}``; progress ``data`` carries the best so far."""
    try:
        parse_spec(spec, settings.recordings_dir)
    except JobRequestError as exc:
        raise HTTPException(exc.status, str(exc)) from None
    if importlib.util.find_spec("ray") is None:
        raise HTTPException(503, "sweeps need Ray: pip install 'airship-studio[sweep]'")
    job = jobs.submit(
        "sweep",
        sweep_job,
        {"recordings_dir": str(settings.recordings_dir), "spec": spec},
        params=spec,
    )
    return JobIdOut(job_id=job.id)


@router.get("/presets")
def get_presets(settings: SettingsDep) -> list[PresetOut]:
    """Every learner preset sweeps saved, by name."""
    return [PresetOut.model_validate(p) for p in list_presets(settings.recordings_dir)]
