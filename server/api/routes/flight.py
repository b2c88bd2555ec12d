"""``/api/flight`` — live status, start, sticks, stop; serial link and calibration (DESIGN.md §5).

Routes validate, delegate to :class:`server.live.service.LiveFlight` and answer
with models. Bad input gets a 4xx naming the problem and changes nothing: 404
unknown task or learner, 409 a call the current state does not allow, 422 a
malformed body.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field, RootModel

from server.api.deps import FlightDep
from server.api.routes.errors import errors
from server.api.routes.tasks import TaskOut, task_out
from server.live.errors import InputUnavailable, NotFound
from server.live.flight import FlightConflict
from sim import rc

router = APIRouter(prefix="/api/flight", tags=["flight"])

Pwm = Field(ge=rc.FRAME_MIN_US, le=rc.FRAME_MAX_US, description="pulse width, µs (DESIGN.md §3)")


class LinkOut(BaseModel):
    ok: bool
    port: str | None
    frames: int
    malformed: int
    last_frame_age_s: float | None
    error: str | None = Field(default=None, description="why the serial port is not open")


class FlightOut(BaseModel):
    """``GET /api/flight``: the live status (a lock-free snapshot of the loop)."""

    state: Literal["warming_up", "idle", "flying", "replaying"]
    task: TaskOut | None
    input: str | None
    pilot: str | None
    recording_id: str | None
    sim: dict[str, float] | None = Field(description="AirshipState fields, SI, NED")
    pilot_input: dict[str, Any] | None
    target: dict[str, float] | None = Field(description="target pose x, y, z (m), psi (rad)")
    error: dict[str, float] | None = Field(description="dx, dy, dz (m, heading frame), dpsi (rad)")
    reached: bool
    finished: bool
    left_hangar_s: float | None = Field(description="when the flight left the hangar, s")
    link: LinkOut | None
    recorder_error: str | None
    flight_wall_s: float
    skipped_steps: int = Field(description="physics steps dropped after stalls (0 = real time)")


class StartIn(BaseModel):
    task: str | dict[str, Any] = Field(description="catalogue id or task spec (DESIGN.md §5)")
    input: Literal["sliders", "serial", "api", "learner", "controller"] = "sliders"
    pilot: str = Field(default="", max_length=64)
    learner: str | None = Field(default=None, description="input learner: the learner id")
    takeover: Literal["sliders", "serial", "api"] = Field(
        default="sliders",
        description="input learner or controller: the pilot's input that takes over",
    )


class StartOut(BaseModel):
    recording_id: str | None


class Sticks(BaseModel):
    main: int = Pwm
    tilt: int = Pwm
    tail: int = Pwm


class SticksIn(BaseModel):
    pwm: Sticks


class SticksOut(BaseModel):
    applied: bool = Field(description="true when the api input is flying now")


class StopOut(BaseModel):
    recording_id: str | None
    duration_s: float


class SerialIn(BaseModel):
    port: str = Field(
        min_length=1,
        max_length=256,
        pattern=r"^[^\x00-\x1f\x7f]+$",
        description="serial device path (no control characters)",
    )
    baud: int = Field(default=115200, gt=0, le=4_000_000)


class ViewOut(BaseModel):
    """Where the dashboard embeds the 3D view from, and what the loop runs at."""

    viser_port: int | None = Field(description="viser's own port (on this machine)")
    viser_path: str | None = Field(description="/viser/ off localhost: the relay")
    physics_hz: float
    serial_port: str | None
    capturing: bool


class CaptureIn(BaseModel):
    step: Literal["begin", "centre", "finish", "cancel"]


class ChannelOut(BaseModel):
    """One stick's calibration (DESIGN.md §3)."""

    channel: int = Field(description="RC channel, 1-based")
    min_us: int
    centre_us: int
    max_us: int
    deadband_us: int
    reverse: bool


Stick = Literal["main", "tilt", "tail"]


class CalibrationOut(RootModel[dict[Stick, ChannelOut]]):
    """The RC calibration of the three sticks ``main``, ``tilt``, ``tail`` (in the order
    they were given), µs."""


class StickProgressOut(BaseModel):
    """What a capture has seen of one stick so far, µs (``null``: nothing yet)."""

    min_us: int | None
    max_us: int | None
    centre_us: int | None


class CaptureProgressOut(RootModel[dict[str, StickProgressOut | int]]):
    """The running capture: per stick (``main``, ``tilt``, ``tail``) its extremes so far,
    and ``frames``, the RC frames it has read."""


class CaptureOut(BaseModel):
    """One capture step's answer: ``progress`` after begin and centre, the saved
    ``calibration`` after finish, neither after cancel."""

    step: Literal["begin", "centre", "finish", "cancel"]
    progress: CaptureProgressOut | None = None
    calibration: CalibrationOut | None = None


class CaptureStatusOut(BaseModel):
    """``GET /api/flight/calibration/capture``: ``progress`` while a capture runs."""

    capturing: bool
    progress: CaptureProgressOut | None = None


def _fields(obj: Any, names: tuple[str, ...]) -> dict[str, float]:
    return {n: float(getattr(obj, n)) for n in names}


