"""The flight loop, its pacer and the frame conversion (server/live: clock, flight, frames)."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from server.live.clock import FakeClock, Pacer
from server.live.flight import FlightConflict, FlightLoop, FlightSession
from server.live.frames import ned_to_scene_pose, ned_to_scene_position
from server.live.inputs.api import ApiSource
from server.live.inputs.synthetic import SyntheticSource
from sim import make_task


class ListRecorder:
    """A recorder standing in for SessionRecorder (the seam of server/live/flight.py)."""

    def __init__(self) -> None:
        self.samples: list[Any] = []
        self.finished = 0
        self.error: str | None = None

    def add(self, sample: Any) -> None:
        self.samples.append(sample)

    def finish(self) -> dict[str, Any]:
        self.finished += 1
        return {"n": len(self.samples)}


def test_pacer_counts_due_ticks_exactly() -> None:
    clock = FakeClock()
    pacer = Pacer(clock, 0.01, max_catch_up=10)
    pacer.start()
    assert pacer.due() == 1  # tick 0 is due at once
    assert pacer.due() == 0
    clock.advance(0.035)  # ticks 1, 2, 3 (at 10, 20, 30 ms) are due
    assert pacer.due() == 3
    assert pacer.next_due_s() == pytest.approx(0.04, abs=1e-12)
    pacer.wait()
    assert clock.now() == pytest.approx(0.04, abs=1e-12)
    clock.advance(0.5)  # 50 ticks late > max_catch_up: re-anchored, the rest dropped
    assert pacer.due() == 1
    assert pacer.skipped == 50
    assert pacer.next_due_s() == pytest.approx(0.55, abs=1e-12)


def test_pacer_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="period_s"):
        Pacer(FakeClock(), 0.0)
    with pytest.raises(ValueError, match="max_catch_up"):
        Pacer(FakeClock(), 0.01, max_catch_up=0)
    with pytest.raises(ValueError, match="go back"):
        FakeClock().advance(-1.0)


def test_loop_keeps_sim_time_equal_to_clock_time() -> None:
    """100 Hz on a FakeClock: after 2.00 s of clock time, exactly 200 steps (t = 2.00 s)."""
    clock = FakeClock()
    loop = FlightLoop(clock=clock)
    source = ApiSource()
    loop.start(make_task("waypoint-x+7.0"), source, pilot="test")
    assert loop.mode == "flying"
    steps = loop.tick()  # tick 0
    for _ in range(199):
        clock.advance(0.01)
        steps += loop.tick()
    assert steps == 200
    snap = loop.snapshot()
    assert snap.sample is not None
    assert snap.sample.t == pytest.approx(2.0, abs=1e-9)
    assert snap.flight_wall_s == pytest.approx(1.99, abs=1e-9)
    clock.advance(0.075)  # a 75 ms stall (now 2.065 s): ticks due at 2.00 ... 2.06 s run at once
    assert loop.tick() == 7
    summary = loop.stop()
    assert summary.duration_s == pytest.approx(2.07, abs=1e-9)
    assert loop.mode == "idle"


def test_loop_thread_runs_on_a_fake_clock() -> None:
    clock = FakeClock()
    loop = FlightLoop(clock=clock)
    loop.start_thread()
    try:
        loop.start(make_task("speed-u+0.10"), ApiSource())
        while loop.snapshot().sample is None or loop.snapshot().sample.t < 1.0:  # type: ignore[union-attr]
            time.sleep(0.001)  # the FakeClock jumps to every due time: no real waiting
        summary = loop.stop()
    finally:
        loop.shutdown()
    # every step was paced by the clock: the last step ran at clock (steps - 1) * dt, and
    # the thread may have slept on to the next due time (or one more) before it saw stop()
    assert summary.duration_s >= 1.0
    assert 0.0 <= clock.now() - (summary.duration_s - 0.01) <= 0.02 + 1e-9


def test_modes_and_conflicts_change_nothing() -> None:
    loop = FlightLoop(clock=FakeClock())
    with pytest.raises(FlightConflict, match="no flight"):
        loop.stop()
    loop.begin_replay()
    assert loop.mode == "replaying" and loop.snapshot().mode == "replaying"
    with pytest.raises(FlightConflict, match="replaying"):
        loop.start(make_task("waypoint-x+7.0"), ApiSource())
    loop.end_replay()
    loop.end_replay()  # no-op
    assert loop.mode == "idle"
    loop.start(make_task("waypoint-x+7.0"), ApiSource())
    with pytest.raises(FlightConflict, match="flying"):
        loop.start(make_task("waypoint-x+3.5"), ApiSource())
    with pytest.raises(FlightConflict, match="flying"):
        loop.begin_replay()
    assert loop.snapshot().task.id == "waypoint-x+7.0"


def test_recorder_gets_every_step_and_is_finished_once() -> None:
    clock = FakeClock()
    recorders: list[tuple[str, dict[str, Any], ListRecorder]] = []

    def factory(recording_id: str, meta: dict[str, Any]) -> ListRecorder:
        rec = ListRecorder()
        recorders.append((recording_id, meta, rec))
        return rec

    loop = FlightLoop(clock=clock, recorder_factory=factory)
    recording_id = loop.start(make_task("waypoint-psi+45"), ApiSource(), pilot="ada")
    for _ in range(50):
        loop.tick()
        clock.advance(0.01)
    summary = loop.stop()
    ((rid, meta, rec),) = recorders
    assert rid == recording_id == summary.recording_id
    assert meta["pilot"] == "ada" and meta["source"] == "pilot" and meta["input"] == "api"
    assert meta["task"] == {"kind": "waypoint", "psi_deg": 45.0}
    assert meta["sim_params"]["I_yy"] == 10.33  # Table 5.1: the params flown are recorded
    assert len(rec.samples) == 50 and rec.finished == 1
    assert summary.summary == {"n": 50}
    assert [s.t for s in rec.samples[:2]] == pytest.approx([0.01, 0.02], abs=1e-12)


def test_failed_recorder_start_leaves_the_loop_idle() -> None:
    def factory(recording_id: str, meta: dict[str, Any]) -> ListRecorder:
        raise ValueError("disk says no")

    loop = FlightLoop(clock=FakeClock(), recorder_factory=factory)
    with pytest.raises(ValueError, match="disk says no"):
        loop.start(make_task("waypoint-x+7.0"), ApiSource())
    assert loop.mode == "idle" and loop.snapshot().sample is None


def test_same_seed_same_flight_bit_for_bit() -> None:
    task = make_task("waypoint-x+7.0")

    def fly(seed: int) -> list[tuple[float, ...]]:
        session = FlightSession(task, SyntheticSource(task, seed=seed))
        return [tuple(session.step().state.as_dict().values()) for _ in range(500)]

    assert fly(3) == fly(3)


def test_synthetic_pilot_acts_at_50_hz() -> None:
    task = make_task("waypoint-x+7.0")
    source = SyntheticSource(task, seed=0)
    session = FlightSession(task, source)
    fresh = sum(session.step().pilot.fresh for _ in range(100))  # 1 s at 100 Hz
    assert fresh == 50


def test_throttle_up_flies_forward_headless() -> None:
    source = ApiSource()
    source.connect()
    source.set_sticks(1900, 1500, 1500)
    session = FlightSession(make_task("waypoint-x+7.0"), source)
    for _ in range(500):
        sample = session.step()
    assert sample.state.x > 0.5 and sample.state.u > 0.1  # 5 s of thrust: forward (NED +x)
    assert sample.error.dx < 7.0


# -- frames: the one NED -> scene conversion ---------------------------------------------
C = np.diag([1.0, -1.0, -1.0])  # NED -> Z-up scene: rotation by pi about x


@pytest.mark.parametrize(
    "phi,theta,psi", [(0.0, 0.0, math.pi / 2), (0.1, -0.2, 0.7), (-0.5, 0.3, -2.8)]
)
def test_scene_rotation_matches_scipy(phi: float, theta: float, psi: float) -> None:
    """Reference: scipy's intrinsic 'ZYX' Euler rotation (3-2-1, Eq. 5.13), conjugated by C."""
    _, wxyz = ned_to_scene_pose(0.0, 0.0, 0.0, phi, theta, psi)
    R_ned = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    R_scene = Rotation.from_quat([wxyz[1], wxyz[2], wxyz[3], wxyz[0]]).as_matrix()
    np.testing.assert_allclose(R_scene, C @ R_ned @ C, atol=1e-12)


