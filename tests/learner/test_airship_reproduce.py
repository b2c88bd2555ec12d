"""The Ch. 6 cases of `airship-studio reproduce` (server/reproduce_ch6.py), small version."""

from __future__ import annotations

import math

import pytest

from server import reproduce
from server.recording import store
from server.reproduce_ch6 import RECORDINGS, ch6_demonstrated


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
