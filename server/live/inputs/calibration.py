"""RC calibration: channel map, per-channel min / centre / max, deadband, reverse (DESIGN.md §3).

A raw RC frame (pulse widths µs, channel 1 first, each in the valid frame
range of ``sim.rc``) becomes the three sticks (main, tilt, tail) in the stick
range (``sim.rc``: 1000–2000 µs) through a piecewise-linear map (min → stick
min, centre → stick centre, max → stick max). Within ``deadband_us`` of the
centre the tilt and tail sticks read exactly the centre; the throttle's
deadband is at its low end (≤ min + deadband → stick min, no thrust).
``reverse`` mirrors a stick about the centre. Default map (mode-2
transmitter): ch3 throttle → main, ch2 elevator → tilt, ch4 rudder → tail.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from sim.rc import FRAME_MAX_US, FRAME_MIN_US, STICK_CENTRE_US, STICK_MAX_US, STICK_MIN_US

STICKS = ("main", "tilt", "tail")


@dataclass(frozen=True)
class ChannelCalibration:
    """One stick's channel (1-based) and its calibration, µs."""

    channel: int
    min_us: int = STICK_MIN_US
    centre_us: int = STICK_CENTRE_US
    max_us: int = STICK_MAX_US
    deadband_us: int = 10
    reverse: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.channel <= 16:
            raise ValueError(f"channel must be 1-16, got {self.channel}")
        if not FRAME_MIN_US <= self.min_us < self.centre_us < self.max_us <= FRAME_MAX_US:
            raise ValueError(
                f"channel {self.channel}: need {FRAME_MIN_US} <= min < centre < max <= "
                f"{FRAME_MAX_US} µs, got min={self.min_us} centre={self.centre_us} "
                f"max={self.max_us}"
            )
        if not 0 <= self.deadband_us <= 100:
            raise ValueError(
                f"channel {self.channel}: deadband_us must be 0-100, got {self.deadband_us}"
            )
        half_range = min(self.centre_us - self.min_us, self.max_us - self.centre_us)
        if self.deadband_us >= half_range:
            raise ValueError(
                f"channel {self.channel}: deadband_us = {self.deadband_us} must be smaller "
                f"than the stick's travel either side of the centre ({half_range} µs)"
            )

    def apply(self, raw_us: int, throttle: bool) -> int:
        """Raw pulse width → stick µs in the stick range."""
        lo, c, hi, db = self.min_us, self.centre_us, self.max_us, self.deadband_us
        if throttle:
            if raw_us <= lo + db:
                x = 0.0
            else:
                x = (raw_us - lo - db) / (hi - lo - db)
            stick = STICK_MIN_US + (STICK_MAX_US - STICK_MIN_US) * min(max(x, 0.0), 1.0)
        else:
            if abs(raw_us - c) <= db:
                return STICK_CENTRE_US
            if raw_us > c:
                x = (raw_us - c - db) / (hi - c - db)
            else:
                x = (raw_us - c + db) / (c - lo - db)
            stick = STICK_CENTRE_US + (STICK_MAX_US - STICK_CENTRE_US) * min(max(x, -1.0), 1.0)
        if self.reverse:
            stick = 2 * STICK_CENTRE_US - stick
        return int(round(stick))


def _default_channels() -> dict[str, ChannelCalibration]:
    return {
        "main": ChannelCalibration(3),
        "tilt": ChannelCalibration(2),
        "tail": ChannelCalibration(4),
    }


