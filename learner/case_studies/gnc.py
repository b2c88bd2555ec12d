"""The GNC expert of Ch. 4.1 (Fig. 4.2) and the waypoint runs it and the learner share.

Guidance turns the UGV towards the active waypoint and drives it straight
there; the controller turns the speed and turn-rate commands into the two
duty cycles through the inverse of the UGV's duty → track-speed lookup
(deadband compensation). Navigation (the waypoint list, switching to the
next waypoint once within ``reach_radius_m``) is :func:`drive`, which flies
either the expert or the learner on the full UGV model (both tracks, slip,
motor lags) — the learner replaces the Guidance–Controller blocks only, as
in Sec. 4.1.1.

The dissertation's GNC is that of its ref. [90] and is not printed; the
laws and gains here are ours and are stated in :class:`GNCExpert`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.ugv import UGV, UGVParams, UGVState, body_frame_error, track_speed_to_duty

#: a Guidance–Controller: (state, active waypoint (x, y) in m) → (duty_L, duty_R)
Controller = Callable[[UGVState, tuple[float, float]], tuple[float, float]]


@dataclass(frozen=True)
class GNCExpert:
    """Line-of-sight guidance with speed and heading control (Fig. 4.2).

    Guidance (body-frame offset Δx_B, Δy_B of the waypoint, Eq. 4.5):

        e   = atan2(Δy_B, Δx_B)                         heading error, rad
        V_c = clip(k_V √(Δx_B² + Δy_B²), V_min, V_max) · max(cos e, 0)   speed, m/s
        θ̇_c = k_θ e                                     turn rate, rad/s

    so the vehicle turns in place when the waypoint is more than 90° off the
    nose and drives straight once it faces it. Controller (inverse of
    Eqs. 4.1–4.3 with zero slip): track speeds v_{L,R} = V_c ± b θ̇_c / 2,
    duty = inverse lookup (saturated at ±100 %). Inside ``stop_radius_m`` it
    commands zero duty (no hunting on the spot); ``V_min_m_s`` keeps the last
    centimetres of the approach well clear of the ±30 % deadband.
    """

    params: UGVParams = field(default_factory=UGVParams)
    V_max_m_s: float = 0.3  # m/s, cruise speed (70 % of the 0.43 m/s top speed)
    V_min_m_s: float = 0.1  # m/s, approach speed floor (duty ≈ 46 %)
    k_V_1_s: float = 0.5  # 1/s, speed command per metre to go
    k_theta_1_s: float = 3.0  # 1/s, turn-rate command per radian of heading error
    stop_radius_m: float = 0.02  # m

    def speed_command(self, dx_B: ArrayLike, dy_B: ArrayLike) -> NDArray[np.float64]:
        """Guidance speed command V_c (m/s) for body-frame waypoint offsets (m)."""
        dx, dy = np.asarray(dx_B, dtype=float), np.asarray(dy_B, dtype=float)
        dist = np.hypot(dx, dy)
        cos_e = np.divide(dx, dist, out=np.ones_like(dist), where=dist > 0)
        V_c = np.clip(self.k_V_1_s * dist, self.V_min_m_s, self.V_max_m_s) * np.maximum(cos_e, 0.0)
        return np.where(dist < self.stop_radius_m, 0.0, V_c)

    def __call__(self, state: UGVState, waypoint: tuple[float, float]) -> tuple[float, float]:
        dx_B, dy_B = body_frame_error(waypoint[0] - state.x, waypoint[1] - state.y, state.theta)
        if math.hypot(dx_B, dy_B) < self.stop_radius_m:
            return 0.0, 0.0
        e = math.atan2(dy_B, dx_B)
        V_c = float(self.speed_command(dx_B, dy_B))
        half_diff = 0.5 * self.params.b * self.k_theta_1_s * e
        duty_L, duty_R = track_speed_to_duty([V_c + half_diff, V_c - half_diff], self.params)
        return float(duty_L), float(duty_R)


@dataclass(frozen=True)
class WaypointRun:
    """A waypoint run sampled at the control period (N decisions, N + 1 states).

    ``x, y, theta, V`` (m, m, rad, m/s) have N + 1 samples; ``duty`` is (N, 2)
    (left, right) and ``active`` (N,) the index of the waypoint each decision
    was taken for — a transition i → i + 1 is always scored against that
    waypoint. ``closest_m[k]`` is the closest approach to waypoint k while it
    was active, ``final_error_m`` the distance to the last waypoint at the end.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    theta: NDArray[np.float64]
    V: NDArray[np.float64]
    duty: NDArray[np.float64]
    active: NDArray[np.int64]
    waypoints: NDArray[np.float64]
    closest_m: NDArray[np.float64]
    reached: NDArray[np.bool_]
    final_error_m: float

    def offsets(self) -> NDArray[np.float64]:
        """(N, 2, 2): NED offsets to the active waypoint before and after each decision."""
        wp = self.waypoints[self.active]
        pos = np.stack([self.x, self.y], axis=-1)
        return np.stack([wp - pos[:-1], wp - pos[1:]], axis=1)


def drive(
    controller: Controller,
    waypoints: Sequence[tuple[float, float]],
    *,
    params: UGVParams | None = None,
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    period_s: float = 0.1,
    reach_radius_m: float = 0.1,
    settle_s: float = 3.0,
    timeout_s: float = 60.0,
    dt: float = 0.01,
) -> WaypointRun:
    """Fly ``controller`` through ``waypoints`` (m, NED plane) on the UGV model.

    A decision is taken every ``period_s`` and its duty held; the next
    waypoint becomes active when the vehicle is within ``reach_radius_m`` of
    the current one; after the last one is reached the run goes on for
    ``settle_s`` (the vehicle comes to rest) and stops, or stops at
    ``timeout_s``.
    """
    wps = np.asarray(waypoints, dtype=float)
    if wps.ndim != 2 or wps.shape[1] != 2 or len(wps) == 0 or not np.all(np.isfinite(wps)):
        raise ValueError(f"waypoints must be a non-empty list of finite (x, y), got {waypoints!r}")
    ugv = UGV(params, dt)
    state = ugv.reset(*start)
    closest = np.full(len(wps), np.inf)
    reached = np.zeros(len(wps), dtype=bool)
    rows = [(state.t, state.x, state.y, state.theta, state.V)]
    duties: list[tuple[float, float]] = []
    active: list[int] = []
    k, t_done = 0, math.inf
    while state.t < min(timeout_s, t_done + settle_s) - 1e-9:
        duty = controller(state, (float(wps[k, 0]), float(wps[k, 1])))
        state = ugv.hold(duty[0], duty[1], period_s)
        duties.append(duty)
        active.append(k)
        rows.append((state.t, state.x, state.y, state.theta, state.V))
        dist = math.hypot(wps[k, 0] - state.x, wps[k, 1] - state.y)
        closest[k] = min(closest[k], dist)
        if dist <= reach_radius_m and not reached[k]:
            reached[k] = True
            if k + 1 < len(wps):
                k += 1
            else:
                t_done = state.t
    arr = np.asarray(rows)
    return WaypointRun(
        t=arr[:, 0],
        x=arr[:, 1],
        y=arr[:, 2],
        theta=arr[:, 3],
        V=arr[:, 4],
        duty=np.asarray(duties, dtype=float).reshape(-1, 2),
        active=np.asarray(active, dtype=np.int64),
        waypoints=wps,
        closest_m=closest,
        reached=reached,
        final_error_m=float(math.hypot(wps[-1, 0] - state.x, wps[-1, 1] - state.y)),
    )
