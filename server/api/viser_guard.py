"""viser's own port (127.0.0.1 only) refuses a websocket of a foreign page before viser
reads a message from it (DESIGN.md §5): a ``Host`` the studio serves, an ``Origin`` of the
studio's pages."""

from __future__ import annotations

from typing import Any
from urllib.parse import urlsplit

from server.api.deps import host_name
from server.settings import Settings


def viser_peer_ok(
    settings: Settings, viser_port: int, host: str | None, origin: str | None
) -> bool:
    """Whether a websocket to viser's own port comes from the studio's pages: a ``Host``
    the studio serves and, from a browser, an ``Origin`` of such a host on the viser
    port (the embedded view) or the studio's port (the dashboard)."""
    if host is not None and not settings.host_allowed(host_name(host)):
        return False
    if origin is None:
        return True  # not a browser: nothing a foreign page could drive
    try:
        parts = urlsplit(origin)
        port = parts.port
    except ValueError:
        return False
    return (
        parts.scheme in ("http", "https")
        and parts.hostname is not None
        and settings.host_allowed(parts.hostname)
        and port in (viser_port, settings.port)
    )


def guard_viser(viser_server: Any, settings: Settings) -> None:
    """Close every websocket of viser's own port that :func:`viser_peer_ok` refuses, before
    viser reads a message from it (a foreign page or a DNS-rebound name could else move the
    sliders). viser has no hook for the handshake; its connect callbacks run first."""
    infra = viser_server._websock_server
    port = int(viser_server.get_port())

    async def check(conn: Any) -> None:
        ws = infra._live_connections.get(conn.client_id)
        if ws is not None and not viser_peer_ok(
            settings, port, ws.request.headers.get("Host"), ws.request.headers.get("Origin")
        ):
            await ws.close(1008, "foreign origin")

    infra.on_client_connect(check)
