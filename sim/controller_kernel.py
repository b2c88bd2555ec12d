"""The feedback controller's law and a whole controller flight, compiled (numba).

``law`` is the one implementation of the controller's decision (``sim.controller``'s
module docstring has the equations): ``FeedbackController.command`` calls it for
one decision, and ``fly_kernel`` calls it every ``block`` physics steps of a whole
flight, with the stick path of ``sim.thrusters`` (``command_to_sticks``, whole µs,
``sticks_to_command``, the actuators' saturation of ``Airship._held``), the
physics (``sim.airship._advance``) and the task and reward
(``sim.tasks_kernel.update_block_final``) in the same compiled loop: one call per
flight where the Python loop made a dozen per decision. The same flight as
``sim.controller.fly`` flying the controller through ``FlightStepper`` (the test).

Gains travel as a vector in the order of ``GAIN_NAMES`` (``G_*`` their indices);
the airship as ``C`` = (c_u, c_w, c_r, x_T, mu_min, mu_max, T_max, tail_lo,
tail_hi) and the stick tables (µs, N) of ``AirshipParams``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from sim.airship import _advance
from sim.flight_data import REACH_TOL
from sim.tasks_kernel import KIND_MISSION, _wrap, update_block_final
from sim.thrusters import held_command, to_sticks

#: the gains vector's order (``sim.controller.Gains.vector``), and each gain's index
GAIN_NAMES = (
    "k_x", "a_x", "v_x", "kv_x", "k_z", "a_z", "v_z", "kv_z", "k_psi", "a_psi", "v_psi",
    "kv_psi", "lead_s", "pivot_m", "swing_deg", "z_first", "steer", "lateral", "side",
    "side_u", "min_thrust_N", "min_tail_N", "ahead", "carry", "hold",
)  # fmt: skip
G_K_X, G_A_X, G_V_X, G_KV_X = 0, 1, 2, 3
G_K_Z, G_A_Z, G_V_Z, G_KV_Z = 4, 5, 6, 7
G_K_PSI, G_A_PSI, G_V_PSI, G_KV_PSI = 8, 9, 10, 11
G_LEAD, G_PIVOT, G_SWING, G_Z_FIRST = 12, 13, 14, 15
G_STEER, G_LATERAL, G_SIDE, G_SIDE_U = 16, 17, 18, 19
G_MIN_T, G_MIN_TAIL, G_AHEAD, G_CARRY, G_HOLD = 20, 21, 22, 23, 24

_DEG = math.pi / 180.0  # as math.radians
_DEG15 = math.radians(15.0)
_DEG20 = math.radians(20.0)
#: the box's tolerances (m, m, m, rad), and the aim point's furthest offset, 0.8 of them
_TOL_X, _TOL_Y, _TOL_Z, _TOL_PSI = REACH_TOL
_AIM_X, _AIM_Y, _AIM_Z, _AIM_PSI = (0.8 * tol for tol in REACH_TOL)


@njit(cache=True)
def _sat(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


@njit(cache=True)
def _past(e: float, step: float, aim: float) -> bool:
    """Whether the error e (box less airship) is past the box towards the next one,
    whose box is ``step`` away, by more than ``aim``."""
    return e * step < 0.0 and abs(e) > aim


@njit(cache=True)
def one_axis(
    F_x: float,
    F_up: float,
    weight_z: float,
    weight_x: float,
    tilt: float,
    hold: float,
    mu_min: float,
    mu_max: float,
) -> tuple[float, float]:
    """(μ rad, T N) serving one axis of a force (F_x, F_up) (N) beyond the tilt range.

    The vertical: the ducts straight up or down, μ_z = ±90° (sign of F_up, within
    the range), T = |F_up| / |sin μ_z|; the forward: the end stop μ_x pushing most
    along F_x, T = |F_x| / |cos μ_x| (none if neither end stop pushes that way). The
    axis of the larger weight (``weight_z``, ``weight_x``: its error over the box's
    tolerance) is served, the one whose μ is nearer the ducts' ``tilt`` with its weight
    × ``hold``: a swing across the range cuts the throttle while the ducts turn (up to
    225°, 1.5 s), so the far end must outweigh the near one by ``hold`` (hysteresis)."""
    mu_z = max(mu_min, min(mu_max, math.copysign(0.5 * math.pi, F_up)))
    mu_x = mu_max if math.cos(mu_max) * F_x >= math.cos(mu_min) * F_x else mu_min
    if math.cos(mu_x) * F_x <= 0.0:
        return mu_z, abs(F_up) / abs(math.sin(mu_z))
    if abs(mu_z - tilt) <= abs(mu_x - tilt):
        weight_z *= hold
    else:
        weight_x *= hold
    if weight_z > weight_x:
        return mu_z, abs(F_up) / abs(math.sin(mu_z))
    return mu_x, abs(F_x) / abs(math.cos(mu_x))


@njit(cache=True)
def target_speed(e: float, v: float, k: float, a: float, cap: float, lead_s: float) -> float:
    """sign(e) min(k |e|, √(2 a |e|), cap) of the error led by the speed v, e − v lead_s."""
    e_led = e - v * lead_s
    mag = min(k * abs(e_led), math.sqrt(2.0 * a * abs(e_led)), cap)
    return math.copysign(mag, e_led)


@njit(cache=True)
def law(
    g: np.ndarray,
    C: np.ndarray,
    u: float,
    w: float,
    r: float,
    tilt: float,
    err: np.ndarray,
    step: np.ndarray,
    last_mu: float,
) -> tuple[float, float, float, float]:
    """One decision: (T_M N, μ rad, T_T N, the μ to hold when the thrust is too small)
    for body speeds u, w (m/s), r (rad/s), actual tilt (rad), the task error ``err``
    (the 8 ``TaskError`` fields) and ``step``, a mission's next box less the current
    one (dx, dy, dz, dψ, heading frame; 0 for the last box and every other task),
    ``last_mu`` the previous decision's. The errors are taken to a point ``ahead`` of
    the way to the next box (within 0.8 of the box's tolerances) and the target speeds
    carry on towards it (``carry``; not on an axis already past the box by 0.8 of its
    tolerance), while an axis the next box does not move is still outside the box:
    once it is in, every axis flies into the box."""
    # only while the box is still to be entered on an axis the next box does not
    # move (that axis decides the entry): then every axis flies into the box
    deciding = (
        (step[0] == 0.0 and abs(err[0]) > _TOL_X)
        or (step[1] == 0.0 and abs(err[1]) > _TOL_Y)
        or (step[2] == 0.0 and abs(err[2]) > _TOL_Z)
        or (step[3] == 0.0 and abs(err[3]) > _TOL_PSI)
    )
    a = g[G_AHEAD] if deciding else 0.0
    dx = err[0] + _sat(a * step[0], _AIM_X)
    dy = err[1] + _sat(a * step[1], _AIM_Y)
    dz = err[2] + _sat(a * step[2], _AIM_Z)
    dpsi = err[3] + _sat(a * step[3], _AIM_PSI)
    box_u, box_w, box_r = err[4] + u, err[6] + w, err[7] + r
    ex = dx + g[G_PIVOT] * (math.cos(dpsi) - 1.0)
    ey = dy + g[G_PIVOT] * math.sin(dpsi)
    # the lateral error in the box's frame can be flown only while the heading is off
    # the box's: moving s forward changes it by s sin(dpsi), so ask for -lateral by sin(dpsi)
    by = -math.sin(dpsi) * ex + math.cos(dpsi) * ey
    ex -= g[G_LATERAL] * by * math.sin(dpsi)
    psi_e = dpsi
    if box_u == 0.0 and box_w == 0.0 and box_r == 0.0:
        # a still box off to the side: the nose (the stern, backing up) steered towards
        # it on a long way there, and a heading held off by side by (the lateral term
        # then flies it off) once aligned
        if abs(dpsi) < _DEG20 and abs(ex) > 0.6:
            psi_e += _sat(g[G_STEER] * math.atan(ey / ex), _DEG15)
        if abs(dpsi) < _DEG20:
            psi_e += _sat(g[G_SIDE] * by, _DEG15)
            ex += g[G_SIDE_U] * abs(by)
    lead = g[G_LEAD]
    u_d = box_u + target_speed(ex, u - box_u, g[G_K_X], g[G_A_X], g[G_V_X], lead)
    w_d = box_w + target_speed(dz, w - box_w, g[G_K_Z], g[G_A_Z], g[G_V_Z], lead)
    r_d = box_r + target_speed(psi_e, r - box_r, g[G_K_PSI], g[G_A_PSI], g[G_V_PSI], lead)
    b = g[G_CARRY] if deciding else 0.0
    if b > 0.0:
        # through a mission's box at a speed towards the next one: carry × the way
        # there (1/s), at most the target speed from 0.8 of the box's tolerance, and
        # none on an axis already past the box by that much (with the aim point's
        # offset the equilibrium would lie up to 1.6 tolerances out): the speed
        # loop's equilibrium lies inside the box
        if not _past(err[0], step[0], _AIM_X):
            u_d += _sat(b * step[0], target_speed(_AIM_X, 0.0, g[G_K_X], g[G_A_X], g[G_V_X], 0.0))
        if not _past(err[2], step[2], _AIM_Z):
            w_d += _sat(b * step[2], target_speed(_AIM_Z, 0.0, g[G_K_Z], g[G_A_Z], g[G_V_Z], 0.0))
        if not _past(err[3], step[3], _AIM_PSI):
            r_d += _sat(
                b * step[3], target_speed(_AIM_PSI, 0.0, g[G_K_PSI], g[G_A_PSI], g[G_V_PSI], 0.0)
            )
    c_u, c_w, c_r, x_T, mu_min, mu_max, T_max = C[0], C[1], C[2], C[3], C[4], C[5], C[6]
    F_x = c_u * abs(u_d) * u_d + g[G_KV_X] * (u_d - u)
    F_up = -(c_w * abs(w_d) * w_d + g[G_KV_Z] * (w_d - w))
    N_z = c_r * r_d + g[G_KV_PSI] * (r_d - r)
    T = math.hypot(F_x, F_up)
    if T < g[G_MIN_T]:
        T_M, mu = 0.0, last_mu
    else:
        mu = math.atan2(F_up, F_x)
        if mu > mu_max or mu < mu_min:
            mu, T = one_axis(F_x, F_up, abs(dz) / 0.4 * g[G_Z_FIRST], abs(ex) / 0.5,
                              tilt, g[G_HOLD], mu_min, mu_max)  # fmt: skip
        last_mu = mu
        T_M = min(T, T_max)
    if abs(mu - tilt) > g[G_SWING] * _DEG:
        T_M = 0.0  # throttle cut while the ducts swing round
    T_T = N_z / x_T
    if abs(T_T) < g[G_MIN_TAIL]:
        T_T = 0.0
    return T_M, mu, T_T, last_mu


@njit(cache=True)
def next_step(psi: float, poses: np.ndarray, leg: int, out: np.ndarray) -> None:
    """Into ``out`` (4,): box ``leg + 1`` of ``poses`` (legs, 4: north, east, down, ψ)
    less box ``leg``, in the heading frame of ψ (rad) (dx, dy, dz m, dψ rad wrapped);
    zeros for the last box."""
    if leg + 1 >= poses.shape[0]:
        out[:] = 0.0
        return
    dn, de = poses[leg + 1, 0] - poses[leg, 0], poses[leg + 1, 1] - poses[leg, 1]
    c, s = math.cos(psi), math.sin(psi)
    out[0] = c * dn + s * de
    out[1] = -s * dn + c * de
    out[2] = poses[leg + 1, 2] - poses[leg, 2]
    out[3] = _wrap(poses[leg + 1, 3] - poses[leg, 3])


@njit(cache=True)
def fly_kernel(
    g: np.ndarray,
    C: np.ndarray,
    main_us: np.ndarray,
    main_N: np.ndarray,
    tail_us: np.ndarray,
    tail_N: np.ndarray,
    P: np.ndarray,
    dt: float,
    block: int,
    s0: np.ndarray,
    err0: np.ndarray,
    steps_left: int,
    task_args: tuple[Any, ...],
    term_columns: np.ndarray,
    term_weights: np.ndarray,
    states: np.ndarray,
    errors: np.ndarray,
    legs: np.ndarray,
    terms: np.ndarray,
    sticks: np.ndarray,
) -> tuple[int, int, int, int, int, int]:
    """A whole flight from the 15-state ``s0`` (t = 0, after no steps) and its task error
    ``err0``: a decision every ``block`` steps of ``dt`` (``law``, its sticks held) for
    up to ``steps_left`` steps or until the task ends it (``update_block_final``).

    ``task_args``: ``update_block_final``'s task arguments (t0, duration, kind, axis, value,
    speed on/off, start, poses, leg 0, legs_to_go, reach_tol, hangar). Writes the state
    rows (steps + 1, 16) into ``states`` (row 0 the start), each step's ``errors``,
    ``legs`` (legs_to_go) and reward ``terms``, each decision's ``sticks`` (µs).
    Returns (steps, decisions, leg, first step inside the final box or −1, whether the
    last is, first step out of the hangar or −1).
    """
    t0, duration, kind, axis, value, on_off, start, poses, leg, to_go, tol, hall = task_args
    s = s0.copy()
    esc = np.array([0.0, 0.0, 0.0])  # the tail ESC, as Airship.reset
    states[0, 0] = 0.0
    states[0, 1:] = s
    err = err0.copy()
    step = np.zeros(4)
    last_mu = 0.0
    steps, decisions = 0, 0
    first_reached, reached, first_out = -1, 0, -1
    finished = False
    final = np.empty(states.shape[0], dtype=np.bool_)  # its inside-the-box column, unused
    while steps_left > 0 and not finished:
        if kind == KIND_MISSION:
            next_step(s[5], poses, leg, step)
        T_M, mu, T_T, last_mu = law(g, C, s[6], s[8], s[11], s[13], err, step, last_mu)
        main, tilt, tail = to_sticks(T_M, mu, T_T, C, main_us, main_N, tail_us, tail_N)
        sticks[decisions, 0], sticks[decisions, 1], sticks[decisions, 2] = main, tilt, tail
        decisions += 1
        TM, MU, TT = held_command(main, tilt, tail, C, main_us, main_N, tail_us, tail_N)
        n = min(block, steps_left)
        rows = states[steps + 1 : steps + 1 + n]
        _advance(s, P, dt, steps, n, TM, MU, TT, esc, rows[:, 1:])
        for i in range(n):
            rows[i, 0] = (steps + 1 + i) * dt
        m, leg, fr, reached, fo = update_block_final(
            rows, t0, duration, kind, axis, value, on_off, start, poses, leg, to_go, tol,
            hall, term_columns, term_weights, errors[steps : steps + n], legs[steps : steps + n],
            terms[steps : steps + n], final[steps : steps + n],
        )  # fmt: skip
        if fr >= 0 and first_reached < 0:
            first_reached = steps + fr
        if fo >= 0 and first_out < 0:
            first_out = steps + fo
        finished = rows[m - 1, 0] - t0 >= duration - 1e-9 or first_out >= 0
        s = rows[m - 1, 1:].copy()
        err = errors[steps + m - 1].copy()
        steps += m
        steps_left -= m
    return steps, decisions, leg, first_reached, reached, first_out
