"""create_app(settings, studio) → the FastAPI app: API routers, OpenAPI at /docs, dashboard at /.

To add a resource, append its router to :data:`ROUTERS` (token-protected
when the studio listens beyond localhost); only :data:`PUBLIC_ROUTERS` are
open without the token (DESIGN.md §5).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fastapi import APIRouter, Depends, FastAPI
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline

from server.deps import require_token
from server.logs import RequestLog
from server.routes import (
    flight,
    health,
    jobs,
    learners,
    missions,
    recordings,
    replay,
    tasks,
    training,
    view,
)
from server.routes.health import package_version
from server.settings import Settings, static_dir

if TYPE_CHECKING:
    from server.studio import Studio

#: open without the token (the view checks ``?token=`` itself: iframes send no headers)
PUBLIC_ROUTERS: list[APIRouter] = [health.router, view.router]
#: everything else: one router per resource (ARCHITECTURE.md), token-protected off localhost
ROUTERS: list[APIRouter] = [
    tasks.router,
    flight.router,
    jobs.router,
    training.router,
    learners.router,
    missions.router,
    recordings.router,
    replay.router,
]


def create_app(settings: Settings, studio: Studio | None = None, **state: Any) -> FastAPI:
    """The studio's HTTP app. ``studio`` is ``None`` for an API-only app (tests);
    extra keyword arguments land in ``app.state`` (e.g. ``jobs=JobRunner(...)``)."""
    # FastAPIOffline: /docs and /redoc load Swagger UI and ReDoc from the package, no CDN
    app = FastAPIOffline(title="Airship Studio", version=package_version(),
                         description="Fly, record, train and replay the MAE Blimp (Daskiran 2016).")
    app.add_middleware(RequestLog)
    app.state.settings = settings
    app.state.studio = studio
    for key, value in state.items():
        setattr(app.state, key, value)
    for router in PUBLIC_ROUTERS:
        app.include_router(router)
    for router in ROUTERS:
        app.include_router(router, dependencies=[Depends(require_token)])
    app.mount("/", StaticFiles(directory=static_dir(), html=True), name="dashboard")
    return app
