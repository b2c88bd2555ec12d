"""FastAPI dependencies: the studio object and the bearer-token check (DESIGN.md §5)."""

from __future__ import annotations

import secrets
from typing import TYPE_CHECKING, Annotated

from fastapi import Depends, HTTPException, Request

from server.settings import Settings

if TYPE_CHECKING:
    from server.studio import Studio


def get_settings(request: Request) -> Settings:
    return request.app.state.settings  # type: ignore[no-any-return]


def get_studio(request: Request) -> Studio:
    studio = getattr(request.app.state, "studio", None)
    if studio is None:
        raise HTTPException(503, "the flight studio is not running in this server")
    return studio  # type: ignore[no-any-return]


SettingsDep = Annotated[Settings, Depends(get_settings)]
StudioDep = Annotated["Studio", Depends(get_studio)]


def token_ok(settings: Settings, authorization: str | None, query_token: str | None) -> bool:
    """Whether a request may pass: always on loopback, else with the right token.

    The token comes from ``Authorization: Bearer <token>``, or — for what a
    browser opens itself (the proxied 3D view) — from ``?token=``.
    """
    if not settings.auth_required:
        return True
    expected = settings.token or ""
    given = None
    if authorization is not None and authorization.startswith("Bearer "):
        given = authorization[len("Bearer "):]
    elif query_token is not None:
        given = query_token
    return bool(expected) and given is not None and secrets.compare_digest(given, expected)


def require_token(request: Request) -> None:
    """Dependency of every router but health: 401 without the bearer token."""
    settings: Settings = request.app.state.settings
    if not token_ok(settings, request.headers.get("authorization"),
                    request.query_params.get("token")):
        raise HTTPException(
            401, "this studio listens beyond localhost: send 'Authorization: Bearer <token>' "
                 "(the token printed by 'airship-studio serve')",
            headers={"WWW-Authenticate": "Bearer"},
        )
