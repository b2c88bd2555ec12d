"""Firmware in the loop: ``server/arduino/rc_reader.ino`` built for the ATmega328P runs
on a simulated board (``simboard``, libsimavr, 16 MHz paced to the wall clock) whose
receiver pins D2–D5 get 50 Hz RC pulses and whose UART is the pty that
``airship-studio serve --serial`` reads (DESIGN.md §3)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from server.arduino.board import SimBoard, Tx
from server.live.inputs.calibration import Calibration
from server.recording.reader import Recording, read_recording
from server.recording.schemas import STATE_FIELDS
from server.recording.store import recording_path
from sim import sticks_to_command
from tests.server.conftest import Served, start_studio
from tests.server.test_serial import FakeArduino, wait_for

#: the sketch's timing (rc_reader.ino): a line every FRAME_S; silent once a channel has
#: had no valid pulse for STALE_S (counted in frames: the last line 80-100 ms after it)
FRAME_S, STALE_S = 0.020, 0.100
#: one byte at 115200 8N1, s: a tx report comes with the line's last byte
BYTE_S = 10 / 115200
#: a width arrives within 4 µs: timer 1's 0.5 µs tick and the rounding to whole µs
#: (≤ 1 µs together), plus what is left of the pin-change interrupt (~7 µs long) when the
#: next channel rises before it ends (3 µs at a 4 µs gap between channels)
TOL_US = 4
#: the widths of the width test; not all multiples of the old sketch's 4 µs micros()
LEVELS = (1000, 1003, 1250, 1501, 1750, 1998, 2000)
STEADY = (1500, 1600, 1400, 1700)  # ch1 aileron, ch2 elevator, ch3 throttle, ch4 rudder


def frame_of(line: bytes) -> tuple[int, ...]:
    return tuple(int(v) for v in line.split(b","))


def applied_command(pwm: list[int]) -> tuple[float, float, float]:
    """What the studio applies for a frame: calibration, then ``sim.sticks_to_command``."""
    cmd = sticks_to_command(*Calibration().apply(tuple(pwm)))
    return float(cmd.thrust_main), float(cmd.tilt), float(cmd.thrust_tail)


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBoard, Served, Path]]:
    tmp = tmp_path_factory.mktemp("firmware")
    board = SimBoard(tmp / "ttyBOARD")
    try:
        served = start_studio(tmp, "--serial", str(board.link))
        try:
            wait_for(served, lambda s: s["link"] and s["link"]["ok"])
            assert board.send("trace on") == "ok"
            yield board, served, tmp
        finally:
            served.stop()
    finally:
        board.close()


def fly(served: Served) -> None:
    code, body = served.call(
        "POST", "/api/flight/start", {"task": "waypoint-x+7.0", "input": "serial", "pilot": "rc"}
    )
    assert code == 201, body


def tx_after(board: SimBoard, wall_s: float, skip: int = 0) -> tuple[float, bytes]:
    """The first line the board sent after ``wall_s`` (after ``skip`` more): its wall
    time and the line."""

    def sent() -> list[Tx]:
        return [t for t in board.tx if t.wall_s > wall_s]

    board.wait_for("a line", lambda: len(sent()) > skip)
    with board._cond:
        line = sent()[skip]
    return line.wall_s, line.line


@pytest.mark.parametrize("gap_us", [0, 4, 8])
def test_widths_arrive_as_the_applied_sticks(
    rig: tuple[SimBoard, Served, Path], gap_us: int
) -> None:
    """Every channel at 1000–2000 µs: the line the sketch sends is within TOL_US of the
    pulses, and the studio applies exactly that line. The old sketch (micros() in a long
    interrupt) was 14–18 µs off at an 8 µs gap."""
    board, served, _ = rig
    assert board.send(f"gap {gap_us}") == "ok"
    malformed = served.call("GET", "/api/flight")[1]["link"]["malformed"]
    fly(served)
    try:
        for step in range(len(LEVELS)):
            widths = tuple(LEVELS[(step + 2 * ch) % len(LEVELS)] for ch in range(4))
            edge = board.set_widths(*widths)
            _, line = tx_after(board, edge, skip=1)  # a print tick just before the edge's
            # interrupt ran would still carry the old width
            sent = frame_of(line)
            assert np.all(np.abs(np.subtract(sent, widths)) <= TOL_US), (widths, sent)
            status = wait_for(served, lambda s, f=sent: tuple(s["pilot_input"]["pwm"]) == f)
            pi = status["pilot_input"]
            assert pi["link_ok"]
            assert (pi["thrust_main_cmd"], pi["tilt_cmd"], pi["thrust_tail_cmd"]) == pytest.approx(
                applied_command(pi["pwm"]), abs=1e-12
            )
        assert served.call("GET", "/api/flight")[1]["link"]["malformed"] == malformed
    finally:
        served.call("POST", "/api/flight/stop")
        board.send("gap 0")


#: the sweep: (seconds from its start, throttle ch3, rudder ch4), elevator centred; each
#: step held 0.25 s, so that a stall of the flight loop on a loaded machine (it applies the
#: newest frame when it wakes) cannot skip a step on either path
SWEEP = [(0.0, 1000, 1500)] + [
    (0.2 + 0.25 * k, 1200 + 100 * k, 1500 if k < 2 else 1800) for k in range(8)
]
SWEEP_S = 2.5
#: a physics step, s: when a frame that arrived is applied
STEP_S = 0.01


def run_sweep(
    served: Served, recordings: Path, set_sticks: Callable[[int, int], None]
) -> Recording:
    """Fly SWEEP; returns the flight's recording."""
    set_sticks(1000, 1500)
    time.sleep(0.1)
    fly(served)
    t0 = time.monotonic()
    try:
        for at, throttle, rudder in SWEEP:
            time.sleep(max(0.0, t0 + at - time.monotonic()))
            set_sticks(throttle, rudder)
        time.sleep(max(0.0, t0 + SWEEP_S - time.monotonic()))
    finally:
        code, stop = served.call("POST", "/api/flight/stop")
    assert code == 200, stop
    return read_recording(recording_path(recordings, stop["recording_id"]))


