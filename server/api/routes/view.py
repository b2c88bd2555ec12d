"""``/viser/``: the 3D view for browsers on other machines, behind the bearer token.

viser always binds 127.0.0.1 (server/studio.py serves it). When the studio listens
beyond localhost, the dashboard embeds the viser client from here — the
client's files from the viser package, its websocket relayed to the local
viser server — and both need the token (``?token=``, since a browser cannot
put a header on an iframe or a websocket). DESIGN.md §5.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import viser
from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import FileResponse
from websockets.asyncio.client import connect as ws_connect

from server.api.deps import token_ok

router = APIRouter(tags=["view"], include_in_schema=False)

#: the viser client's files (what viser's own HTTP server serves)
CLIENT_DIR = (Path(viser.__file__).parent / "client" / "build").resolve()
#: viser's own message size limit
MAX_MESSAGE_BYTES = 50 * 1024 * 1024


def _viser_port(app: object) -> int:
    flight = getattr(getattr(app, "state", None), "flight", None)
    if flight is None or flight.viser is None:
        raise HTTPException(503, "this server has no 3D view")
    return int(flight.viser.get_port())


@router.get("/viser/{path:path}")
def viser_client(path: str, request: Request) -> FileResponse:
    """The viser client files (token required off localhost)."""
    if not token_ok(
        request.app.state.settings,
        request.headers.get("authorization"),
        request.query_params.get("token"),
    ):
        raise HTTPException(
            401,
            "the 3D view needs ?token=<token> off localhost",
            headers={"WWW-Authenticate": "Bearer"},
        )
    _viser_port(request.app)
    target = (CLIENT_DIR / (path or "index.html")).resolve()
    if (
        CLIENT_DIR not in target.parents
        and target != CLIENT_DIR / "index.html"
        or not target.is_file()
    ):
        raise HTTPException(404, f"no such file of the 3D view: {path!r}")
    return FileResponse(target)


@router.websocket("/viser/ws")
async def viser_socket(websocket: WebSocket) -> None:
    """Relay the browser's websocket to the local viser server, both ways."""
    if not token_ok(
        websocket.app.state.settings,
        websocket.headers.get("authorization"),
        websocket.query_params.get("token"),
    ):
        await websocket.close(code=1008, reason="token required")
        return
    try:
        port = _viser_port(websocket.app)
    except HTTPException:
        await websocket.close(code=1011, reason="no 3D view")
        return
    offered = [
        p.strip()
        for p in websocket.headers.get("sec-websocket-protocol", "").split(",")
        if p.strip()
    ]
    async with ws_connect(
        f"ws://127.0.0.1:{port}/",
        subprotocols=offered or None,  # type: ignore[arg-type]
        max_size=MAX_MESSAGE_BYTES,
        compression=None,
    ) as upstream:
        await websocket.accept(subprotocol=upstream.subprotocol)

        async def to_browser() -> None:
            async for message in upstream:
                if isinstance(message, bytes):
                    await websocket.send_bytes(message)
                else:
                    await websocket.send_text(message)

        async def to_viser() -> None:
            while True:
                event = await websocket.receive()
                if event["type"] == "websocket.disconnect":
                    return
                data = event.get("bytes")
                await upstream.send(data if data is not None else event.get("text", ""))

        tasks = [asyncio.create_task(to_browser()), asyncio.create_task(to_viser())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
    try:
        await websocket.close()
    except RuntimeError:
        pass  # already closed by the browser
