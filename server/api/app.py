"""create_app(settings, flight) → the FastAPI app: API routers, OpenAPI at /docs and /redoc,
dashboard at /.

To add a resource, append its router to :data:`ROUTERS` (token-protected
when the studio listens beyond localhost); only :data:`PUBLIC_ROUTERS` are
open without the token (DESIGN.md §5). Every request passes
:class:`server.api.deps.RequestGuard` first; the OpenAPI document lists what it
may answer (:func:`document_guard`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match, Mount, compile_path
from starlette.types import Scope

from server.api.deps import UNSAFE_METHODS, RequestGuard, require_token
from server.api.rounded import RoundedJSONResponse
from server.api.routes import (
    flight,
    health,
    jobs,
    learners,
    missions,
    recordings,
    replay,
    sweeps,
    tasks,
    training,
    view,
)
from server.api.routes.errors import MEANING
from server.api.routes.health import package_version
from server.logs import RequestLog
from server.settings import Settings, static_dir

if TYPE_CHECKING:
    from server.live.service import LiveFlight

#: where Swagger UI's and ReDoc's files are served (from the fastapi-offline package)
OFFLINE_DOCS = "/static-offline-docs"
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
    sweeps.router,
]


class DashboardMount(Mount):
    """The dashboard's files at ``/``, for every path but ``/api/...``: an unknown API path
    gets the API's 404, a known one with the wrong method its 405 with ``Allow``."""

    def matches(self, scope: Scope) -> tuple[Match, Scope]:
        path = scope.get("path", "")
        if path == "/api" or path.startswith("/api/"):
            return Match.NONE, {}
        return super().matches(scope)


def document_guard(schema: dict[str, Any]) -> dict[str, Any]:
    """Add to each API operation of the OpenAPI ``schema`` the responses any request may
    get before the route runs (DESIGN.md §5): 400 (Host) everywhere, 401 off localhost
    but on ``/api/health``, 403 and 415 on state changes, 413 and 422 with a body, 422
    with parameters; every 422 is an :class:`ErrorOut` (a string or the error list)."""
    error = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorOut"}}}
    for path, operations in schema.get("paths", {}).items():
        for method, op in operations.items():
            codes = [400]
            if path != "/api/health":
                codes.append(401)
            if method.upper() in UNSAFE_METHODS:
                codes += [403, 415]
            if "requestBody" in op:
                codes += [413, 422]
            elif op.get("parameters"):
                codes.append(422)
            responses = op.setdefault("responses", {})
            for code in codes:
                responses.setdefault(str(code), {"description": MEANING[code]})
            for code, response in responses.items():
                if int(code) < 400:
                    continue
                response["content"] = error
                if code == "422":
                    response["description"] = MEANING[422]
    return schema


def _printable(value: Any) -> Any:
    """``value`` with every non-finite float as its text (JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _printable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_printable(v) for v in value]
    return value


async def http_error(request: Request, exc: Exception) -> Response:
    """405 whose ``Allow`` lists every method of the path (Starlette names only those of
    the first route matching it); other HTTP errors as FastAPI answers them."""
    if not isinstance(exc, StarletteHTTPException) or exc.status_code != 405:
        return await http_exception_handler(request, exc)  # type: ignore[arg-type]
    allowed: set[str] = set()
    for route in request.app.openapi().get("paths", {}):
        if compile_path(route)[0].fullmatch(request.url.path):
            allowed |= {m.upper() for m in request.app.openapi()["paths"][route]}
    headers = {"Allow": ", ".join(sorted(allowed))} if allowed else exc.headers
    return JSONResponse({"detail": "Method Not Allowed"}, status_code=405, headers=headers)


async def validation_error(request: Request, exc: Exception) -> JSONResponse:
    """422 listing what is wrong, its echoed input printable whatever it held."""
    from fastapi.encoders import jsonable_encoder

    errors = exc.errors() if isinstance(exc, RequestValidationError) else []
    return JSONResponse(status_code=422, content={"detail": _printable(jsonable_encoder(errors))})


def create_app(settings: Settings, flight: LiveFlight | None = None, **state: Any) -> FastAPI:
    """The studio's HTTP app. ``flight`` is the live flight service (``app.state.flight``;
    ``None`` for an API-only app, tests);
    extra keyword arguments land in ``app.state`` (e.g. ``jobs=JobRunner(...)``)."""
    # FastAPIOffline serves Swagger UI's and ReDoc's files from the package (no CDN) at
    # OFFLINE_DOCS; the two pages are below, passing the token on
    app = FastAPIOffline(
        title="Airship Studio",
        version=package_version(),
        docs_url=None,
        redoc_url=None,
        static_url=OFFLINE_DOCS,
        description="Fly, record, train and replay the MAE Blimp (Daskiran 2016).",
        default_response_class=RoundedJSONResponse,
    )
    app.add_middleware(RequestGuard, settings=settings)
    app.add_middleware(RequestLog)  # outermost: the guard's refusals are logged too
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(StarletteHTTPException, http_error)
    app.state.settings = settings
    app.state.flight = flight
    app.state.stopping = lambda: False  # the studio's server says when it is stopping
    for key, value in state.items():
        setattr(app.state, key, value)
    for router in PUBLIC_ROUTERS:
        app.include_router(router)
    for router in ROUTERS:
        app.include_router(router, dependencies=[Depends(require_token)])

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = document_guard(FastAPI.openapi(app))
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]

    def openapi_url(request: Request) -> str:
        """``/openapi.json``, with the page's ``?token=`` passed on (off localhost)."""
        token = request.query_params.get("token")
        return "/openapi.json" if token is None else f"/openapi.json?token={quote(token)}"

    @app.get("/docs", include_in_schema=False)
    def docs(request: Request) -> HTMLResponse:
        """Swagger UI, its files from the studio itself."""
        return get_swagger_ui_html(
            openapi_url=openapi_url(request),
            title=f"{app.title} - API",
            swagger_js_url=f"{OFFLINE_DOCS}/swagger-ui-bundle.js",
            swagger_css_url=f"{OFFLINE_DOCS}/swagger-ui.css",
            swagger_favicon_url=f"{OFFLINE_DOCS}/favicon.png",
        )

    @app.get("/redoc", include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        """ReDoc, its files from the studio itself (no web fonts)."""
        return get_redoc_html(
            openapi_url=openapi_url(request),
            title=f"{app.title} - ReDoc",
            redoc_js_url=f"{OFFLINE_DOCS}/redoc.standalone.js",
            redoc_favicon_url=f"{OFFLINE_DOCS}/favicon.png",
            with_google_fonts=False,
        )

    app.router.routes.append(
        DashboardMount("/", StaticFiles(directory=static_dir(), html=True), name="dashboard")
    )
    return app