# The light routes are ``async def``: they run on the event loop, not on a thread
# pool, so hard polling adds no threads that compete with the physics for the GIL.
@router.get("")
async def flight_status(flight: FlightDep) -> FlightOut:
    """Live status: state, task, input, recording, sim state, target, error, link."""
    snap = flight.loop.snapshot()
    link = flight.link_status()
    s = snap.sample
    return FlightOut(
        state=snap.mode,
        task=None if snap.task is None else task_out(snap.task),
        input=snap.input,
        pilot=snap.pilot,
        recording_id=snap.recording_id,
        sim=None if s is None else {k: float(v) for k, v in s.state.as_dict().items()},
        pilot_input=None if s is None else s.pilot.as_dict(),
        target=None if s is None else _fields(s.target, ("x", "y", "z", "psi")),
        error=None if s is None else _fields(s.error, ("dx", "dy", "dz", "dpsi")),
        reached=snap.reached,
        finished=snap.finished,
        left_hangar_s=snap.left_hangar_s,
        link=None if link is None else LinkOut(**link.as_dict()),
        recorder_error=snap.recorder_error,
        flight_wall_s=snap.flight_wall_s if math.isfinite(snap.flight_wall_s) else 0.0,
        skipped_steps=flight.loop.pacer.skipped,
    )


@router.post("/start", status_code=201, responses=errors(404, 409, 422))
def start_flight(body: StartIn, flight: FlightDep) -> StartOut:
    """Start a flight: 201 ``{"recording_id"}``; 404 unknown task or learner, 409 busy or
    input missing, 422 a bad spec (or input learner without a learner id)."""
    try:
        recording_id = flight.start_flight(
            body.task, body.input, body.pilot, learner=body.learner, takeover=body.takeover
        )
    except NotFound as exc:
        raise HTTPException(404, str(exc)) from None
    except (FlightConflict, InputUnavailable) as exc:
        raise HTTPException(409, str(exc)) from None
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    return StartOut(recording_id=recording_id)


@router.put("/sticks")
async def put_sticks(body: SticksIn, flight: FlightDep) -> SticksOut:
    """Stick input of the ``api`` source (programs, the dashboard's gamepad)."""
    applied = flight.set_sticks(body.pwm.main, body.pwm.tilt, body.pwm.tail)
    return SticksOut(applied=applied)


class SticksRangeOut(BaseModel):
    """``GET /api/flight/sticks/range``: the RC pulse widths of DESIGN.md §3 (``sim.rc``), µs."""

    stick_min_us: int = Field(description="throttle low; elevator, rudder full one way")
    stick_centre_us: int = Field(description="elevator and rudder centred")
    stick_max_us: int = Field(description="throttle full; elevator, rudder full the other way")
    neutral_us: dict[str, int] = Field(description="neutral sticks: main, tilt, tail")
    frame_min_us: int = Field(description="the lowest pulse width of a valid frame")
    frame_max_us: int = Field(description="the highest pulse width of a valid frame")


@router.get("/sticks/range")
def sticks_range() -> SticksRangeOut:
    """The stick range, the neutral sticks and the valid frame range (the dashboard's
    gamepad and keyboard sticks are built on them)."""
    return SticksRangeOut(
        stick_min_us=rc.STICK_MIN_US,
        stick_centre_us=rc.STICK_CENTRE_US,
        stick_max_us=rc.STICK_MAX_US,
        neutral_us=dict(zip(("main", "tilt", "tail"), rc.NEUTRAL_STICKS_US, strict=True)),
        frame_min_us=rc.FRAME_MIN_US,
        frame_max_us=rc.FRAME_MAX_US,
    )


@router.post("/stop", responses=errors(409))
def stop_flight(flight: FlightDep) -> StopOut:
    """End the flight and finalise its recording; 409 when not flying."""
    try:
        summary = flight.stop_flight()
    except FlightConflict as exc:
        raise HTTPException(409, str(exc)) from None
    return StopOut(recording_id=summary.recording_id, duration_s=summary.duration_s)


@router.put("/serial", responses=errors(409, 422))
def configure_serial(body: SerialIn, flight: FlightDep) -> LinkOut:
    """Choose the Arduino's serial port and baud (409 while the serial input flies)."""
    try:
        link = flight.configure_serial(body.port, body.baud)
    except FlightConflict as exc:
        raise HTTPException(409, str(exc)) from None
    return LinkOut(**link.as_dict())


@router.get("/calibration")
def get_calibration(flight: FlightDep) -> CalibrationOut:
    """The RC calibration: per stick channel, min/centre/max, deadband (µs), reverse."""
    return CalibrationOut.model_validate(flight.calibration.to_json())


@router.put("/calibration", responses=errors(422))
def put_calibration(body: dict[str, Any], flight: FlightDep) -> CalibrationOut:
    """Replace (and save) the RC calibration; 422 naming the bad field."""
    try:
        return CalibrationOut.model_validate(flight.set_calibration(body).to_json())
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None


@router.post(
    "/calibration/capture",
    response_model=CaptureOut,
    response_model_exclude_unset=True,
    responses=errors(409, 422),
)
def capture(body: CaptureIn, flight: FlightDep) -> CaptureOut:
    """Guided capture: ``begin`` → sweep the sticks → ``centre`` → ``finish`` (saves);
    409 without the serial link, 422 a step out of order."""
    try:
        return CaptureOut.model_validate(flight.capture_step(body.step))
    except InputUnavailable as exc:
        raise HTTPException(409, str(exc)) from None
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None


@router.get(
    "/calibration/capture", response_model=CaptureStatusOut, response_model_exclude_unset=True
)
async def capture_progress(flight: FlightDep) -> CaptureStatusOut:
    """The running capture: per stick the min/max seen so far and the centre."""
    return CaptureStatusOut.model_validate(flight.capture_progress())


@router.get("/view")
def view(flight: FlightDep) -> ViewOut:
    """Where the dashboard finds the 3D view and what the loop runs at."""
    return ViewOut.model_validate(flight.view_info())
