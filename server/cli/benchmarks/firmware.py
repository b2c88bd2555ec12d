"""Bench rows of the RC sketch on the simulated board (``server/arduino``), against the
pty path (lines a Python writer puts into a pseudo-terminal), in the same run.

* line rate: valid frames a second the serial source parses from the board (its 50 Hz
  print) and from the pty writer (50 Hz); ratio = value / baseline.
* latency: a pulse edge (the last falling edge of the first receiver frame with a new
  throttle width) until a 100 Hz physics step of a :class:`FlightLoop` applies that
  width; baseline: a line written into the pty until a step applies it. The receiver
  frame is 22 ms (a Spektrum receiver's), not in step with the sketch's 20 ms print, so
  the edges fall at every phase of it. ratio = baseline / value.
"""

from __future__ import annotations

import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from server.arduino.board import SimBoard
from server.cli.benchmarks import BenchRow
from server.live.flight import FlightLoop
from server.live.inputs.base import PilotInput
from server.live.inputs.serial_rc import SerialRCSource

AREA = "firmware"
RECEIVER_PERIOD_US = 22000


class _Applied(SerialRCSource):
    """The serial source, noting when a physics step first applies each throttle width."""

    def __init__(self, port: str) -> None:
        super().__init__(port)
        self.applied: dict[int, float] = {}

    def read(self, now_s: float, state: Any, pose: Any) -> PilotInput:
        out = super().read(now_s, state, pose)
        if out.link_ok and len(out.pwm) >= 3:
            self.applied.setdefault(out.pwm[2], time.monotonic())
        return out


def _fly(port: str, trials: int, rate_s: float, step: Any) -> tuple[list[float], float]:
    """Run a flight on ``port``: frames a second over ``rate_s``, then ``trials`` times
    ``step(k, width)``, which sets throttle ``width`` and returns its start time.
    Returns (start → applied per trial, s; frames a second)."""
    from sim import make_task

    source = _Applied(port)
    loop = FlightLoop()
    latencies: list[float] = []
    try:
        loop.start_thread()
        source.connect()
        deadline = time.monotonic() + 10
        while not source.link_ok() and time.monotonic() < deadline:
            time.sleep(0.01)
        loop.start(make_task("waypoint-x+7.0"), source, pilot="bench")
        frames0, t0 = source.frames, time.monotonic()
        time.sleep(rate_s)
        rate = (source.frames - frames0) / (time.monotonic() - t0)
        for k in range(trials):
            width = 1100 + 8 * (k % 100)  # a new throttle width every trial
            source.applied.pop(width, None)
            start = step(k, width)
            while width not in source.applied and time.monotonic() - start < 1.0:
                time.sleep(0.0005)
            if width in source.applied:
                latencies.append(source.applied[width] - start)
            time.sleep(0.005 * (k % 4))  # not phase-locked to the loops
        loop.stop()
    finally:
        loop.shutdown()
        source.disconnect()
    return latencies, rate


def _board(trials: int, rate_s: float) -> tuple[list[float], float, float]:
    """(latencies, s; frames a second; the board's simulated / wall seconds)."""
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "ttyBOARD"
        board = SimBoard(link, period_us=RECEIVER_PERIOD_US)
        try:
            latencies, rate = _fly(
                str(link),
                trials,
                rate_s,
                lambda k, width: board.set_widths(1500, 1500, width, 1500),
            )
            stat = dict(kv.split("=") for kv in board.send("stat").split()[1:])
            return latencies, rate, float(stat["sim_s"]) / float(stat["wall_s"])
        finally:
            board.close()


def _pty(trials: int, rate_s: float) -> tuple[list[float], float]:
    master, slave = os.openpty()
    line = [b"1500,1500,1000,1500\n"]

    def step(k: int, width: int) -> float:
        line[0] = f"1500,1500,{width},1500\n".encode()
        os.write(master, line[0])
        return time.monotonic()

    stop = threading.Event()

    def writer() -> None:  # the 50 Hz stream between the trials' own writes
        next_t = time.monotonic()
        while True:
            next_t += 0.02
            if stop.wait(max(0.0, next_t - time.monotonic())):
                return
            os.write(master, line[0])

    thread = threading.Thread(target=writer, daemon=True)
    thread.start()
    try:
        return _fly(os.ttyname(slave), trials, rate_s, step)
    finally:
        stop.set()
        thread.join(1)
        os.close(master)
        os.close(slave)


def _ms(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values) * 1e3, q))


def rows(quick: bool) -> list[BenchRow]:
    trials, rate_s = (20, 1.0) if quick else (100, 4.0)
    board, board_rate, realtime = _board(trials, rate_s)
    pty, pty_rate = _pty(trials, rate_s)
    out = [
        BenchRow(
            area=AREA,
            name="simulated board line rate",
            value=board_rate,
            unit="Hz",
            baseline="pty writer",
            baseline_value=pty_rate,
            higher_is_better=True,
            goal="50 Hz (DESIGN.md §3)",
            met=abs(board_rate - 50.0) < 2.5,
            note=f"valid frames a second parsed by the serial source over {rate_s:g} s; the "
            f"board ran at {realtime:.3f}x real time; ratio = value/baseline",
        )
    ]
    for q in (50, 95):
        out.append(
            BenchRow(
                area=AREA,
                name=f"pulse edge -> applied stick p{q}",
                value=_ms(board, q),
                unit="ms",
                baseline="pty line -> applied",
                baseline_value=_ms(pty, q),
                note=f"{len(board)}/{trials} widths; 22 ms receiver frames, 20 ms print, "
                "115200 baud, 100 Hz physics; ratio = baseline/value",
            )
        )
    return out
