"""The serial link refuses what is not a frame of DESIGN.md §3 (through a pseudo-terminal,
as the Arduino sends it), and a port name with a NUL never kills the reader thread."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.live.inputs.serial_rc import SerialRCSource, parse_frame
from server.settings import Settings
from server.studio import live_flight as Studio
from tests.server.conftest import LOCAL
from tests.server.test_serial import FakeArduino

LENIENT = [
    b"1_500,1500,1000,1500",
    b"+1500,1500,1000,1500",
    b"1500,,1500,1000,1500",
    b"1500, ,1000,1500",
    b",1500,1500,1000,1500",
    b"1500,1500,1000,1500,",
    b"\xd9\xa1500,1500,1000,1500",
]  # the last: an Arabic-Indic digit
FRAMES = [
    b"1500,1500,1000,1500",
    b"1500 1500 1000 1500",
    b"1500, 1500 ,1000,1500\r",
    b"\t1500,1500,1000,1500 ",
]


@pytest.mark.parametrize("line", LENIENT)
def test_lenient_lines_are_malformed(line: bytes) -> None:
    assert parse_frame(line, 4) is None


@pytest.mark.parametrize("line", FRAMES)
def test_frames_with_commas_or_blanks_are_frames(line: bytes) -> None:
    assert parse_frame(line, 4) == (1500, 1500, 1000, 1500)


def _wait(predicate: object, what: str) -> None:
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return
        time.sleep(0.01)
    raise AssertionError(f"not within 10 s: {what}")


def test_through_a_pty_lenient_lines_are_counted_never_applied(tmp_path: Path) -> None:
    arduino = FakeArduino(tmp_path / "ttyARDUINO")
    arduino.sending.clear()
    source = SerialRCSource(str(tmp_path / "ttyARDUINO"))
    source.connect()
    try:
        _wait(lambda: source.last_error is None and source.is_connected(), "port open")
        time.sleep(0.2)  # the reader has the port open and waits for bytes
        arduino.send_raw(b"1500,1500,1300,1500\n")
        _wait(lambda: source.frames == 1, "the first frame")
        for line in LENIENT:
            arduino.send_raw(line.replace(b"1000", b"1900") + b"\n")
        arduino.send_raw(b"1500 1500 1200 1500\r\n")
        _wait(lambda: source.frames == 2, "the last frame")
        assert source.malformed == len(LENIENT)
        assert source.link_status().as_dict()["frames"] == 2
        assert source._raw == (1500, 1500, 1200, 1500)  # no 1900 throttle ever applied
    finally:
        source.disconnect()
        arduino.close()


def test_a_nul_in_the_port_name_is_a_422_and_changes_nothing(tmp_path: Path) -> None:
    settings = Settings(recordings_dir=tmp_path / "rec", calibration_path=tmp_path / "c.json")
    studio = Studio(settings, record=False)
    with TestClient(create_app(settings, studio), base_url=LOCAL) as client:
        for port in ("\u0000", "/dev/tty\u0000USB0", "/dev/ttyUSB0\n"):
            r = client.put("/api/flight/serial", json={"port": port, "baud": 115200})
            assert r.status_code == 422, port
        assert studio.serial is None


def test_the_reader_thread_survives_a_port_it_cannot_open() -> None:
    """ValueError from the OS layer (a NUL) is an open failure: reported, retried."""
    source = SerialRCSource("/dev/tty\u0000USB0")
    source.connect()
    try:
        _wait(lambda: source.last_error is not None, "the error reported")
        assert "null byte" in source.last_error  # type: ignore[operator]
        time.sleep(0.6)  # two reopen periods
        assert source._thread is not None and source._thread.is_alive()
        assert source.link_status().as_dict()["error"] is not None
    finally:
        source.disconnect()
