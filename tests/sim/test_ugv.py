"""The UGV model of Ch. 4.1 (Eqs. 4.1–4.3) against Table 3.1, Figs. 3.8–3.9 and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim.ugv import (
    UGV,
    UGVParams,
    body_frame_error,
    duty_to_track_speed,
    track_speed_to_duty,
)

# Table 3.1 of the dissertation: settled x change after a 0.1 s pulse of equal duty.
TABLE_3_1 = {
    0.0: 0.0,
    0.1: 0.0,
    0.2: 0.0,
    0.3: 0.0,
    0.4: 0.00613,
    0.5: 0.01226,
    0.6: 0.01839,
    0.7: 0.02452,
    0.8: 0.03065,
    0.9: 0.03678,
    1.0: 0.04291,
}


def pulse(duty: float) -> UGV:
    ugv = UGV()
    ugv.reset()
    ugv.hold(duty, duty, 0.1)
    return ugv


@pytest.mark.parametrize("duty", sorted(TABLE_3_1))
def test_table_3_1_settled_position(duty: float) -> None:
    # Table 3.1 gives 5 significant digits: pin to 1e-6 m (its last digit is 1e-5 m).
    for sign in (1.0, -1.0):
        ugv = pulse(sign * duty)
        ugv.hold(0.0, 0.0, 1.0)
        assert ugv.state.x == pytest.approx(sign * TABLE_3_1[duty], abs=1e-6)
        assert ugv.state.y == pytest.approx(0.0, abs=1e-12)
        assert ugv.state.theta == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("duty", [0.4, 1.0])
def test_speed_settles_in_0_3_s(duty: float) -> None:
    # Figs. 3.8–3.9: 0.1 s pulse, speed back to zero 0.3 s after the pulse started.
    # Closed form of the first-order lag: V(0.1) = V_ss (1 − e^{−0.1/τ}), then decays e^{−t/τ};
    # "zero" read as below 2 % of the peak (the plots' resolution). RK4 at dt = 0.01 s on
    # τ = 0.05 s has a relative error ≈ (dt/τ)^5/120 ≈ 3e-6 per step: tolerance 1e-4.
    ugv = pulse(duty)
    peak = ugv.state.V
    tau = ugv.params.tau_L_s
    v_ss = float(duty_to_track_speed(duty, ugv.params))
    assert peak == pytest.approx(v_ss * (1 - math.exp(-0.1 / tau)), rel=1e-4)
    ugv.hold(0.0, 0.0, 0.19)
    assert ugv.state.V > 0.02 * peak  # still moving at 0.29 s
    ugv.hold(0.0, 0.0, 0.01)
    assert ugv.state.V < 0.02 * peak  # settled at 0.3 s
    assert ugv.state.V == pytest.approx(peak * math.exp(-0.2 / tau), rel=1e-4)


def test_turn_rate_and_heading_follow_eqs_4_1_to_4_3() -> None:
    # Steady differential drive: θ̇ = (v_L − v_R)/b, V = (v_L + v_R)/2 (Eqs. 4.1–4.3, zero slip).
    p = UGVParams()
    ugv = UGV(p)
    ugv.reset()
    ugv.hold(0.8, 0.5, 2.0)
    v_L, v_R = (float(duty_to_track_speed(d, p)) for d in (0.8, 0.5))
    assert ugv.state.theta_dot == pytest.approx((v_L - v_R) / p.b, rel=1e-6)
    assert ugv.state.V == pytest.approx((v_L + v_R) / 2, rel=1e-6)
    assert ugv.state.theta_dot > 0  # left faster → heading increases → turns right (NED)


def test_slip_reduces_track_speed() -> None:
    # Eq. (4.1): (1 − s) scales a track's ground speed.
    slipping = UGV(UGVParams(s_L=0.2, s_R=0.2))
    slipping.reset()
    slipping.hold(1.0, 1.0, 2.0)
    assert slipping.state.V == pytest.approx(0.8 * UGVParams().max_track_speed_m_s, rel=1e-6)


def test_inverse_lookup_round_trip() -> None:
    p = UGVParams()
    duties = np.round(np.linspace(-1, 1, 201), 12)
    moving = np.abs(duties) > p.deadband + 1e-9
    speeds = duty_to_track_speed(duties, p)
    np.testing.assert_allclose(track_speed_to_duty(speeds, p)[moving], duties[moving], atol=1e-12)
    assert np.all(speeds[~moving] == 0.0)
    assert track_speed_to_duty(10.0, p) == 1.0


@pytest.mark.parametrize("theta", [0.0, 0.3, 1.2, -2.5, 3.1])
def test_body_frame_is_a_proper_rotation(theta: float) -> None:
    # Eq. (4.5), corrected: the body-frame offset is R_z(θ)ᵀ applied to the NED offset
    # (scipy's rotation about z by θ, inverted).
    rng = np.random.default_rng(0)
    d = rng.normal(size=(5, 2))
    expected = Rotation.from_euler("z", theta).inv().apply(np.c_[d, np.zeros(5)])[:, :2]
    np.testing.assert_allclose(body_frame_error(d[:, 0], d[:, 1], theta), expected, atol=1e-12)


def test_body_frame_ahead_and_right() -> None:
    # Facing east (θ = π/2 in NED): a waypoint to the east is straight ahead,
    # one to the south is on the right.
    np.testing.assert_allclose(body_frame_error(0.0, 1.0, math.pi / 2), [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(body_frame_error(-1.0, 0.0, math.pi / 2), [0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("duty", [1.5, -1.01, float("nan")])
def test_bad_duty_is_refused(duty: float) -> None:
    ugv = UGV()
    before = ugv.state
    with pytest.raises(ValueError, match="duty_L"):
        ugv.step(duty, 0.0)
    assert ugv.state == before


def test_bad_params_are_refused() -> None:
    with pytest.raises(ValueError, match="s_L"):
        UGVParams(s_L=1.0)
    with pytest.raises(ValueError, match="tau_R_s"):
        UGVParams(tau_R_s=0.0)
    with pytest.raises(ValueError, match="whole number"):
        UGV().hold(0.5, 0.5, 0.015)
