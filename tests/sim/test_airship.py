"""Physics of the MAE Blimp model (sim/airship.py) against closed forms and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from sim import Airship, AirshipParams, Command
from sim.airship import derivatives, pack_params

P = AirshipParams()


def fly_constant(cmd: Command, seconds: float, **initial: float) -> list:
    ship = Airship()
    states = [ship.reset(**initial)]
    for _ in range(round(seconds / ship.dt)):
        states.append(ship.step(cmd))
    return states


def test_table_5_1_values_exact() -> None:
    # Daskiran 2016, Table 5.1
    assert (P.c_u, P.c_v, P.c_w, P.c_p, P.c_q, P.c_r) == (2.00, 11.28, 10.75, 0.19, 0.29, 1.41)
    assert (P.I_xx, P.I_yy, P.I_zz, P.I_xz) == (1.41, 10.33, 9.08, 1.64)
    assert math.degrees(P.theta_e) == pytest.approx(1.15, abs=1e-12)


def test_cm_offset_gives_rest_pitch_theta_e() -> None:
    # closed form: weight moment about CB vanishes when tan(theta_e) = -x_CM / z_CM
    assert math.atan2(-P.x_CM, P.z_CM) == pytest.approx(P.theta_e, abs=1e-15)
    # the reset state is an equilibrium: every derivative ~ 0 (rounding only)
    ship = Airship()
    ship.reset()
    d = derivatives(ship.state_vector, pack_params(P), 0.0, 0.0, 0.0, P.tau_T)
    assert np.max(np.abs(d)) < 1e-14
    # and stays there for a minute, bit for bit at theta_e
    s = fly_constant(Command(), 60.0)[-1]
    assert s.theta == pytest.approx(P.theta_e, abs=1e-12)
    assert (s.x, s.y, s.z) == pytest.approx((0.0, 0.0, -5.0), abs=1e-12)


def test_terminal_speed_follows_drag_law() -> None:
    # Eq. (5.7) with neutral buoyancy: at steady state T_M = c_u u |U_A| and w = v = 0,
    # so u_inf = sqrt(T_M / c_u) (closed form), whatever the steady pitch
    T = 0.4
    s = fly_constant(Command(thrust_main=T), 150.0)[-1]
    assert s.u == pytest.approx(math.sqrt(T / P.c_u), rel=1e-4)
    # w only carries the slowly decaying pitch oscillation (sigma = 0.014 /s) the step started
    assert abs(s.w) < 5e-3 and abs(s.v) < 1e-12


def test_steady_yaw_rate_follows_yaw_damping() -> None:
    # Eq. (5.8) with Eq. (5.17): c_r r = x_T T_T at steady state, up to the small
    # turn couplings (m x_CM r u, roll/pitch of the turn); 1 % tolerance
    TT = 0.1
    s = fly_constant(Command(thrust_tail=TT), 200.0)[-1]
    assert s.r == pytest.approx(P.x_T * TT / P.c_r, rel=0.01)


def _zero_crossing_periods(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    idx = np.where((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    # linear interpolation of the upward crossings
    tc = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return np.diff(tc)


def test_free_pitch_is_damped_oscillation_settling_at_theta_e() -> None:
    # linearised Eqs. (5.12)/(5.14) about rest (quadratic drag has no linear part):
    # (I_yy - m (x^2 + z^2)) q' = -c_q q - (W z_CM / cos theta_e) dtheta  (closed form)
    m, x, z, W = P.m, P.x_CM, P.z_CM, P.weight_N
    I_eff = P.I_yy - m * (x * x + z * z)
    sigma = P.c_q / (2.0 * I_eff)
    omega_d = math.sqrt(W * z / math.cos(P.theta_e) / I_eff - sigma**2)
    states = fly_constant(Command(), 600.0, theta=P.theta_e + math.radians(2.0))
    t = np.array([s.t for s in states])
    dth = np.array([s.theta for s in states]) - P.theta_e
    periods = _zero_crossing_periods(t, dth)
    assert periods.mean() == pytest.approx(2 * math.pi / omega_d, rel=1e-3)
    # decay of the envelope over ~10 periods: exp(-sigma t), 3 % tolerance
    n = round(10 * 2 * math.pi / omega_d / 0.01)
    peak0 = np.max(np.abs(dth[:200]))
    peak10 = np.max(np.abs(dth[n - 200 : n + 200]))
    assert peak10 / peak0 == pytest.approx(math.exp(-sigma * n * 0.01), rel=0.03)
    assert abs(dth[-1]) < math.radians(0.01)


def test_free_roll_is_damped_oscillation_settling_at_zero() -> None:
    # closed form with yaw left free (c_r / (I_zz omega) ~ 0.07):
    # I_eff = I_xx - m z_CM^2 - I_xz^2 / I_zz, stiffness W z_CM cos(theta_e); 1 % tolerance
    I_eff = P.I_xx - P.m * P.z_CM**2 - P.I_xz**2 / P.I_zz
    K = P.weight_N * P.z_CM * math.cos(P.theta_e)
    sigma = P.c_p / (2.0 * I_eff)
    omega_d = math.sqrt(K / I_eff - sigma**2)
    states = fly_constant(Command(), 120.0, phi=math.radians(3.0))
    t = np.array([s.t for s in states])
    phi = np.array([s.phi for s in states])
    assert _zero_crossing_periods(t, phi).mean() == pytest.approx(2 * math.pi / omega_d, rel=0.01)
    assert abs(phi[-1]) < math.radians(0.05)
    assert abs(states[-1].theta - P.theta_e) < math.radians(0.05)


def energy(s, p: AirshipParams) -> float:
    """Kinetic + potential energy (J), computed independently of the kernel."""
    nu = np.array([s.u, s.v, s.w, s.p, s.q, s.r])
    kinetic = 0.5 * nu @ p.mass_matrix @ nu
    cf, ct, st = math.cos(s.phi), math.cos(s.theta), math.sin(s.theta)
    x, _, z = p.rho_CM
    # NED down-coordinate of the CM relative to the CB: third row of R_BI^T times rho_CM
    cm_down = -st * x + cf * ct * z
    return kinetic + p.weight_N * -(s.z + cm_down) + p.buoyancy_N * s.z


@settings(max_examples=25, deadline=None)
@given(
    u=st.floats(-0.5, 0.5),
    v=st.floats(-0.3, 0.3),
    w=st.floats(-0.3, 0.3),
    p=st.floats(-0.3, 0.3),
    q=st.floats(-0.2, 0.2),
    r=st.floats(-0.3, 0.3),
    phi=st.floats(-0.3, 0.3),
    theta=st.floats(-0.3, 0.3),
)
def test_no_thrust_no_wind_energy_never_rises(u, v, w, p, q, r, phi, theta) -> None:
    # property: without thrust and wind only drag does work, and it dissipates
    states = fly_constant(Command(), 20.0, u=u, v=v, w=w, p=p, q=q, r=r, phi=phi, theta=theta)
    E = np.array([energy(s, P) for s in states])
    scale = max(1e-3, abs(E[0] - E.min()))
    assert np.all(np.diff(E) <= 1e-9 * scale + 1e-12)


def test_no_thrust_no_wind_comes_to_rest() -> None:
    s0 = dict(u=0.3, v=-0.1, w=0.1, p=0.2, q=-0.1, r=0.2, phi=0.2, theta=-0.1)
    s = fly_constant(Command(), 900.0, **s0)[-1]
    # quadratic drag: speeds decay like 1/t, to under 5 % of the start in 900 s
    assert math.sqrt(s.u**2 + s.v**2 + s.w**2) < 0.05 * math.sqrt(0.3**2 + 0.1**2 + 0.1**2)
    assert max(abs(s.p), abs(s.q), abs(s.r)) < 1e-3
    assert abs(s.phi) < 1e-3 and abs(s.theta - P.theta_e) < 1e-3


def _square_wave_commands(n: int) -> list[Command]:
    # sticks changing at 50 Hz through a manoeuvre; tail thrust keeps its sign
    cmds = []
    for i in range(n):
        k = i // 2
        cmds.append(
            Command(
                thrust_main=0.3 + 0.2 * math.sin(0.05 * k),
                tilt=0.6 * math.sin(0.013 * k),
                thrust_tail=0.05 + 0.04 * math.sin(0.03 * k),
            )
        )
    return cmds


def test_rk4_default_step_agrees_with_finer_step_and_scipy() -> None:
    # RK4 at dt = 0.01 vs dt = 0.001 and vs scipy's DOP853 (rtol 1e-11) on the same
    # piecewise-constant commands (held over each 0.02 s stick sample)
    seconds = 30.0
    cmds = _square_wave_commands(round(seconds / 0.01))
    coarse = Airship(dt=0.01)
    coarse.reset()
    for c in cmds:
        coarse.step(c)
    fine = Airship(dt=0.001)
    fine.reset()
    for c in cmds:
        for _ in range(10):
            fine.step(c)
    a, b = coarse.state_vector, fine.state_vector
    assert np.max(np.abs(a[:3] - b[:3])) < 1e-6  # m
    assert np.max(np.abs(a - b)) < 1e-6

    Pv = pack_params(P)
    s = Airship().state_vector
    for j in range(0, len(cmds), 2):
        c = cmds[j]
        sol = solve_ivp(
            lambda _t, y, c=c: derivatives(y, Pv, c.thrust_main, c.tilt, c.thrust_tail, P.tau_T),
            (0.0, 0.02),
            s,
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
        )
        s = sol.y[:, -1]
    assert np.max(np.abs(a - s)) < 1e-6


def test_same_commands_same_flight_bit_for_bit() -> None:
    cmds = _square_wave_commands(3000)
    runs = []
    for _ in range(2):
        ship = Airship()
        ship.reset()
        runs.append([ship.step(c) for c in cmds])
    assert runs[0] == runs[1]


def test_main_thruster_first_order_lag_step() -> None:
    # closed form: T(t) = T_c (1 - exp(-t / tau_M)); RK4 on a linear ODE ~ 1e-10
    T_c = 0.5
    states = fly_constant(Command(thrust_main=T_c), 2.0)
    for s in states[::10]:
        assert s.thrust_main == pytest.approx(T_c * (1.0 - math.exp(-s.t / P.tau_M)), abs=1e-8)


def test_tail_thruster_first_order_lag_step() -> None:
    T_c = 0.1
    states = fly_constant(Command(thrust_tail=T_c), 2.0)
    for s in states[::10]:
        assert s.thrust_tail == pytest.approx(T_c * (1.0 - math.exp(-s.t / P.tau_T)), abs=1e-8)


def test_tilt_servo_is_rate_limited() -> None:
    # far from the target the servo runs at mu_rate_max: mu = rate * t (closed form)
    states = fly_constant(Command(tilt=math.radians(120.0)), 2.0)
    s = states[30]  # t = 0.3 s: 45° < 120° - rate * tau_mu
    assert s.tilt == pytest.approx(P.mu_rate_max * 0.3, abs=1e-9)
    assert states[-1].tilt == pytest.approx(math.radians(120.0), abs=1e-3)


def test_tail_reversal_passes_through_the_stop() -> None:
    ship = Airship()
    ship.reset()
    for _ in range(300):
        ship.step(Command(thrust_tail=0.15))
    assert ship.state.thrust_tail > 0.14
    trace = [ship.step(Command(thrust_tail=-0.15)).thrust_tail for _ in range(300)]
    first_negative = next(i for i, T in enumerate(trace) if T < 0.0)
    # braking (tau_T_brake) down to the stopped threshold, then held stopped for
    # tail_stop_s; never negative before the stop is over
    assert all(T >= 0.0 for T in trace[:first_negative])
    stopped = [T for T in trace[:first_negative] if T <= P.T_T_stopped_N]
    assert len(stopped) * ship.dt == pytest.approx(P.tail_stop_s, abs=ship.dt + 1e-9)
    # the braking itself follows the brake lag: 0.15 N → threshold in tau ln(0.15/thr)
    braking = first_negative - len(stopped)
    expected = P.tau_T_brake * math.log(trace[0] / P.T_T_stopped_N)
    assert braking * ship.dt == pytest.approx(expected, abs=2 * ship.dt)
    assert trace[-1] < -0.14


def test_unidirectional_tail_changes_have_no_stop() -> None:
    ship = Airship()
    ship.reset()
    for _ in range(200):
        ship.step(Command(thrust_tail=0.15))
    trace = [ship.step(Command(thrust_tail=0.05)).thrust_tail for _ in range(200)]
    assert min(trace) > 0.05


@pytest.mark.parametrize("field", ["thrust_main", "tilt", "thrust_tail"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_raises_naming_field(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=field):
        Command(**{field: bad})


def test_step_rejects_non_command_and_changes_nothing() -> None:
    ship = Airship()
    before = ship.reset()
    with pytest.raises(ValueError, match="Command"):
        ship.step((0.1, 0.0, 0.0))  # type: ignore[arg-type]
    assert ship.state == before


def test_out_of_range_commands_saturate() -> None:
    s = fly_constant(Command(thrust_main=50.0, tilt=10.0, thrust_tail=-9.0), 5.0)[-1]
    assert s.thrust_main <= P.max_main_thrust_N
    assert s.tilt == pytest.approx(P.mu_max, abs=1e-9)
    assert s.thrust_tail >= P.tail_thrust_range_N[0]


def test_reset_validates_keywords() -> None:
    ship = Airship()
    with pytest.raises(ValueError, match="unknown field 'speed'"):
        ship.reset(speed=1.0)
    with pytest.raises(ValueError, match="psi must be a finite"):
        ship.reset(psi=math.nan)
    s = ship.reset(psi=0.5, u=0.1)
    assert (s.psi, s.u, s.theta) == (0.5, 0.1, P.theta_e)


def test_params_reject_bad_values() -> None:
    with pytest.raises(ValueError, match="m must be > 0"):
        AirshipParams(m=-1.0)
    with pytest.raises(ValueError, match="c_u must be finite"):
        AirshipParams(c_u=math.nan)
    with pytest.raises(ValueError, match="1000 µs must give 0 N"):
        AirshipParams(main_table_N=(0.1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7))


def test_buoyancy_excess_rises_at_drag_limited_speed() -> None:
    # light by 0.1 N: steady climb where c_w w |w| = 0.1 N (closed form, Eq. 5.7)
    ship = Airship(AirshipParams(buoyancy_excess_N=0.1))
    ship.reset()
    for _ in range(6000):
        s = ship.step(Command())
    assert -s.w == pytest.approx(math.sqrt(0.1 / P.c_w), rel=2e-3)


def test_wind_drifts_the_airship_with_the_air() -> None:
    # Eq. (5.9): in a constant wind the airship at rest in the air moves with it
    ship = Airship(AirshipParams(W_y=0.2))
    ship.reset()
    for _ in range(1000):
        s = ship.step(Command())
    assert s.y == pytest.approx(2.0, abs=1e-9)
    assert s.v == 0.0
