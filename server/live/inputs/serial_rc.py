"""The RC transmitter through the Arduino serial link (DESIGN.md §3, Ch. 5.3.2).

The Arduino (``server/arduino/rc_reader.ino``) prints one ASCII line per RC
frame, ~50 Hz: pulse widths in µs, channel 1 first, separated by commas,
spaces or tabs, ending in ``\\n`` (a ``\\r`` before it is ignored). A reader
thread parses the lines; a frame is valid when it has at least as many
integers as the highest mapped channel and every value is within the valid
frame range of ``sim.rc``; anything else is counted as malformed and never applied.
With no valid frame for :data:`FAILSAFE_S` the source is in failsafe: main and
tail thrust zero, tilt held. When the port disappears the thread closes it
and reopens it as soon as it comes back.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

import serial

from server.live.clock import Clock
from server.live.inputs.base import LinkStatus, PilotInput, StickSource
from server.live.inputs.calibration import Calibration, CalibrationCapture
from sim.rc import FRAME_MAX_US, FRAME_MIN_US

if TYPE_CHECKING:
    from sim import AirshipParams, AirshipState, TargetPose

#: no valid frame for this long → failsafe, s (DESIGN.md §3)
FAILSAFE_S = 0.5
#: a line longer than this without a newline is garbage, bytes
MAX_LINE_BYTES = 256
#: wait between attempts to reopen a lost port, s
REOPEN_S = 0.25

#: a frame: ASCII decimal fields, each pair separated by one comma (blanks around it
#: allowed) or by blanks alone; no sign, no ``_``, no empty field
_FRAME = re.compile(rb"[0-9]+(?:(?:[ \t]*,[ \t]*|[ \t]+)[0-9]+)*")
_FIELD = re.compile(rb"[0-9]+")


def parse_frame(line: bytes, required: int) -> tuple[int, ...] | None:
    """One line (without ``\\n``) → the pulse widths, µs; ``None`` if malformed."""
    text = line.rstrip(b"\r").strip(b" \t")
    if len(text) > MAX_LINE_BYTES or _FRAME.fullmatch(text) is None:
        return None
    values = tuple(int(p) for p in _FIELD.findall(text))
    if len(values) < required or not all(FRAME_MIN_US <= v <= FRAME_MAX_US for v in values):
        return None
    return values


class SerialRCSource(StickSource):
    """The serial RC link as an input source.

    Args:
        port: serial device (e.g. ``/dev/ttyUSB0``).
        baud: baud rate (115200, DESIGN.md §3).
        calibration: channel map and calibration.
        clock: wall clock for frame ages and the failsafe.
        params: ``sim.AirshipParams`` for ``sim.sticks_to_command``.
        on_frame: called on the reader thread with each valid raw frame
            (used by the bench to timestamp frames).
    """

    name = "serial"

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        calibration: Calibration | None = None,
        clock: Clock | None = None,
        params: AirshipParams | None = None,
        on_frame: Callable[[tuple[int, ...]], None] | None = None,
    ) -> None:
        super().__init__(params)
        self.port = port
        self.baud = baud
        self.calibration = calibration or Calibration()
        self.clock = clock or Clock()
        self.on_frame = on_frame
        self.frames = 0
        self.malformed = 0
        self.last_error: str | None = None
        self._raw: tuple[int, ...] = ()
        self._last_frame_wall: float | None = None
        self._held_tilt_cmd: float | None = None
        self._capture: CalibrationCapture | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- lifecycle -------------------------------------------------------
    def connect(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"serial-{self.port}", daemon=True)
        self._thread.start()

    def disconnect(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
            self._thread = None

    def is_connected(self) -> bool:
        return self._thread is not None

    # -- calibration -----------------------------------------------------
    def set_calibration(self, calibration: Calibration) -> None:
        with self._lock:
            self.calibration = calibration

    def begin_capture(self) -> CalibrationCapture:
        """Start a guided min/centre/max capture (frames are still applied)."""
        capture = CalibrationCapture(self.calibration)
        with self._lock:
            self._capture = capture
        return capture

    def end_capture(self) -> None:
        with self._lock:
            self._capture = None

    # -- the reader thread -----------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ser = serial.Serial(self.port, self.baud, timeout=0.05)
            except (serial.SerialException, OSError, ValueError) as exc:  # ValueError: a NUL
                self.last_error = f"cannot open {self.port}: {exc}"
                self._stop.wait(REOPEN_S)
                continue
            self.last_error = None
            try:
                self._read_lines(ser)
            except (serial.SerialException, OSError) as exc:
                self.last_error = f"{self.port} lost: {exc}"
            finally:
                try:
                    ser.close()
                except (serial.SerialException, OSError):
                    pass
            self._stop.wait(REOPEN_S)

    def _read_lines(self, ser: serial.Serial) -> None:
        buf = b""
        while not self._stop.is_set():
            chunk = ser.read(ser.in_waiting or 1)
            if not chunk:
                continue
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                self.feed_line(line)
            if len(buf) > MAX_LINE_BYTES:
                self.malformed += 1
                buf = b""

    def feed_line(self, line: bytes) -> bool:
        """Apply one received line; returns whether it was a valid frame."""
        with self._lock:
            calibration, capture = self.calibration, self._capture
        frame = parse_frame(line, calibration.required_channels)
        if frame is None:
            self.malformed += 1
            return False
        sticks = calibration.apply(frame)
        with self._lock:
            self._raw = frame
            self._sticks = sticks
            self._fresh = True
            self._last_frame_wall = self.clock.now()
            self.frames += 1
            if capture is not None:
                capture.add(frame)
        if self.on_frame is not None:
            self.on_frame(frame)
        return True

    # -- the loop's side -------------------------------------------------
    def _frame_age(self) -> float | None:
        last = self._last_frame_wall
        return None if last is None else self.clock.now() - last

    def link_ok(self) -> bool:
        age = self._frame_age()
        return age is not None and age <= FAILSAFE_S

    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> PilotInput:
        from sim import sticks_to_command

        ok = self.link_ok()
        with self._lock:
            sticks, raw, fresh = self._sticks, self._raw, self._fresh
            self._fresh = False
        cmd = sticks_to_command(*sticks, self._params)
        if ok:
            self._held_tilt_cmd = float(cmd.tilt)
            main, tilt, tail = float(cmd.thrust_main), float(cmd.tilt), float(cmd.thrust_tail)
        else:  # failsafe: main and tail off, tilt held (DESIGN.md §3)
            held = self._held_tilt_cmd
            main, tail = 0.0, 0.0
            tilt = float(cmd.tilt) if held is None else held
        return PilotInput(
            t=now_s,
            source=self.name,
            pwm=raw,
            thrust_main_cmd=main,
            tilt_cmd=tilt,
            thrust_tail_cmd=tail,
            link_ok=ok,
            fresh=fresh and ok,
        )

    def link_status(self) -> LinkStatus:
        return LinkStatus(
            ok=self.link_ok(),
            port=self.port,
            frames=self.frames,
            malformed=self.malformed,
            last_frame_age_s=self._frame_age(),
            error=self.last_error,
        )
