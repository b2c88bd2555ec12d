"""``POST /api/training``: train a learner from pilot recordings, as a job (DESIGN.md §5).

Thin: :func:`server.learning.training.check_request` validates the request (unknown
recording → 404, non-pilot recording or absurd parameters → 422) before a job
is queued; the work runs in a worker process (:func:`server.learning.training.training_job`),
so the flight loop keeps real time. The job result is ``{"learner_id", "recordings",
"dataset_sizes", "lwr_outcomes"}``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field

from server.api.deps import SettingsDep
from server.api.routes.errors import errors
from server.api.routes.jobs import JobIdOut, JobsDep
from server.api.routes.recordings import IdItem
from server.learning.jobs import JobRequestError
from server.learning.training import check_request, training_job

router = APIRouter(prefix="/api/training", tags=["training"])


class TrainingIn(BaseModel):
    recordings: list[IdItem] | None = Field(
        default=None,
        description="pilot recording ids (omitted: every pilot recording not tagged bad)",
    )
    params: dict[str, Any] = Field(
        default_factory=dict,
        description="learner parameters (learner.airship.AirshipLearnerParams)",
    )
    preset: IdItem | None = Field(
        default=None,
        description="a learner preset saved by a sweep (GET /api/sweeps/presets); "
        "params override its fields",
    )


@router.post("", status_code=202, responses=errors(404, 422))
def start_training(body: TrainingIn, settings: SettingsDep, jobs: JobsDep) -> JobIdOut:
    """Queue a training job → ``{"job_id"}``; follow it at ``/api/jobs/{job_id}``."""
    try:
        request = check_request(settings.recordings_dir, body.recordings, body.params, body.preset)
    except JobRequestError as exc:
        raise HTTPException(exc.status, str(exc)) from None
    job = jobs.submit(
        "training",
        training_job,
        {
            "recordings_dir": str(settings.recordings_dir),
            "learners_dir": str(settings.learners_dir),
            "recording_ids": None if request.recording_ids is None else list(request.recording_ids),
            "params": request.params.as_dict(),
        },
        params={"recordings": body.recordings, "params": body.params, "preset": body.preset},
    )
    return JobIdOut(job_id=job.id)
