"""The server log: a line per HTTP request and per job event (``serve --log-level``).

Loggers ``airship_studio.http`` and ``airship_studio.jobs`` (:func:`configure` sends
them to stderr). A request line is ``METHOD /path STATUS TIME ms``; the query string is
left out (it can carry the ``?token=``). Successful ``GET``s and stick writes are logged
at DEBUG — the dashboard polls the flight status five times a second and a gamepad or
the keyboard writes the sticks at the page's frame rate — everything else (writes, any
4xx/5xx) at INFO.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Any

#: paths a client writes many times a second (the gamepad's and keyboard's sticks, at the
#: page's frame rate): logged at DEBUG like the polled GETs
STREAMED = frozenset({"/api/flight/sticks"})
#: the ``--log-level`` choices
LEVELS = ("debug", "info", "warning", "error")
HTTP = logging.getLogger("airship_studio.http")


def configure(level: str) -> None:
    """Log ``airship_studio.*`` at ``level`` and above to stderr, one timestamped line each."""
    if level not in LEVELS:
        raise ValueError(f"log level must be one of {', '.join(LEVELS)}, not {level!r}")
    root = logging.getLogger("airship_studio")
    root.setLevel(level.upper())
    if not root.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        root.addHandler(handler)
    root.propagate = False


class RequestLog:
    """ASGI middleware: one :data:`HTTP` line per request, when its response has ended."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500  # what the client gets when the app raises before it answers

        async def send_and_note(message: Any) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
            await send(message)

        try:
            await self.app(scope, receive, send_and_note)
        finally:
            quiet = status < 400 and (
                scope["method"] in ("GET", "HEAD") or scope["path"] in STREAMED
            )
            HTTP.log(logging.DEBUG if quiet else logging.INFO, "%s %s %d %.1f ms",
                     scope["method"], scope["path"], status,
                     (time.perf_counter() - start) * 1e3)  # fmt: skip