def steps(rec: Recording) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """When each new frame was first applied (flight time, s), and the frames."""
    first = [i for i in range(len(rec.pwm)) if i == 0 or rec.pwm[i] != rec.pwm[i - 1]]
    return rec.t_cmd[first], [rec.pwm[i] for i in first]


def test_a_stick_sweep_flies_as_through_the_pty_path(rig: tuple[SimBoard, Served, Path]) -> None:
    """The same sweep through the simulated board and through a pty fed by Python: the
    same frames are applied (within TOL_US), and the board's x and heading, from the
    first throttle step on, stay within the pty run's own shifted by the largest
    difference in when a step was applied (each path adds its own delay: a receiver
    frame, a print period and the line on the board, ≤ 42 ms)."""
    board, served, tmp = rig

    def board_sticks(throttle: int, rudder: int) -> None:
        assert board.send(f"w 1500 1500 {throttle} {rudder}") == "ok"

    fake = FakeArduino(tmp / "ttyFAKE")
    try:
        on_board = run_sweep(served, tmp / "recordings", board_sticks)
        code, _ = served.call("PUT", "/api/flight/serial", {"port": str(fake.link), "baud": 115200})
        assert code == 200
        wait_for(served, lambda s: s["link"]["ok"] and s["link"]["port"] == str(fake.link))

        def fake_sticks(throttle: int, rudder: int) -> None:
            fake.line = f"1500,1500,{throttle},{rudder}\n".encode()

        on_pty = run_sweep(served, tmp / "recordings", fake_sticks)
    finally:
        served.call("PUT", "/api/flight/serial", {"port": str(board.link), "baud": 115200})
        fake.close()
    wait_for(served, lambda s: s["link"]["ok"] and s["link"]["port"] == str(board.link))

    at_board, frames_board = steps(on_board)
    at_pty, frames_pty = steps(on_pty)
    assert len(frames_board) == len(frames_pty) == len(SWEEP)
    assert np.all(np.abs(np.subtract(frames_board, frames_pty)) <= TOL_US)
    # from the first throttle step on; each later step came with its own delay on either
    # path (transport, the test's own timing): the board's run may lead or lag by up to
    # the largest difference, and a physics step
    t_board, t_pty = on_board.t - at_board[1], on_pty.t - at_pty[1]
    shift = float(np.max(np.abs((at_board[1:] - at_board[1]) - (at_pty[1:] - at_pty[1]))))
    shift += STEP_S
    assert shift < 0.5  # a frame older than the failsafe would be a lost frame

    x, psi = STATE_FIELDS.index("x"), STATE_FIELDS.index("psi")
    assert on_pty.state[-1, x] > 0.002 and on_pty.state[-1, psi] > 0.002  # moved, turned
    keep = (t_board > shift) & (t_board < t_pty[-1] - shift)
    assert t_board[keep][-1] - t_board[keep][0] > 1.0  # most of the sweep compared
    for col in (x, psi):  # both monotone over the sweep
        early = np.interp(t_board[keep] - shift, t_pty, on_pty.state[:, col])
        late = np.interp(t_board[keep] + shift, t_pty, on_pty.state[:, col])
        value = on_board.state[keep, col]
        assert np.all((early - 1e-6 <= value) & (value <= late + 1e-6)), (
            STATE_FIELDS[col],
            shift,
            np.max(early - value),
            np.max(value - late),
        )


