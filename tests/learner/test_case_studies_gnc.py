"""The GNC expert of Fig. 4.2 on the full UGV model, and the waypoint runner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from learner.case_studies.gnc import GNCExpert, drive
from sim.ugv import UGVParams


@pytest.mark.parametrize("radius", [0.4, 1.0, 2.0])
def test_expert_reaches_the_circle_waypoints(radius: float) -> None:
    # Sec. 4.2.1: 12 waypoints evenly on circles of 0.4, 1 and 2 m around the start.
    # Reached = within the 0.1 m reach radius; 3 s later within 0.05 m and creeping at
    # no more than the guidance speed k_V d (V_c = k_V d near the waypoint).
    expert = GNCExpert()
    for k in range(12):
        wp = (radius * math.cos(k * math.pi / 6), radius * math.sin(k * math.pi / 6))
        run = drive(expert, [wp])
        assert run.reached.all(), (radius, k)
        assert run.final_error_m < 0.05
        assert abs(run.V[-1]) <= expert.k_V_1_s * run.final_error_m + 1e-3


def test_expert_turns_towards_a_waypoint_behind_before_driving() -> None:
    # Ch. 4.1: "when a waypoint is right behind the vehicle, the GNC first turns the
    # vehicle towards the waypoint instead of moving it backward".
    run = drive(GNCExpert(), [(-1.0, 0.0)])
    assert run.reached.all()
    first = run.duty[0]
    assert first[0] * first[1] < 0  # tracks driven in opposite senses: turn in place
    assert run.x.max() < 0.05  # never drives forward, away from the waypoint
    assert abs(math.remainder(run.theta[-1], 2 * math.pi)) == pytest.approx(math.pi, abs=0.2)


def test_speed_command_closed_form() -> None:
    # V_c = min(V_max, k_V d) · max(cos e, 0): 1 m ahead → min(0.3, 0.5) = 0.3 m/s;
    # 0.2 m at 60° → 0.1 · 0.5 = 0.05 m/s; behind → 0.
    e = GNCExpert()
    got = e.speed_command(
        [1.0, 0.2 * math.cos(math.pi / 3), -1.0], [0.0, 0.2 * math.sin(math.pi / 3), 0.0]
    )
    np.testing.assert_allclose(got, [0.3, 0.05, 0.0], atol=1e-12)


def test_two_waypoint_demonstration_and_switching() -> None:
    # Fig. 4.3(a): (1, 0) then (5, 0); on the x-axis the two duties stay equal.
    run = drive(GNCExpert(), [(1.0, 0.0), (5.0, 0.0)])
    assert run.reached.all()
    assert run.closest_m[0] <= 0.1
    np.testing.assert_allclose(run.duty[:, 0], run.duty[:, 1])
    assert set(run.active.tolist()) == {0, 1}
    switch = int(np.argmax(run.active == 1))
    assert 0.9 <= run.x[switch] <= 1.0  # became active on entering the 0.1 m radius


def test_expert_copes_with_slip() -> None:
    # Slip (Eq. 4.1) slows the tracks; the closed loop still reaches the waypoint.
    run = drive(GNCExpert(), [(1.0, 1.0)], params=UGVParams(s_L=0.1, s_R=0.05))
    assert run.reached.all()


def test_drive_refuses_bad_waypoints() -> None:
    with pytest.raises(ValueError, match="waypoints"):
        drive(GNCExpert(), [])
    with pytest.raises(ValueError, match="waypoints"):
        drive(GNCExpert(), [(float("nan"), 0.0)])
