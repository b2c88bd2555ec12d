"""``POST /api/missions``: a learner flies a task headless, as a job (DESIGN.md §5).

Thin: :func:`server.learning.missions.check_request` validates (unknown learner or
task id → 404, bad task spec or duration → 422); the flight runs in a worker
process (:func:`server.learning.missions.mission_job`), faster than real time, recorded
into the recordings folder with source ``learner``. Job result:
``recording_id``, ``return``, ``reached``, ``time_to_reach_s``, ``final_error``.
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
from server.learning.missions import check_request, mission_job

router = APIRouter(prefix="/api/missions", tags=["missions"])


class MissionIn(BaseModel):
    learner: IdItem = Field(description="learner id (GET /api/learners)")
    task: str | dict[str, Any] = Field(description="task id or spec (DESIGN.md §5)")
    learn: bool = Field(default=True, description="keep learning during the mission (Ch. 6.3)")
    duration_s: float | None = Field(
        default=None, ge=1.0, le=3600.0, description="flight time, s (default: the task's)"
    )


@router.post("", status_code=202, responses=errors(404, 422))
def start_mission(body: MissionIn, settings: SettingsDep, jobs: JobsDep) -> JobIdOut:
    """Queue a mission job → ``{"job_id"}``; follow it at ``/api/jobs/{job_id}``."""
    try:
        check_request(settings.learners_dir, body.learner, body.task, body.duration_s)
    except JobRequestError as exc:
        raise HTTPException(exc.status, str(exc)) from None
    job = jobs.submit(
        "mission",
        mission_job,
        {
            "learners_dir": str(settings.learners_dir),
            "recordings_dir": str(settings.recordings_dir),
            "learner_id": body.learner,
            "task": body.task,
            "learn": body.learn,
            "duration_s": body.duration_s,
        },
        params=body.model_dump(),
    )
    return JobIdOut(job_id=job.id)