@dataclass(frozen=True)
class Calibration:
    """The channel map and calibration of the three sticks."""

    channels: dict[str, ChannelCalibration] = field(default_factory=_default_channels)

    def __post_init__(self) -> None:
        if set(self.channels) != set(STICKS):
            raise ValueError(
                f"calibration needs exactly the sticks {STICKS}, got {sorted(self.channels)}"
            )
        used = [c.channel for c in self.channels.values()]
        if len(set(used)) != len(used):
            raise ValueError(f"two sticks mapped to the same channel: {used}")

    @property
    def required_channels(self) -> int:
        """A valid frame has at least this many values (the highest mapped channel)."""
        return max(c.channel for c in self.channels.values())

    def apply(self, frame: tuple[int, ...]) -> tuple[int, int, int]:
        """A valid raw frame (µs, channel 1 first) → (main, tilt, tail) sticks, µs."""
        out = []
        for stick in STICKS:
            cal = self.channels[stick]
            out.append(cal.apply(frame[cal.channel - 1], throttle=stick == "main"))
        return out[0], out[1], out[2]

    def to_json(self) -> dict[str, Any]:
        return {stick: asdict(cal) for stick, cal in self.channels.items()}

    @classmethod
    def from_json(cls, data: Any) -> Calibration:
        """Parse a calibration; ``ValueError`` naming the problem."""
        if not isinstance(data, dict):
            raise ValueError("calibration must be a JSON object with keys main, tilt, tail")
        channels = {}
        for stick, value in data.items():
            if not isinstance(value, dict):
                raise ValueError(f"calibration of {stick!r} must be an object")
            try:
                channels[stick] = ChannelCalibration(**value)
            except TypeError as exc:
                raise ValueError(f"calibration of {stick!r}: {exc}") from None
        return cls(channels)

    def save(self, path: Path) -> None:
        """Write atomically (temp file + rename): never a half-written file."""
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".calibration-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(self.to_json(), f, indent=2)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: Path) -> Calibration:
        """The saved calibration, or the default when there is none."""
        if not path.exists():
            return cls()
        try:
            return cls.from_json(json.loads(path.read_text()))
        except (ValueError, json.JSONDecodeError) as exc:
            raise ValueError(f"calibration file {path} is invalid: {exc}") from None


class CalibrationCapture:
    """Guided capture: move every stick to both ends, then centre them.

    ``add(frame)`` is fed the raw valid frames while capturing; the extremes
    seen become min/max; :meth:`capture_centre` takes the latest frame as the
    centres; :meth:`result` builds the new calibration (keeping the map,
    deadband and reverse of ``base``) or raises ``ValueError`` naming a
    channel that did not move far enough.
    """

    #: a stick must sweep at least this far to be calibrated, µs
    MIN_SPAN_US = 300

    def __init__(self, base: Calibration) -> None:
        self.base = base
        self._lo: dict[int, int] = {}
        self._hi: dict[int, int] = {}
        self._centre: tuple[int, ...] | None = None
        self._last: tuple[int, ...] | None = None
        self.frames = 0

    def add(self, frame: tuple[int, ...]) -> None:
        for stick in STICKS:
            ch = self.base.channels[stick].channel
            v = frame[ch - 1]
            self._lo[ch] = min(self._lo.get(ch, v), v)
            self._hi[ch] = max(self._hi.get(ch, v), v)
        self._last = frame
        self.frames += 1

    def capture_centre(self) -> None:
        if self._last is None:
            raise ValueError("no RC frame received yet: is the transmitter on?")
        self._centre = self._last

    def progress(self) -> dict[str, Any]:
        return {
            stick: {
                "min_us": self._lo.get(c.channel),
                "max_us": self._hi.get(c.channel),
                "centre_us": None if self._centre is None else self._centre[c.channel - 1],
            }
            for stick, c in self.base.channels.items()
        } | {"frames": self.frames}

    def result(self) -> Calibration:
        if self._centre is None:
            raise ValueError("centre not captured: centre the sticks and capture the centre")
        channels = {}
        for stick, cal in self.base.channels.items():
            ch = cal.channel
            lo, hi = self._lo.get(ch), self._hi.get(ch)
            if lo is None or hi is None or hi - lo < self.MIN_SPAN_US:
                raise ValueError(
                    f"stick {stick!r} (channel {ch}) swept only "
                    f"{0 if lo is None or hi is None else hi - lo} µs; "
                    f"move it to both ends (≥ {self.MIN_SPAN_US} µs)"
                )
            centre = self._centre[ch - 1]
            if stick == "main":  # the throttle rests low: its centre is the mid-travel
                centre = (lo + hi) // 2
            if not lo < centre < hi:
                raise ValueError(
                    f"stick {stick!r} (channel {ch}): centre {centre} µs is "
                    f"not between min {lo} and max {hi}"
                )
            channels[stick] = replace(cal, min_us=lo, centre_us=centre, max_us=hi)
        return Calibration(channels)
