"""Bench rows of the recordings area.

- ``add() per physics step``: the cost the flight loop pays for recording, one
  ``SessionRecorder.add`` per step, against a no-op recorder's ``add`` in the
  same run (ratio = baseline / value, < 1: slower than doing nothing).
- ``physics step, recorded``: a FlightSession step with the recorder (its
  writer thread competing for the GIL) against the same step unrecorded.
- ``read 60 s recording``: ``read_recording`` of a 60 s flight into arrays
  (return included) against a plain ``mcap`` iteration of the same file.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from server.cli.benchmarks import BenchRow

FLIGHT_S = 60.0  # s of sim time in the recorded flight


class _NoOpRecorder:
    """The baseline: a recorder that does nothing."""

    error: str | None = None

    def add(self, sample: Any) -> None:
        pass

    def finish(self) -> dict[str, Any]:
        return {}


def _session(recorder: Any) -> Any:
    from server.live.flight import FlightSession
    from server.live.inputs.synthetic import SyntheticSource
    from sim import make_task

    task = make_task("waypoint-x+7.0")
    return FlightSession(task, SyntheticSource(task, seed=0), recorder)


def _time_steps(recorder: Any, steps: int) -> float:
    session = _session(recorder)
    t0 = time.perf_counter()
    for _ in range(steps):
        session.step()
    return (time.perf_counter() - t0) / steps


def rows(quick: bool) -> list[BenchRow]:
    from mcap.reader import make_reader

    from server.recording.reader import read_recording
    from server.recording.writer import SessionRecorder

    meta = {"task": {"kind": "waypoint", "x": 7.0}, "pilot": "bench", "source": "pilot"}
    steps = round(FLIGHT_S / 0.01)
    repeats = 1 if quick else 3
    out: list[BenchRow] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        # samples of a real flight, then add() alone: recorder vs no-op
        session = _session(None)
        samples = [session.step() for _ in range(steps)]
        add_s, noop_s = [], []
        for k in range(repeats):
            rec = SessionRecorder.start(folder, f"add{k}", meta)
            t0 = time.perf_counter()
            for s in samples:
                rec.add(s)
            add_s.append((time.perf_counter() - t0) / steps)
            rec.finish()
            noop = _NoOpRecorder()
            t0 = time.perf_counter()
            for s in samples:
                noop.add(s)
            noop_s.append((time.perf_counter() - t0) / steps)
        add_us, noop_us = min(add_s) * 1e6, min(noop_s) * 1e6
        out.append(BenchRow(
            "recording", "add() per physics step", add_us, "µs", "no-op add", noop_us,
            goal="< 20 µs (0.2 % of the 10 ms step)", met=add_us < 20.0,
            note="ratio = baseline / value",
        ))  # fmt: skip
        # whole physics steps, recorded (writer thread running) vs not
        rec_steps, bare_steps = [], []
        for k in range(repeats):
            rec = SessionRecorder.start(folder, f"step{k}", meta)
            rec_steps.append(_time_steps(rec, steps))
            rec.finish()
            bare_steps.append(_time_steps(None, steps))
        rec_us, bare_us = min(rec_steps) * 1e6, min(bare_steps) * 1e6
        out.append(BenchRow(
            "recording", "physics step, recorded", rec_us, "µs", "unrecorded step", bare_us,
            goal="< 10 ms/step (real time at 100 Hz)", met=rec_us < 10_000,
            note="includes the writer thread's GIL share; ratio = baseline / value",
        ))  # fmt: skip
        path = folder / "step0.mcap"
        read_s, iter_s = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            read_recording(path)
            read_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            with open(path, "rb") as f:
                for _msg in make_reader(f).iter_messages():
                    pass
            iter_s.append(time.perf_counter() - t0)
        read_v, iter_v = min(read_s), min(iter_s)
        out.append(BenchRow(
            "recording", f"read {FLIGHT_S:.0f} s recording → arrays", read_v, "s",
            "mcap iter_messages", iter_v, goal="< 1 s", met=read_v < 1.0,
            note="JSON decode, arrays, sim.reward per sample; ratio = baseline / value",
        ))  # fmt: skip
    return out
