"""FastAPI dependencies: the live flight service, the bearer-token check, and the request guard
(Host, Origin, content type, finite JSON) in front of the whole app (DESIGN.md §5)."""

from __future__ import annotations

import json
import math
import secrets
from collections.abc import Awaitable, Callable, MutableMapping
from typing import TYPE_CHECKING, Annotated, Any
from urllib.parse import urlsplit

from fastapi import Depends, HTTPException, Request

from server.settings import Settings

if TYPE_CHECKING:
    from server.live.service import LiveFlight


def get_settings(request: Request) -> Settings:
    return request.app.state.settings  # type: ignore[no-any-return]


def get_flight(request: Request) -> LiveFlight:
    """The live flight service the composition root handed the app (``app.state.flight``)."""
    flight = getattr(request.app.state, "flight", None)
    if flight is None:
        raise HTTPException(503, "the flight studio is not running in this server")
    return flight  # type: ignore[no-any-return]


SettingsDep = Annotated[Settings, Depends(get_settings)]
FlightDep = Annotated["LiveFlight", Depends(get_flight)]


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
        given = authorization[len("Bearer ") :]
    elif query_token is not None:
        given = query_token
    return (
        bool(expected)
        and given is not None
        and secrets.compare_digest(
            given.encode("utf-8", "surrogatepass"), expected.encode("utf-8", "surrogatepass")
        )
    )


def require_token(request: Request) -> None:
    """Dependency of every router but health: 401 without the bearer token."""
    settings: Settings = request.app.state.settings
    if not token_ok(
        settings, request.headers.get("authorization"), request.query_params.get("token")
    ):
        raise HTTPException(
            401,
            "this studio listens beyond localhost: send 'Authorization: Bearer <token>' "
            "(the token printed by 'airship-studio serve')",
            headers={"WWW-Authenticate": "Bearer"},
        )


# -- the request guard ---------------------------------------------------
Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: methods that change state: never from a foreign page
UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
#: the body types a page may send cross-site without a CORS preflight
SIMPLE_CONTENT_TYPES = frozenset(
    {"text/plain", "application/x-www-form-urlencoded", "multipart/form-data"}
)
#: the largest JSON body read, bytes (far above the largest the API takes, a calibration)
MAX_JSON_BYTES = 2**20
#: the API description, token-protected like the API off localhost
DOC_PATHS = frozenset({"/openapi.json", "/docs", "/docs/oauth2-redirect", "/redoc"})


def host_name(authority: str) -> str:
    """``"127.0.0.1:8000"`` → ``"127.0.0.1"``, ``"[::1]:80"`` → ``"::1"`` (lower case)."""
    authority = authority.strip().lower()
    if authority.startswith("["):
        return authority[1:].split("]", 1)[0]
    name, _, port = authority.rpartition(":")
    return name if name and port.isdigit() else authority


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number: send a finite number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} overflows a double: send a finite number")
    return value


def non_finite_json(body: bytes) -> str | None:
    """Why ``body`` holds a non-finite number (``NaN``, ``Infinity``, ``1e999``), or ``None``
    (also for a body that is no JSON at all: FastAPI answers that one)."""
    try:
        json.loads(body, parse_constant=_reject_constant, parse_float=_finite_float)
    except ValueError as exc:
        if isinstance(exc, (json.JSONDecodeError, UnicodeDecodeError)):
            return None
        return str(exc)
    except RecursionError:
        return None
    return None


class RequestGuard:
    """ASGI middleware in front of the app, answering before any route runs:

    - 400 for a ``Host`` the studio does not serve (DNS rebinding: a page of
      ``attacker.example`` resolving to 127.0.0.1), see :meth:`Settings.host_allowed`;
    - 403 for a state-changing request (or a websocket) from a foreign page: an
      ``Origin`` other than the request's own, or ``Sec-Fetch-Site`` cross-site;
    - 415 for a state-changing request whose body is a form or ``text/plain``
      (what a page can send cross-site without a CORS preflight);
    - 422 for a JSON body holding ``NaN``/``Infinity`` (JSON has none), 413 above
      :data:`MAX_JSON_BYTES`;
    - 401 for ``/docs``, ``/redoc`` and ``/openapi.json`` without the token off localhost.
    """

    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.settings = settings

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {
            k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])
        }
        problem = self._check(scope, headers)
        if problem is None and scope["type"] == "http" and _is_json(headers):
            problem, receive = await self._check_json(receive)
        if problem is None:
            await self.app(scope, receive, send)
        elif scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": problem[1][:120]})
        else:
            await _answer(send, *problem)

    def _check(self, scope: Scope, headers: dict[str, str]) -> tuple[int, str] | None:
        host = headers.get("host")
        if host is not None and not self.settings.host_allowed(host_name(host)):
            return 400, (
                f"this studio does not serve Host {host!r}: open it as "
                "http://127.0.0.1:<port>/ (or allow the name: --allowed-host)"
            )
        method = scope.get("method", "GET")
        if scope["type"] == "websocket" or method in UNSAFE_METHODS:
            origin = headers.get("origin")
            if origin is not None and not _same_origin(origin, host):
                return 403, f"cross-site request from Origin {origin!r} refused"
            if headers.get("sec-fetch-site") in ("cross-site", "same-site"):
                return 403, "cross-site request refused (Sec-Fetch-Site)"
        if method in UNSAFE_METHODS:
            kind = headers.get("content-type", "").split(";", 1)[0].strip().lower()
            if kind in SIMPLE_CONTENT_TYPES:
                return 415, (
                    f"Content-Type {kind} is not accepted: send application/json "
                    "(a recording: application/octet-stream)"
                )
        if scope.get("path") in DOC_PATHS and not token_ok(
            self.settings, headers.get("authorization"), _query_token(scope)
        ):
            return 401, "the API description needs the token off localhost (/docs?token=...)"
        return None

    async def _check_json(self, receive: Receive) -> tuple[tuple[int, str] | None, Receive]:
        """Read the whole JSON body, check it, and hand the app a receive that replays it."""
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # client gone
                return (400, "the client disconnected"), receive
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > MAX_JSON_BYTES:
                return (413, f"JSON body larger than {MAX_JSON_BYTES} bytes"), receive
            more = message.get("more_body", False)
        body = b"".join(chunks)
        why = non_finite_json(body)
        if why is not None:
            return (422, f"the JSON body holds a non-finite number: {why}"), receive
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if replayed:
                return await receive()
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}

        return None, replay


def _is_json(headers: dict[str, str]) -> bool:
    kind = headers.get("content-type", "").split(";", 1)[0].strip().lower()
    return kind == "application/json" or kind.endswith("+json")


def _same_origin(origin: str, host: str | None) -> bool:
    """Whether ``Origin`` is the page of this very server (scheme http(s), same host:port)."""
    try:
        parts = urlsplit(origin)
    except ValueError:
        return False
    return (
        host is not None
        and parts.scheme in ("http", "https")
        and parts.netloc.lower() == host.strip().lower()
    )


def _query_token(scope: Scope) -> str | None:
    from urllib.parse import parse_qs

    values = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token")
    return values[0] if values else None


async def _answer(send: Send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    if status == 401:
        headers.append((b"www-authenticate", b"Bearer"))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
