"""The task and reward over a block of physics steps, compiled (numba): ``TaskRun.update_rows``.

One call per block in place of a dozen numpy calls on 20 rows, where numpy's
per-call cost outweighs the arithmetic. Row by row it does what
``TaskRun.update`` does for one state (the numpy form ``TaskRun.update_rows_numpy``
is the tested reference, equal within 1e-9):

- the box pose at the row's task time τ = t − t0 (``TaskRun.pose_at``: a
  waypoint's or mission leg's fixed box, or a speed task's moving one);
- the task error, heading frame (``sim.tasks._error_fields``):
  dx = c·Δn + s·Δe, dy = −s·Δn + c·Δe, dz = Δd, dψ = wrap(ψ_box − ψ),
  du = c·b_n + s·b_e − u, dv = −s·b_n + c·b_e − v, dw = w_box − w, dr = r_box − r,
  with c, s = cos ψ, sin ψ and (b_n, b_e) = u_box (cos ψ_box, sin ψ_box);
- a mission's next leg when the row is inside its box (``REACH_TOL``), the
  error then taken against the next box;
- ``legs_to_go`` (1/s), and each reward term −w·field² (``sim.flight_data.term_rates``);
- the row that ends the flight: out of the hangar (``sim.hangar``) or τ ≥ the
  task's duration; no later row is taken.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: task kinds and speed axes as the kernel's codes
KIND_WAYPOINT, KIND_MISSION, KIND_SPEED = 0, 1, 2
AXES = {"u": 0, "w": 1, "r": 2}


@njit(cache=True)
def _wrap(a: float) -> float:
    """``sim.tasks.wrap_angle``: (−π, π] (rad)."""
    w = np.fmod(a + math.pi, 2.0 * math.pi)
    return w + 2.0 * math.pi * (w <= 0.0) - math.pi


@njit(cache=True)
def update_block_final(
    states: np.ndarray,
    t0: float,
    duration_s: float,
    kind: int,
    axis: int,
    value: float,
    speed_on_off: np.ndarray,
    start: np.ndarray,
    poses: np.ndarray,
    leg: int,
    legs_to_go: np.ndarray,
    reach_tol: np.ndarray,
    hangar: np.ndarray,
    term_columns: np.ndarray,
    term_weights: np.ndarray,
    errors: np.ndarray,
    legs: np.ndarray,
    terms: np.ndarray,
    final: np.ndarray,
) -> tuple[int, int, int, int, int]:
    """The task over AirshipState rows ``states`` (n, 16) from leg ``leg``.

    kind/axis/value: the task (codes above; a speed task's axis and value, m/s or
    rad/s); speed_on_off: (on, off) s of a speed task's moving box; start: the
    start pose (x, y, z, ψ); poses: the fixed boxes (legs, 4) of a waypoint or
    mission; legs_to_go: the progress term while each leg is flown (legs,), 1/s;
    reach_tol: |dx|, |dy|, |dz|, |dψ| of the box; hangar: half width, height, m;
    term_columns, term_weights: each reward term's column of [state | error] and −w.
    Writes ``errors`` (n, 8), ``legs`` (n,), ``terms`` (n, k) and ``final`` (n,), whether
    the row is inside the final box (``TaskRun.reached`` after it), for the rows taken.
    Returns (rows taken m, the leg after them, the first row inside the final box
    or −1, whether the last row is, the first row out of the hangar or −1).
    """
    n = states.shape[0]
    last = poses.shape[0] - 1
    on, off = speed_on_off[0], speed_on_off[1]
    first_reached, first_out, reached = -1, -1, 0
    m = n
    row = np.empty(24)
    for i in range(n):
        t = states[i, 0]
        x, y, z, psi = states[i, 1], states[i, 2], states[i, 3], states[i, 6]
        u, v, w, r = states[i, 7], states[i, 8], states[i, 9], states[i, 12]
        tau = t - t0
        c, s = math.cos(psi), math.sin(psi)
        advanced = False
        while True:
            bu, bw, br = 0.0, 0.0, 0.0
            if kind == KIND_SPEED:
                moved = value * min(max(tau - on, 0.0), off - on)
                speed = value if on <= tau < off else 0.0
                px, py, pz, ppsi = start[0], start[1], start[2], start[3]
                if axis == 0:
                    px = start[0] + moved * math.cos(start[3])
                    py = start[1] + moved * math.sin(start[3])
                    bu = speed
                elif axis == 1:
                    pz = start[2] + moved
                    bw = speed
                else:
                    ppsi = _wrap(start[3] + moved)
                    br = speed
            else:
                px, py, pz, ppsi = poses[leg, 0], poses[leg, 1], poses[leg, 2], poses[leg, 3]
            dn, de, dd = px - x, py - y, pz - z
            bn, be = bu * math.cos(ppsi), bu * math.sin(ppsi)
            ex = c * dn + s * de
            ey = -s * dn + c * de
            epsi = _wrap(ppsi - psi)
            inside = (
                abs(ex) <= reach_tol[0]
                and abs(ey) <= reach_tol[1]
                and abs(dd) <= reach_tol[2]
                and abs(epsi) <= reach_tol[3]
            )
            if kind == KIND_MISSION and inside and leg < last and not advanced:
                leg += 1
                advanced = True
                continue
            break
        e = errors[i]
        e[0], e[1], e[2], e[3] = ex, ey, dd, epsi
        e[4] = c * bn + s * be - u
        e[5] = -s * bn + c * be - v
        e[6] = bw - w
        e[7] = br - r
        legs[i] = legs_to_go[leg]
        for k in range(16):
            row[k] = states[i, k]
        for k in range(8):
            row[16 + k] = e[k]
        for k in range(term_columns.shape[0]):
            f = row[term_columns[k]]
            terms[i, k] = term_weights[k] * f * f
        is_final = tau >= off if kind == KIND_SPEED else leg == last
        reached = 1 if is_final and inside else 0
        final[i] = reached == 1
        if reached and first_reached < 0:
            first_reached = i
        out = not (abs(x) <= hangar[0] and abs(y) <= hangar[0] and -hangar[1] <= z and z <= 0.0)
        if out and first_out < 0:
            first_out = i
        if out or tau >= duration_s - 1e-9:
            m = i + 1
            break
    return m, leg, first_reached, reached, first_out
