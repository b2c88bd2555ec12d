"""``/api/jobs``: status, server-sent events and cancellation of jobs (DESIGN.md §5).

The work lives in :class:`server.learning.jobs.JobRunner`; the app keeps one in
``app.state.jobs``.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, Field

from server.api import rounded
from server.api.routes.errors import errors
from server.learning.jobs import Job, JobRunner, JobStatus

router = APIRouter(prefix="/api/jobs", tags=["jobs"])

#: seconds between two looks at a job while streaming its events
_EVENT_POLL_S = 0.1
#: seconds between two keep-alive comments on a quiet stream
_KEEPALIVE_S = 10.0


def get_job_runner(request: Request) -> JobRunner:
    """The app's job runner (``app.state.jobs``)."""
    runner = getattr(request.app.state, "jobs", None)
    if runner is None:
        raise HTTPException(503, "the job runner is not running")
    return runner


JobsDep = Annotated[JobRunner, Depends(get_job_runner)]


class JobIdOut(BaseModel):
    """A queued job: follow it at ``/api/jobs/{job_id}``."""

    job_id: str


class JobOut(BaseModel):
    """One job (:class:`server.learning.jobs.Job`)."""

    id: str
    kind: str = Field(description="training, mission, practice or sweep")
    status: JobStatus
    progress: float = Field(ge=0.0, le=1.0)
    message: str
    data: dict[str, Any] | None = Field(
        default=None, description="the latest structured progress (a practice job's curve)"
    )
    result: dict[str, Any] | None
    params: dict[str, Any]
    created_at: float = Field(description="epoch s")
    started_at: float | None
    finished_at: float | None


def job_or_404(jobs: JobRunner, job_id: str) -> Job:
    try:
        return jobs.get(job_id)
    except KeyError:
        raise HTTPException(404, f"no job with id {job_id!r}") from None


@router.get("")
def list_jobs(jobs: JobsDep) -> list[JobOut]:
    """Every job the server knows, oldest first."""
    return [JobOut.model_validate(j.as_dict()) for j in jobs.jobs()]


@router.get("/{job_id}", responses=errors(404))
def get_job(job_id: str, jobs: JobsDep) -> JobOut:
    """``status``, ``progress`` 0..1, ``message``, ``result`` of one job."""
    return JobOut.model_validate(job_or_404(jobs, job_id).as_dict())


@router.get("/{job_id}/events", responses=errors(404))
async def job_events(job_id: str, jobs: JobsDep, request: Request) -> StreamingResponse:
    """The job's record as server-sent events (``event: job``), one per change,
    until the job ends (the last event carries the final status), the client
    leaves or the studio stops (``app.state.stopping()``)."""
    job_or_404(jobs, job_id)

    async def stream() -> AsyncIterator[str]:
        seen = -1
        quiet_s = 0.0
        while True:
            version = jobs.version(job_id)
            job = jobs.get(job_id)
            if version != seen:
                seen = version
                quiet_s = 0.0
                yield f"event: job\ndata: {rounded.dumps(job.as_dict())}\n\n"
                if job.done:
                    return
            elif quiet_s >= _KEEPALIVE_S:
                quiet_s = 0.0
                yield ": keep-alive\n\n"
            if request.app.state.stopping() or await request.is_disconnected():
                return
            await asyncio.sleep(_EVENT_POLL_S)
            quiet_s += _EVENT_POLL_S

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


@router.delete("/{job_id}", responses=errors(404, 409))
def cancel_job(job_id: str, jobs: JobsDep) -> JobOut:
    """Cancel a queued or running job (409 if it has already ended)."""
    job_or_404(jobs, job_id)
    try:
        return JobOut.model_validate(jobs.cancel(job_id).as_dict())
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None
