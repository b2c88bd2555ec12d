"""The RC serial link end to end: a pseudo-terminal pair stands in for the Arduino
(DESIGN.md §3) and feeds `airship-studio serve --serial` at 50 Hz."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from tests.server.conftest import Served, start_studio, wait_until

NEUTRAL = b"1500,1500,1000,1500\r\n"  # ch1 aileron, ch2 elevator, ch3 throttle low, ch4 rudder
THROTTLE_UP = b"1500,1500,1900,1500\r\n"


class FakeArduino:
    """A pty pair behind a symlink (the 'port'); sends the current line at 50 Hz."""

    def __init__(self, link: Path) -> None:
        self.link = link
        self.line = NEUTRAL
        self.sending = threading.Event()
        self.sending.set()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.written = 0
        self.last_write = 0.0
        self._open()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _open(self) -> None:
        self.master, self.slave = os.openpty()
        tmp = self.link.with_suffix(".new")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, self.link)

    def unplug(self) -> None:
        with self._lock:
            os.close(self.master)
            os.close(self.slave)
            self.link.unlink()
            self.master = -1

    def plug_in(self) -> None:
        with self._lock:
            self._open()

    def send_raw(self, data: bytes) -> None:
        with self._lock:
            os.write(self.master, data)

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                if self.sending.is_set() and self.master >= 0:
                    try:
                        os.write(self.master, self.line)
                        self.written += 1
                        self.last_write = time.monotonic()
                    except OSError:
                        pass
            next_t += 0.02  # 50 Hz, the RC frame rate
            time.sleep(max(0.0, next_t - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1)
        if self.master >= 0:
            os.close(self.master)
            os.close(self.slave)


def wait_for(served: Served, predicate: Any, timeout_s: float = 10.0) -> dict[str, Any]:
    """The flight status once ``predicate(status)`` holds (polled at 50 Hz by conftest's
    ``wait_until``). A predicate that reads a field not there yet (``pilot_input`` is
    None until the link's first frame reaches the loop) counts as not met."""
    last: list[dict[str, Any]] = []

    def met() -> bool:
        last[:] = [served.call("GET", "/api/flight")[1]]
        try:
            return bool(predicate(last[0]))
        except (KeyError, TypeError):
            return False

    assert wait_until(met, within_s=timeout_s, every_s=0.02), (
        f"condition not met in {timeout_s} s; last status {last[0]}"
    )
    return last[0]


def test_rc_link_flies_counts_garbage_fails_safe_and_recovers(tmp_path: Path) -> None:
    arduino = FakeArduino(tmp_path / "ttyARDUINO")
    served = start_studio(tmp_path, "--serial", str(tmp_path / "ttyARDUINO"))
    try:
        idle = wait_for(served, lambda s: s["link"] and s["link"]["ok"])
        assert idle["state"] == "idle" and idle["link"]["port"] == str(tmp_path / "ttyARDUINO")
        code, body = served.call(
            "POST",
            "/api/flight/start",
            {"task": "waypoint-x+7.0", "input": "serial", "pilot": "rc"},
        )
        assert code == 201, body

        # throttle up (ch3 1900 us): the airship moves forward (NED +x)
        arduino.line = THROTTLE_UP
        flying = wait_for(served, lambda s: s["sim"] and s["sim"]["x"] > 0.1)
        assert flying["sim"]["u"] > 0.0 and flying["pilot_input"]["pwm"] == [1500, 1500, 1900, 1500]
        assert flying["pilot_input"]["thrust_main_cmd"] > 0.0 and flying["link"]["ok"]

        # garbage, partial lines and out-of-range values: counted, never applied
        before = served.call("GET", "/api/flight")[1]["link"]
        bad = [
            b"garbage\n",
            b"1500,1500\n",
            b"1500,1500,2500,1500\n",
            b"1500,1500,700,1500\r\n",
            b"\x00\xff\xfe\n",
            b"15\n",
            b"1500;1500;1900;1500\n",
        ]
        arduino.sending.clear()
        time.sleep(0.05)
        for line in bad:
            arduino.send_raw(line)
        arduino.sending.set()
        after = wait_for(served, lambda s: s["link"]["malformed"] >= before["malformed"] + len(bad))
        assert after["link"]["malformed"] == before["malformed"] + len(bad)
        assert after["link"]["ok"] and after["pilot_input"]["pwm"] == [1500, 1500, 1900, 1500]
        wait_for(served, lambda s: s["link"]["frames"] > after["link"]["frames"])  # still flying

        # silence: failsafe within 0.5 s of the last frame (main and tail off, tilt held)
        arduino.sending.clear()
        time.sleep(0.03)
        last = arduino.last_write
        lost = wait_for(served, lambda s: not s["pilot_input"]["link_ok"], timeout_s=3.0)
        waited = time.monotonic() - last
        assert 0.45 <= waited <= 0.5 + 0.25  # 0.5 s + polling and the 100 Hz step
        assert lost["link"]["ok"] is False
        assert lost["pilot_input"]["link_ok"] is False
        assert lost["pilot_input"]["thrust_main_cmd"] == 0.0
        assert lost["pilot_input"]["thrust_tail_cmd"] == 0.0
        assert lost["link"]["last_frame_age_s"] >= 0.5

        # the link recovers with the next frames
        arduino.sending.set()
        wait_for(served, lambda s: s["link"]["ok"] and s["pilot_input"]["thrust_main_cmd"] > 0)

        # unplug the Arduino: failsafe; plug it back in: the studio reopens the port
        arduino.unplug()
        wait_for(served, lambda s: not s["link"]["ok"], timeout_s=3.0)
        time.sleep(0.5)
        arduino.plug_in()
        # the link status (serial thread) and the applied input (the next physics step) are
        # read a moment apart: wait for both rather than assume their order
        back = wait_for(
            served, lambda s: s["link"]["ok"] and s["pilot_input"]["link_ok"], timeout_s=5.0
        )
        assert back["state"] == "flying" and back["pilot_input"]["thrust_main_cmd"] > 0
        code, stop = served.call("POST", "/api/flight/stop")
        assert code == 200 and stop["duration_s"] > 1.0
    finally:
        served.stop()
        arduino.close()


def test_guided_calibration_over_the_link_is_saved_and_applied(tmp_path: Path) -> None:
    arduino = FakeArduino(tmp_path / "ttyARDUINO")
    served = start_studio(tmp_path, "--serial", str(tmp_path / "ttyARDUINO"))
    try:
        wait_for(served, lambda s: s["link"] and s["link"]["ok"])
        assert served.call("POST", "/api/flight/calibration/capture", {"step": "centre"})[0] == 422
        assert served.call("POST", "/api/flight/calibration/capture", {"step": "begin"})[0] == 200
        # the pilot sweeps: elevator 1100..1900, throttle 1050..1950, rudder 1000..2000
        for line in (b"1500,1100,1050,1000\n", b"1500,1900,1950,2000\n"):
            arduino.line = line
            time.sleep(0.15)
        progress = served.call("GET", "/api/flight/calibration/capture")[1]
        assert progress["capturing"] and progress["progress"]["tilt"]["min_us"] == 1100
        assert (
            served.call("POST", "/api/flight/calibration/capture", {"step": "finish"})[0] == 422
        )  # centre not captured yet
        arduino.line = b"1500,1520,1050,1490\n"  # sticks centred, throttle low
        time.sleep(0.15)
        assert served.call("POST", "/api/flight/calibration/capture", {"step": "centre"})[0] == 200
        code, done = served.call("POST", "/api/flight/calibration/capture", {"step": "finish"})
        assert code == 200
        tilt = done["calibration"]["tilt"]
        assert (tilt["min_us"], tilt["centre_us"], tilt["max_us"]) == (1100, 1520, 1900)
        saved = json.loads((tmp_path / "calibration.json").read_text())
        assert saved == done["calibration"]
        assert served.call("GET", "/api/flight/calibration/capture")[1] == {"capturing": False}
        # applied: elevator at its calibrated max reads as full stick (2000 us) -> max tilt
        served.call("POST", "/api/flight/start", {"task": "waypoint-x+7.0", "input": "serial"})
        arduino.line = b"1500,1900,1050,1490\n"
        status = wait_for(served, lambda s: s["pilot_input"] and s["pilot_input"]["pwm"][1] == 1900)
        from sim import sticks_to_command

        top = sticks_to_command(1000, 2000, 1500)
        assert status["pilot_input"]["tilt_cmd"] == pytest.approx(top.tilt, abs=1e-9)
        served.call("POST", "/api/flight/stop")
    finally:
        served.stop()
        arduino.close()
