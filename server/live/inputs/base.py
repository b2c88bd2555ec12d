"""The one input interface of the flight loop (ARCHITECTURE.md "inputs → flight loop").

Every way of flying — the serial RC link, the viser sliders, the browser's
Gamepad API and programs through ``PUT /api/flight/sticks``, the synthetic
pilot, the learner — is an :class:`InputSource`. The flight loop calls
:meth:`InputSource.read` once per physics step and turns the returned
:class:`PilotInput` into a ``sim.Command``; it never knows which source flies.

Stick values are RC pulse widths in µs (DESIGN.md §3); they become actuator
commands through ``sim.sticks_to_command`` — the one PWM path for pilots,
the synthetic pilot and the learner (Ch. 5.3.2).
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from sim.rc import FRAME_MAX_US, FRAME_MIN_US, NEUTRAL_STICKS_US

if TYPE_CHECKING:
    from sim import AirshipParams, AirshipState, TargetPose


@dataclass(frozen=True)
class PilotInput:
    """One sample of the pilot's input, the ``/pilot/input`` channel (DESIGN.md §4).

    Attributes:
        t: sim time of the sample, s.
        source: ``serial`` | ``sliders`` | ``api`` | ``synthetic`` | ``learner``.
        pwm: pulse widths as received, µs, channel 1 first; ``()`` when none.
        thrust_main_cmd: commanded main thrust T_M, N (Eq. 5.14 input).
        tilt_cmd: commanded thrust tilt angle μ, rad.
        thrust_tail_cmd: commanded tail thrust T_T, N.
        link_ok: the source is delivering (false in failsafe).
        fresh: a new frame (or slider move) arrived since the previous read.
    """

    t: float
    source: str
    pwm: tuple[int, ...]
    thrust_main_cmd: float
    tilt_cmd: float
    thrust_tail_cmd: float
    link_ok: bool
    fresh: bool

    @classmethod
    def from_sticks(
        cls,
        t: float,
        source: str,
        sticks: tuple[int, int, int],
        params: Any,
        *,
        link_ok: bool,
        fresh: bool,
    ) -> PilotInput:
        """The sample of ``sticks`` (µs) with their commands by ``sim.sticks_to_command``
        (``params``: ``sim.AirshipParams`` or None for the defaults)."""
        from sim import sticks_to_command

        cmd = sticks_to_command(*sticks, params)
        return cls(
            t=t,
            source=source,
            pwm=sticks,
            thrust_main_cmd=float(cmd.thrust_main),
            tilt_cmd=float(cmd.tilt),
            thrust_tail_cmd=float(cmd.thrust_tail),
            link_ok=link_ok,
            fresh=fresh,
        )

    def as_dict(self) -> dict[str, Any]:
        """The ``/pilot/input`` message fields (``pwm`` as a list)."""
        d = asdict(self)
        d["pwm"] = list(self.pwm)
        return d


@dataclass(frozen=True)
class LinkStatus:
    """The ``link`` object of ``GET /api/flight`` (DESIGN.md §5).

    ``last_frame_age_s`` is the wall time since the last valid frame, s
    (``None`` before the first one); ``error`` says why the port is not open.
    """

    ok: bool
    port: str | None
    frames: int
    malformed: int
    last_frame_age_s: float | None
    error: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class InputSource(ABC):
    """A pilot: something that gives stick values, never blocking the loop.

    Modelled on LeRobot's ``Teleoperator`` (connect / disconnect /
    is_connected / get_action).
    """

    #: ``serial`` | ``sliders`` | ``api`` | ``synthetic`` | ``learner``
    name: str = ""

    @abstractmethod
    def connect(self) -> None:
        """Open the device (idempotent); may start the source's own thread."""

    @abstractmethod
    def disconnect(self) -> None:
        """Close the device and stop its thread (idempotent)."""

    @abstractmethod
    def is_connected(self) -> bool:
        """Whether the source is open."""

    @abstractmethod
    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> PilotInput:
        """The latest stick values at sim time ``now_s``; never blocks.

        Args:
            now_s: sim time, s.
            state: the current ``sim.AirshipState`` (used by automatic pilots).
            pose: the current ``sim.TargetPose`` of the virtual target.
        """

    def link_status(self) -> LinkStatus:
        """Link health; sources without a physical link are always ok."""
        return LinkStatus(
            ok=self.is_connected(), port=None, frames=0, malformed=0, last_frame_age_s=None
        )


class DeviceFreeSource(InputSource):
    """A source with no device to open: connect / disconnect only flip a flag."""

    _connected: bool = False

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    def is_connected(self) -> bool:
        return self._connected


def check_sticks(main_us: int, tilt_us: int, tail_us: int) -> tuple[int, int, int]:
    """Validate three stick values, µs (the valid frame range of ``sim.rc``);
    ``ValueError`` naming the bad one."""
    out = []
    for key, value in (("main", main_us), ("tilt", tilt_us), ("tail", tail_us)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"stick {key!r} must be an integer in µs, got {value!r}")
        if not FRAME_MIN_US <= value <= FRAME_MAX_US:
            raise ValueError(
                f"stick {key!r} = {value} µs is outside {FRAME_MIN_US}-{FRAME_MAX_US} µs"
            )
        out.append(value)
    return out[0], out[1], out[2]


class StickSource(DeviceFreeSource):
    """A source whose sticks are set from outside (sliders, gamepad, HTTP).

    :meth:`set_sticks` may be called from any thread (viser callbacks, the
    HTTP server); :meth:`read` returns the latest values with ``fresh`` true
    once after each change. The stick → command mapping is
    ``sim.sticks_to_command`` (the one PWM path, DESIGN.md §3).
    """

    def __init__(self, params: AirshipParams | None = None) -> None:
        self._params = params
        self._lock = threading.Lock()
        self._sticks: tuple[int, int, int] = NEUTRAL_STICKS_US
        self._fresh = False
        self._updates = 0

    def set_sticks(self, main_us: int, tilt_us: int, tail_us: int) -> None:
        """Set the sticks, µs; ``ValueError`` (and no change) when out of range."""
        sticks = check_sticks(main_us, tilt_us, tail_us)
        with self._lock:
            self._sticks = sticks
            self._fresh = True
            self._updates += 1

    def sticks(self) -> tuple[int, int, int]:
        """The current (main, tilt, tail) sticks, µs."""
        with self._lock:
            return self._sticks

    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> PilotInput:
        with self._lock:
            sticks, fresh = self._sticks, self._fresh
            self._fresh = False
        return PilotInput.from_sticks(
            now_s, self.name, sticks, self._params, link_ok=self._connected, fresh=fresh
        )

    def link_status(self) -> LinkStatus:
        with self._lock:
            updates = self._updates
        return LinkStatus(
            ok=self._connected, port=None, frames=updates, malformed=0, last_frame_age_s=None
        )