def test_receiver_off_silences_the_sketch_then_failsafe_and_recovery(
    rig: tuple[SimBoard, Served, Path],
) -> None:
    board, served, _ = rig
    board.set_widths(*STEADY)
    fly(served)
    try:
        flying = wait_for(
            served,
            lambda s: s["pilot_input"]["link_ok"] and tuple(s["pilot_input"]["pwm"]) == STEADY,
        )
        tilt = flying["pilot_input"]["tilt_cmd"]
        n_last = len(board.last)
        assert board.send("off") == "ok"
        board.wait_for("the receiver off", lambda: len(board.last) > n_last)
        last_pulse_sim, _ = board.last[n_last]
        lost = wait_for(served, lambda s: not s["pilot_input"]["link_ok"], timeout_s=3.0)
        seen = time.monotonic()
        with board._cond:
            last_tx = board.tx[-1]
        # the sketch: silent once a channel has had no pulse for STALE_S, not before;
        # channel 1's last pulse ended the other three widths before channel 4's
        earliest = last_pulse_sim - sum(STEADY[1:]) * 1e-6
        assert STALE_S - FRAME_S <= last_tx.sim_s - earliest
        assert last_tx.sim_s - last_pulse_sim <= STALE_S + 20 * BYTE_S
        # the studio: failsafe 0.5 s after the last frame (+ polling and the 100 Hz step)
        assert 0.45 <= seen - last_tx.wall_s <= 0.5 + 0.25
        pi = lost["pilot_input"]
        assert pi["thrust_main_cmd"] == 0.0 and pi["thrust_tail_cmd"] == 0.0
        assert pi["tilt_cmd"] == pytest.approx(tilt, abs=1e-12)  # tilt held
        assert lost["link"]["ok"] is False and lost["link"]["last_frame_age_s"] >= 0.5

        on = time.monotonic()
        on_sim = float(board.send("stat").split()[1].split("=")[1])  # sim_s, just before
        assert board.send("on") == "ok"
        back = wait_for(
            served,
            lambda s: s["pilot_input"]["link_ok"] and tuple(s["pilot_input"]["pwm"]) == STEADY,
            timeout_s=3.0,
        )
        assert back["state"] == "flying" and back["pilot_input"]["thrust_main_cmd"] > 0
        board.wait_for("a line", lambda: board.tx[-1].wall_s > on)
        with board._cond:
            first = next(t for t in board.tx if t.wall_s > on)
        assert frame_of(first.line) == STEADY
        # the first line once every channel has pulsed again: the next receiver frame,
        # its four pulses, the next print tick and the line (simulated time)
        assert first.sim_s - on_sim <= FRAME_S + sum(STEADY) * 1e-6 + FRAME_S + 20 * BYTE_S
    finally:
        board.send("on")
        served.call("POST", "/api/flight/stop")


def test_glitches_are_rejected_by_the_sketch_never_applied(
    rig: tuple[SimBoard, Served, Path],
) -> None:
    """A 300 µs and a 3000 µs pulse and a missing pulse (one frame, three frames): the
    sketch keeps the last valid width; a channel missing longer than STALE_S silences
    it (no line, no failsafe that short). The studio applies only STEADY."""
    board, served, _ = rig
    board.set_widths(*STEADY)
    fly(served)
    try:
        before = wait_for(served, lambda s: tuple(s["pilot_input"]["pwm"]) == STEADY)["link"]
        start = time.monotonic()
        applied: set[tuple[int, ...]] = set()
        for glitch in ("3 300", "3 3000", "2 0", "4 0 3", "1 2900 2", "3 0 10"):
            assert board.send(f"glitch {glitch}") == "ok"
            end = time.monotonic() + 0.35
            while time.monotonic() < end:
                s = served.call("GET", "/api/flight")[1]
                applied.add(tuple(s["pilot_input"]["pwm"]))
                assert s["pilot_input"]["link_ok"]
                time.sleep(0.01)
        after = served.call("GET", "/api/flight")[1]["link"]
        with board._cond:
            sent = [t for t in board.tx if t.wall_s > start]
        assert {frame_of(t.line) for t in sent} == {STEADY}
        assert applied == {STEADY}
        assert after["malformed"] == before["malformed"]
        assert after["frames"] > before["frames"] + 0.8 * len(sent) - 5
        gaps = np.diff([t.sim_s for t in sent])
        # one silence, for the 10 frames without channel 3: from the last line (80-100 ms
        # after its last pulse) to the first after its next pulse (10 frames on), s
        missing = 10 * FRAME_S
        assert np.sum(gaps > 1.5 * FRAME_S) == 1
        assert missing + FRAME_S - STALE_S <= gaps.max() <= missing + 3 * FRAME_S - STALE_S + 0.002
    finally:
        served.call("POST", "/api/flight/stop")
