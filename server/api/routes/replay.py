"""``/api/replay``: replay recordings side by side in the 3D view (DESIGN.md §5).

``POST`` starts a replay (the studio's state becomes ``replaying``), ``GET``
tells where it is, ``PUT`` plays / pauses / scrubs / changes speed,
``DELETE`` ends it (state back to ``idle``). The engine is
:class:`server.live.replay.Replay`, run by the live flight service (``LiveFlight.start_replay``).
"""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException, Request, Response
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import FlightDep
from server.api.routes.errors import errors
from server.api.routes.recordings import FolderDep, IdItem, checked_id
from server.live.flight import FlightConflict
from server.live.replay import MAX_SPEED, MAX_TRACKS, MIN_SPEED, Replay, ReplayError
from server.recording import store
from server.recording.reader import RecordingError, read_recording

router = APIRouter(prefix="/api/replay", tags=["replay"])


class ReplayIn(BaseModel):
    recordings: list[IdItem] = Field(
        min_length=1, max_length=MAX_TRACKS,
        description="recording ids; the first is the pilot's, the others ghosts",
    )  # fmt: skip


class ReplayControl(BaseModel):
    playing: bool | None = None
    t_s: float | None = Field(default=None, ge=0.0, description="seek to this replay time, s")
    speed: float | None = Field(default=None, ge=MIN_SPEED, le=MAX_SPEED, description="× real time")


class TrackOut(BaseModel):
    """One replayed recording."""

    model_config = ConfigDict(populate_by_name=True)

    id: str
    role: Literal["pilot", "ghost"]
    duration_s: float
    return_: float = Field(alias="return", description="the recording's return (Eq. 2.1)")
    color: str = Field(description="its colour in the 3D view, #rrggbb")


class ReplayOut(BaseModel):
    """The replay status; ``{"state": "idle"}`` when none runs (``POST`` has no ``state``)."""

    state: Literal["idle", "replaying"] | None = None
    recordings: list[TrackOut] | None = None
    t_s: float | None = Field(default=None, description="replay time, s")
    duration_s: float | None = Field(default=None, description="the longest recording, s")
    speed: float | None = Field(default=None, description="× real time")
    playing: bool | None = None


def _current(request: Request) -> Replay | None:
    flight = getattr(request.app.state, "flight", None)
    return None if flight is None else flight.replay


@router.post(
    "",
    status_code=201,
    response_model=ReplayOut,
    response_model_exclude_unset=True,
    responses=errors(400, 404, 409, 422),
)
def start_replay(body: ReplayIn, flight: FlightDep, folder: FolderDep) -> ReplayOut:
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
    try:
        replay = flight.start_replay(recs)
    except FlightConflict as exc:
        raise HTTPException(409, str(exc)) from None
    except ReplayError as exc:
        raise HTTPException(422, str(exc)) from None
    return ReplayOut.model_validate(replay.status())


@router.get("", response_model=ReplayOut, response_model_exclude_unset=True)
def get_replay(request: Request) -> ReplayOut:
    """Where the replay is (``{"state": "idle"}`` when none runs)."""
    replay = _current(request)
    if replay is None:
        return ReplayOut(state="idle")
    return ReplayOut.model_validate({"state": "replaying", **replay.status()})


@router.put(
    "", response_model=ReplayOut, response_model_exclude_unset=True, responses=errors(409, 422)
)
def control_replay(body: ReplayControl, request: Request) -> ReplayOut:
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
    return ReplayOut.model_validate({"state": "replaying", **replay.status()})


@router.delete("", status_code=204)
def stop_replay(flight: FlightDep) -> Response:
    """End the replay; the studio goes back to ``idle``."""
    flight.stop_replay()
    return Response(status_code=204)