def test_heading_east_points_the_nose_to_scene_minus_y() -> None:
    """psi = 90 deg: nose east (NED +y) = scene -y; 5 m altitude = scene z +5."""
    pos, wxyz = ned_to_scene_pose(1.0, 2.0, -5.0, 0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(pos, [1.0, -2.0, 5.0])
    nose = Rotation.from_quat([wxyz[1], wxyz[2], wxyz[3], wxyz[0]]).apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(nose, [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ned_to_scene_position(0.0, 0.0, 0.0), [0.0, 0.0, 0.0])


def test_flight_ends_when_the_task_time_is_up() -> None:
    """A task lasts task.duration_s of sim time; then the loop ends the flight by itself
    and finalises the recording off the physics thread."""
    clock = FakeClock()
    recorders: list[ListRecorder] = []

    def factory(recording_id: str, meta: dict[str, Any]) -> ListRecorder:
        recorders.append(ListRecorder())
        return recorders[-1]

    loop = FlightLoop(clock=clock, recorder_factory=factory)
    task = make_task("speed-u+0.10")
    loop.start(task, ApiSource())
    steps = 0
    while loop.mode == "flying":
        steps += loop.tick()
        clock.advance(0.01)
    loop.join_finishers()
    assert steps == round(task.duration_s / 0.01)  # 60 s: exactly 6000 steps, then idle
    assert loop.snapshot().finished and loop.snapshot().mode == "idle"
    assert recorders[0].finished == 1 and len(recorders[0].samples) == steps
    assert loop.last_stop is not None
    assert loop.last_stop.duration_s == pytest.approx(task.duration_s, abs=1e-9)
    with pytest.raises(FlightConflict):
        loop.stop()


def test_each_flight_has_its_number() -> None:
    """The scene clears the trail when ``flight`` changes, also for the same task again."""
    clock = FakeClock()
    loop = FlightLoop(clock=clock)
    task = make_task("waypoint-x+7.0")
    numbers = []
    for _ in range(2):
        loop.start(task, ApiSource())
        loop.tick()
        numbers.append(loop.snapshot().flight)
        loop.stop()
        numbers.append(loop.snapshot().flight)
    assert numbers == [1, 1, 2, 2]


def test_a_block_the_task_ends_leaves_the_airship_at_its_last_step() -> None:
    # full throttle, ducts down: out of the hangar through the floor within the block;
    # the airship must stand where the block (and the flight) ended, as stepping it does
    def session() -> FlightSession:
        source = ApiSource()
        source.connect()
        source.set_sticks(2000, 1000, 1500)
        return FlightSession(make_task("waypoint-z-1.0"), source)

    stepped, block = session(), session()
    while not stepped.run.finished:
        stepped.step()
    pilot = block.source.read(block.state.t, block.state, block.target)
    rows = block.advance(pilot, 3000)
    assert block.run.left_hangar_s is not None and rows.states.shape[0] == stepped.steps < 3000
    assert block.airship.state == block.state == stepped.state
    np.testing.assert_array_equal(rows.states[-1], stepped.state.as_array())
    for _ in range(3):  # a step after the block goes on from there, bit for bit
        after, reference = block.step().state, stepped.step().state
        np.testing.assert_array_equal(after.as_array(), reference.as_array())


#: the compiled kernels of the live flights (module, name): a pilot's step, a controller's
#: decision on a mission and its sticks, a learner's sticks, the recorder's encoder
LIVE_KERNELS = (
    ("sim.airship", "_advance"),
    ("sim.thrusters", "command_from_us"),
    ("sim.thrusters", "command_us"),
    ("sim.thrusters", "to_sticks"),
    ("sim.controller_kernel", "law"),
    ("sim.controller_kernel", "next_step"),
    ("server.recording.encode", "encode_steps"),
    ("server.recording.encode", "message_indexes"),
)

_WARM_UP_PROBE = """
import importlib, json, sys
from server.live.flight import FlightLoop
from server.recording.writer import SessionRecorder

kernels = [getattr(importlib.import_module(m), n) for m, n in json.loads(sys.argv[1])]
before = [len(k.signatures) for k in kernels]
FlightLoop(recorder_factory=SessionRecorder.factory(sys.argv[2])).warm_up()
print(json.dumps({"before": before, "after": [len(k.signatures) for k in kernels]}))
"""


def test_warm_up_compiles_every_kernel_a_live_flight_runs(tmp_path: Path) -> None:
    """In a fresh process (no kernel compiled or loaded yet), ``warm_up`` leaves each numba
    dispatcher of the live flights with a compiled signature (numba's
    ``Dispatcher.signatures``), so no real flight compiles on the physics thread (or on
    the recorder's, holding the GIL from it); and it leaves no recording behind."""
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", _WARM_UP_PROBE, json.dumps(LIVE_KERNELS), str(tmp_path)],
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    counts = json.loads(out.stdout.splitlines()[-1])
    assert counts["before"] == [0] * len(LIVE_KERNELS)
    missing = [k for k, n in zip(LIVE_KERNELS, counts["after"], strict=True) if n == 0]
    assert missing == []
    assert list(tmp_path.iterdir()) == []
