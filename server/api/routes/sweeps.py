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
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException
from pydantic import BaseModel, Field

from server.api.deps import SettingsDep
from server.api.routes.errors import errors
from server.api.routes.jobs import JobIdOut, JobsDep
from server.learning.jobs import JobRequestError
from server.learning.sweeps import list_presets, parse_spec, sweep_job

router = APIRouter(prefix="/api/sweeps", tags=["sweeps"])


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


@router.post("", status_code=202, responses=errors(404, 422, 503))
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
