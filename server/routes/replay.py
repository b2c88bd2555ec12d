"""``/api/replay``: replay recordings side by side in the 3D view (DESIGN.md §5).

``POST`` starts a replay (the studio's state becomes ``replaying``), ``GET``
tells where it is, ``PUT`` plays / pauses / scrubs / changes speed,
``DELETE`` ends it (state back to ``idle``). The engine is
:class:`server.replay.Replay`, kept in ``app.state.replay``.
"""

from __future__ import annotations

import threading
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from pydantic import BaseModel, Field

from server.deps import StudioDep
from server.flight import FlightConflict
from server.recording import store
from server.recording.reader import RecordingError, read_recording
from server.replay import MAX_SPEED, MAX_TRACKS, MIN_SPEED, Replay, ReplayError
from server.routes.errors import errors
from server.routes.recordings import FolderDep, IdItem, checked_id

router = APIRouter(prefix="/api/replay", tags=["replay"])
_lock = threading.Lock()  # one replay start/stop at a time


class ReplayIn(BaseModel):
    recordings: list[IdItem] = Field(
        min_length=1, max_length=MAX_TRACKS,
        description="recording ids; the first is the pilot's, the others ghosts",
    )  # fmt: skip


class ReplayControl(BaseModel):
    playing: bool | None = None
    t_s: float | None = Field(default=None, ge=0.0, description="seek to this replay time, s")
    speed: float | None = Field(default=None, ge=MIN_SPEED, le=MAX_SPEED, description="× real time")


def _current(request: Request) -> Replay | None:
    return getattr(request.app.state, "replay", None)


def _stop(request: Request, studio: Any) -> None:
    replay = _current(request)
    if replay is not None:
        replay.close()
        request.app.state.replay = None
        studio.loop.end_replay()


@router.post("", status_code=201, responses=errors(400, 404, 409, 422))
def start_replay(
    body: ReplayIn, request: Request, studio: StudioDep, folder: FolderDep
) -> dict[str, Any]:
    """Replay the recordings in sync (a running replay is replaced); 409 while flying."""
    recs = []
    for rid in body.recordings:
        path = store.recording_path(folder, checked_id(rid))
        if not path.is_file():
            raise HTTPException(404, f"no recording with id {rid!r}")
        try:
            recs.append((rid, read_recording(path)))
        except RecordingError as exc:
            raise HTTPException(422, f"recording {rid!r} cannot be replayed: {exc}") from None
    with _lock:
        _stop(request, studio)
        try:
            studio.loop.begin_replay()
        except FlightConflict as exc:
            raise HTTPException(409, str(exc)) from None
        try:
            replay = Replay(recs, scene=studio.scene, clock=studio.clock)
        except ReplayError as exc:
            studio.loop.end_replay()
            raise HTTPException(422, str(exc)) from None
        request.app.state.replay = replay
        if studio.scene is not None:  # headless: time is kept lazily, nothing to draw
            replay.start()
        replay.play()
    return replay.status()


@router.get("")
def get_replay(request: Request) -> dict[str, Any]:
    """Where the replay is (``{"state": "idle"}`` when none runs)."""
    replay = _current(request)
    return {"state": "idle"} if replay is None else {"state": "replaying", **replay.status()}


@router.put("", responses=errors(409, 422))
def control_replay(body: ReplayControl, request: Request) -> dict[str, Any]:
    """Play / pause (``playing``), scrub (``t_s``), speed; 409 when no replay runs."""
    replay = _current(request)
    if replay is None:
        raise HTTPException(409, "no replay is running: POST /api/replay first")
    try:
        if body.playing is False:  # pause first, so a seek in the same call stays put
            replay.pause()
        if body.t_s is not None:
            replay.seek(body.t_s)
        if body.speed is not None:
            replay.set_speed(body.speed)
        if body.playing is True:
            replay.play()
    except ReplayError as exc:
        raise HTTPException(422, str(exc)) from None
    return {"state": "replaying", **replay.status()}


@router.delete("", status_code=204)
def stop_replay(request: Request, studio: StudioDep) -> Response:
    """End the replay; the studio goes back to ``idle``."""
    with _lock:
        _stop(request, studio)
    return Response(status_code=204)
