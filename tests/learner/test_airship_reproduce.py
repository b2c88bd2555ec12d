"""The Ch. 6 cases of `airship-studio reproduce` (server/cli/reproduce_ch6.py), small version."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from server.cli import reproduce
from server.cli.reproduce_ch6 import RECORDINGS, ch6_demonstrated
from server.learning.missions import fly_mission
from server.recording import store


def test_ch6_cases_are_registered() -> None:
    for name in ("ch6-demonstrated", "ch6-undemonstrated", "ch6-mission-3d", "ch6-selector"):
        assert name in reproduce.CASES


def test_demonstrated_case_compares_with_the_pilot_over_the_same_span() -> None:
    result = ch6_demonstrated(quick=True, seed=0)
    row = result.numbers["waypoint-x+7.0"]
    # the pilot's return over its whole recording is the listed return of that recording
    # (server.recording.store, computed from the file by another path)
    listed = store.describe(RECORDINGS, "demo-waypoint-xp7_0")
    assert row["pilot_return"] == pytest.approx(listed["return"], rel=1e-9)
    assert row["window_s"] == pytest.approx(listed["duration_s"], abs=0.02)
    for key in ("one_demo", "two_demos"):
        r = row[key]
        assert math.isfinite(r["return_in_window"]) and r["return_in_window"] < 0
        assert r["return_ge_pilot"] == (r["return_in_window"] >= row["pilot_return"])
        assert r["return_full"] <= r["return_in_window"]  # rewards are <= 0 (sim.reward)
        assert r["time_to_reach_s"] is not None  # the learner reaches the demonstrated box
    assert [f.name for f in result.figures] == ["waypoint-x+7.0"]


def test_takeover_demonstration_starts_where_the_leg_begins(tmp_path: Path) -> None:
    # Ch. 1.2.6 headless: the learner flies until the second leg begins, then the pilot.
    # Reference: the same learner (trained afresh, deterministic) flown by the mission path
    # (server.learning.missions.fly_mission, recorded); its target track changes at the leg start
    from server.cli.reproduce_ch6 import _demos, _trained, takeover_demonstration
    from server.recording.reader import read_recording
    from sim import make_task

    demos = _demos(["demo-waypoint-psi-45", "demo-waypoint-z-6_5"])
    task = make_task({"kind": "mission", "legs": [{"turn_deg": -45.0}, {"climb_m": -1.5}]})
    demo, took_over_s = takeover_demonstration(_trained(demos, replay_sweeps=2), task, 1)
    result = fly_mission(_trained(demos, replay_sweeps=2), task, tmp_path, "L")
    rec = read_recording(store.recording_path(tmp_path, result["recording_id"]))
    target = rec.target[np.clip(np.searchsorted(rec.t_target, rec.t), 0, len(rec.target) - 1)]
    leg_start = rec.t[np.flatnonzero(np.any(np.diff(target, axis=0) != 0, axis=1))[0] + 1]
    assert took_over_s == pytest.approx(leg_start, abs=0.011)  # one 10 ms physics step
    # the first sample is the state after the first step the pilot flew (dt = 10 ms)
    assert demo.t[0] == pytest.approx(took_over_s + 0.01, abs=1e-9)
    # the pilot flies the second leg's box: 1.5 m below (dz > 0: target below)
    assert demo.error[0, 2] > 0.5
    assert demo.t[-1] == pytest.approx(task.duration_s, abs=1e-6)  # the rest of the flight


def test_mission_3d_numbers_measure_the_drift_beyond_the_descent_start_error() -> None:
    # a hand-made track (1 s samples): the turn leg to t = 3 s, the forward leg to 6 s,
    # then the descent; reference values worked by hand from the arrays below
    from types import SimpleNamespace

    from server.cli.reproduce_ch6 import _mission_3d_numbers

    t = np.arange(10.0)
    target = np.zeros((10, 4))
    target[3:, 3] = -0.5  # the turn box reached at t = 3 s: the forward box appears
    target[6:, 0] = 7.0  # the forward box reached at t = 6 s: the descent box appears
    state, error = np.zeros((10, 16)), np.zeros((10, 8))
    state[:, 3] = [-5.0, -5.0, -5.0, -5.0, -5.1, -5.3, -5.2, -4.0, -3.0, -3.0]  # z, m
    state[6, 7] = 0.17  # u at the forward box's entry, m/s
    error[:, 0] = [7.0, 7.0, 7.0, 6.0, 3.0, 1.0, 0.5, 0.2, -0.3, -0.7]  # dx, m
    rec = SimpleNamespace(t=t, t_target=t, target=target, state=state, error=error)
    result = {"reached": True, "time_to_reach_s": 9.0, "final_error": None, "return": -1.0}
    numbers, _ = _mission_3d_numbers(result, rec)
    assert numbers["leg_starts_s"] == [3.0, 6.0]
    # forward leg z - z(3 s) = 0, -0.1, -0.3: 0.3 m gained (z down), none lost
    assert numbers["altitude_gain_forward_leg_m"] == pytest.approx(0.3)
    assert numbers["altitude_loss_forward_leg_m"] == 0.0
    # descent dx 0.5, 0.2, -0.3, -0.7 (until the final box, t = 9 s): |dx| peaks at 0.7,
    # 0.2 m beyond the 0.5 m it started with; x moved 1.2 m; entry u 0.17 m/s
    assert numbers["x_error_max_descent_m"] == pytest.approx(0.7)
    assert numbers["x_drift_descent_m"] == pytest.approx(0.2)
    assert numbers["x_moved_descent_m"] == pytest.approx(1.2)
    assert numbers["forward_box_entry_u_mps"] == pytest.approx(0.17)
    assert numbers["goal_met"] is True  # 0.3 and 0.2 m, both <= 0.35 m
