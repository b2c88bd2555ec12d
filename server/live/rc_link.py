"""The RC serial link and its calibration: the Arduino's port, the saved calibration,
and the guided min/centre/max capture (DESIGN.md §3, §5 ``/api/flight/calibration``)."""

from __future__ import annotations

import sys
from pathlib import Path

from server.live.clock import Clock
from server.live.errors import InputUnavailable
from server.live.inputs.base import LinkStatus
from server.live.inputs.calibration import Calibration, CalibrationCapture
from server.live.inputs.serial_rc import SerialRCSource
from sim import AirshipParams


class RCLink:
    """The serial RC input (``None`` until a port is chosen) and its calibration.

    Args:
        calibration_path: where the calibration is loaded from and saved to (JSON).
        port, baud: the Arduino's serial port (``None``: none yet) and baud.
        clock: the one clock; params: ``sim.AirshipParams`` (default ``AirshipParams()``).
    """

    def __init__(
        self,
        calibration_path: Path,
        port: str | None,
        baud: int,
        clock: Clock,
        params: AirshipParams | None = None,
    ) -> None:
        self.calibration_path = calibration_path
        self.clock = clock
        self.params = params
        try:
            self.calibration = Calibration.load(calibration_path)
        except ValueError as exc:
            print(f"airship-studio: {exc}; using the default calibration", file=sys.stderr)
            self.calibration = Calibration()
        self.serial: SerialRCSource | None = None
        if port:
            self.serial = self._make_serial(port, baud)
        self._capture: CalibrationCapture | None = None

    def _make_serial(self, port: str, baud: int) -> SerialRCSource:
        return SerialRCSource(port, baud, self.calibration, clock=self.clock, params=self.params)

    def open(self) -> None:
        if self.serial is not None:
            self.serial.connect()

    def close(self) -> None:
        if self.serial is not None:
            self.serial.disconnect()

    def link_status(self) -> LinkStatus | None:
        return None if self.serial is None else self.serial.link_status()

    def reconnect(self, port: str, baud: int) -> LinkStatus:
        """Switch the link to ``port``/``baud`` (the caller checks it is not flying)."""
        new = self._make_serial(port, baud)
        old, self.serial = self.serial, new
        if old is not None:
            old.disconnect()
        new.connect()
        return new.link_status()

    def set_calibration(self, data: object) -> Calibration:
        """Validate, save and apply a calibration (ValueError and no change when bad)."""
        calibration = Calibration.from_json(data)
        calibration.save(self.calibration_path)
        self._apply(calibration)
        return calibration

    def _apply(self, calibration: Calibration) -> None:
        self.calibration = calibration
        if self.serial is not None:
            self.serial.set_calibration(calibration)

    def capture_step(self, step: str) -> dict[str, object]:
        """One step of the guided min/centre/max capture: ``begin``, ``centre``,
        ``finish`` (saves and applies the result) or ``cancel``; InputUnavailable without
        a port, ValueError for a step out of order (the capture keeps going)."""
        serial = self.serial
        if serial is None:
            raise InputUnavailable("no serial port configured: calibration needs the RC link")
        if step == "begin":
            self._capture = serial.begin_capture()
            return {"step": "begin", "progress": self._capture.progress()}
        capture = self._capture
        if capture is None:
            raise ValueError("no capture in progress: begin one first")
        if step == "centre":
            capture.capture_centre()
            return {"step": "centre", "progress": capture.progress()}
        if step == "cancel":
            serial.end_capture()
            self._capture = None
            return {"step": "cancel"}
        calibration = capture.result()  # "finish"; ValueError keeps the capture going
        serial.end_capture()
        self._capture = None
        calibration.save(self.calibration_path)
        self._apply(calibration)
        return {"step": "finish", "calibration": calibration.to_json()}

    @property
    def capturing(self) -> bool:
        return self._capture is not None

    def capture_progress(self) -> dict[str, object]:
        """The running capture's extremes so far (``{"capturing": false}`` when none)."""
        capture = self._capture
        if capture is None:
            return {"capturing": False}
        return {"capturing": True, "progress": capture.progress()}
