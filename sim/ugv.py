"""The tracked skid-steer UGV of Daskiran (2016), Ch. 4.1, Eqs. (4.1)–(4.3).

Frames follow DESIGN.md §2 in the plane: x north/forward of the start pose,
y east/right, heading ``theta`` about the down axis (positive = turning right
seen from above), so the body frame is x forward, y right.

========  ======================================  =====  =============
state     meaning                                 unit   range
========  ======================================  =====  =============
t         time since reset                        s      ≥ 0
x, y      position of the body centre, NED plane  m      any
theta     heading (not wrapped)                   rad    any
omega_L   left drive-sprocket angular speed       rad/s  ±ω_max
omega_R   right drive-sprocket angular speed      rad/s  ±ω_max
========  ======================================  =====  =============

========  ======================================  =====  =============
action    meaning                                 unit   range
========  ======================================  =====  =============
duty_L    left motor duty cycle (sign = sense)    1      [−1, 1]
duty_R    right motor duty cycle                  1      [−1, 1]
========  ======================================  =====  =============

Duty cycle → wheel speed is a lookup table with the ±30 % deadband of
Table 3.1; each wheel follows its command through a first-order lag
(the motor and gear dynamics of Ch. 4.1), and the kinematics with track slip
are Eqs. (4.1)–(4.3):

    ẋ = ((1 − s_R) r_R ω_R + (1 − s_L) r_L ω_L) cos θ / 2
    ẏ = ((1 − s_R) r_R ω_R + (1 − s_L) r_L ω_L) sin θ / 2
    θ̇ = ((1 − s_L) r_L ω_L − (1 − s_R) r_R ω_R) / b

The track-speed table is calibrated on Table 3.1: a 0.1 s pulse of equal
duty moves the vehicle by δ = 0.00613 m per 10 % of duty above the deadband
(a first-order lag conserves the integral of its input, so the settled
displacement is the commanded speed × 0.1 s whatever the lag). The lag time
constant, 0.05 s, gives the 0.3 s settling of Figs. 3.8–3.9 (2 % of the peak
speed 0.2 s = 4 τ after the pulse ends). Wheel radius and reference length b
are not given in the dissertation; the values below are those of a small
tracked platform and only scale ω and the turn rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Table 3.1: settled position change for a 0.1 s pulse, per 10 % of duty above 30 %
TABLE_3_1_DELTA_M = 0.00613


def _table_speeds() -> tuple[float, ...]:
    return tuple(0.0 if d <= 3 else (d - 3) * TABLE_3_1_DELTA_M / 0.1 for d in range(11))


@dataclass(frozen=True)
class UGVParams:
    """Parameters of the UGV model (Ch. 4.1); one place for every number."""

    r_L: float = 0.0325  # m, left sprocket radius (assumed; scales ω only)
    r_R: float = 0.0325  # m, right sprocket radius
    b: float = 0.20  # m, reference length of Eq. (4.3) (assumed track spacing)
    s_L: float = 0.0  # 1, left track slip (zero in the simulations of Ch. 4.1)
    s_R: float = 0.0  # 1, right track slip
    tau_L_s: float = 0.05  # s, left motor lag: 0.3 s settling of Figs. 3.8–3.9
    tau_R_s: float = 0.05  # s, right motor lag
    #: duty-cycle breakpoints of the lookup table (1 = 100 %), Table 3.1
    duty_points: tuple[float, ...] = tuple(d / 10 for d in range(11))
    #: track ground speed at each breakpoint, m/s (Table 3.1 position / 0.1 s;
    #: zero up to the ±30 % deadband)
    track_speed_points_m_s: tuple[float, ...] = field(default_factory=_table_speeds)

    def __post_init__(self) -> None:
        for name in ("r_L", "r_R", "b", "tau_L_s", "tau_R_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"UGVParams.{name} must be a positive finite number, got {value}")
        for name in ("s_L", "s_R"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value < 1.0):
                raise ValueError(f"UGVParams.{name} (track slip) must be in [0, 1), got {value}")
        d = np.asarray(self.duty_points, dtype=float)
        v = np.asarray(self.track_speed_points_m_s, dtype=float)
        if d.shape != v.shape or d.size < 2:
            raise ValueError(
                "UGVParams.duty_points and track_speed_points_m_s need equal length ≥ 2"
            )
        if d[0] != 0.0 or d[-1] != 1.0 or np.any(np.diff(d) <= 0):
            raise ValueError("UGVParams.duty_points must rise strictly from 0 to 1")
        if v[0] != 0.0 or np.any(np.diff(v) < 0):
            raise ValueError("UGVParams.track_speed_points_m_s must start at 0 and not decrease")

    @property
    def deadband(self) -> float:
        """Largest duty cycle that does not move the track (0.3, Table 3.1)."""
        v = np.asarray(self.track_speed_points_m_s)
        return float(np.asarray(self.duty_points)[np.flatnonzero(v == 0.0)[-1]])

    @property
    def max_track_speed_m_s(self) -> float:
        """Track ground speed at 100 % duty (0.4291 m/s, Table 3.1 / 0.1 s)."""
        return float(self.track_speed_points_m_s[-1])


def duty_to_track_speed(duty: ArrayLike, params: UGVParams) -> NDArray[np.float64]:
    """Settled track ground speed (m/s) of a duty cycle in [−1, 1] (lookup, Table 3.1)."""
    d = np.asarray(duty, dtype=float)
    return np.sign(d) * np.interp(np.abs(d), params.duty_points, params.track_speed_points_m_s)


def track_speed_to_duty(speed_m_s: ArrayLike, params: UGVParams) -> NDArray[np.float64]:
    """Inverse lookup: the duty cycle that settles at a track speed (m/s).

    Speeds beyond the table saturate at ±100 %; any nonzero speed is mapped
    above the deadband (the controller's deadband compensation), zero to 0.
    """
    v = np.asarray(speed_m_s, dtype=float)
    speeds = np.asarray(params.track_speed_points_m_s)
    first = int(np.flatnonzero(speeds == 0.0)[-1])
    mag = np.interp(np.abs(v), speeds[first:], np.asarray(params.duty_points)[first:])
    return np.where(v == 0.0, 0.0, np.sign(v) * mag)


def body_frame_error(dx_N: ArrayLike, dy_N: ArrayLike, theta: ArrayLike) -> NDArray[np.float64]:
    """Waypoint offset in the body frame, Eq. (4.5) with a proper rotation.

    ``[Δx_B, Δy_B] = [[cos θ, sin θ], [−sin θ, cos θ]] [Δx_N, Δy_N]`` — the
    printed Eq. (4.5) has ``sin θ`` in both rows, which is not a rotation; the
    transpose of the heading rotation R_z(θ) is. Returns shape (..., 2).
    """
    c, s = np.cos(theta), np.sin(theta)
    dx, dy = np.asarray(dx_N, dtype=float), np.asarray(dy_N, dtype=float)
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


@dataclass(frozen=True)
class UGVState:
    """One sample of the UGV state (see the module table for units)."""

    t: float
    x: float
    y: float
    theta: float
    omega_L: float
    omega_R: float
    params: UGVParams = field(repr=False, compare=False, default_factory=UGVParams)

    @property
    def v_L(self) -> float:
        """Left track ground speed (1 − s_L) r_L ω_L, m/s."""
        return (1.0 - self.params.s_L) * self.params.r_L * self.omega_L

    @property
    def v_R(self) -> float:
        """Right track ground speed (1 − s_R) r_R ω_R, m/s."""
        return (1.0 - self.params.s_R) * self.params.r_R * self.omega_R

    @property
    def V(self) -> float:
        """Forward speed (v_L + v_R) / 2, m/s (Eqs. 4.1–4.2)."""
        return 0.5 * (self.v_L + self.v_R)

    @property
    def theta_dot(self) -> float:
        """Turn rate (v_L − v_R) / b, rad/s (Eq. 4.3)."""
        return (self.v_L - self.v_R) / self.params.b


class UGV:
    """The UGV of Ch. 4.1, integrated with RK4 at ``dt`` (duty held over a step).

    >>> ugv = UGV()
    >>> state = ugv.reset()
    >>> state = ugv.step(0.4, 0.4)      # 40 % on both tracks for one step
    """

    def __init__(self, params: UGVParams | None = None, dt: float = 0.01) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"UGV dt must be a positive finite number of seconds, got {dt}")
        self.params = params or UGVParams()
        self.dt = float(dt)
        self.state = self.reset()

    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> UGVState:
        """At rest at (x, y) with heading theta (m, m, rad)."""
        for name, value in (("x", x), ("y", y), ("theta", theta)):
            if not math.isfinite(value):
                raise ValueError(f"UGV.reset: {name} must be finite, got {value}")
        self.state = UGVState(0.0, float(x), float(y), float(theta), 0.0, 0.0, self.params)
        return self.state

    def step(self, duty_L: float, duty_R: float) -> UGVState:
        """Advance one ``dt`` with the duty cycles held; returns the new state."""
        for name, value in (("duty_L", duty_L), ("duty_R", duty_R)):
            if not (math.isfinite(value) and -1.0 <= value <= 1.0):
                raise ValueError(f"UGV.step: {name} must be a duty cycle in [-1, 1], got {value}")
        p = self.params
        w_cmd_L = float(duty_to_track_speed(duty_L, p)) / p.r_L
        w_cmd_R = float(duty_to_track_speed(duty_R, p)) / p.r_R
        kL, kR = (1.0 - p.s_L) * p.r_L, (1.0 - p.s_R) * p.r_R

        def f(th: float, wL: float, wR: float) -> tuple[float, float, float, float, float]:
            vL, vR = kL * wL, kR * wR
            V = 0.5 * (vL + vR)
            return (
                V * math.cos(th),
                V * math.sin(th),
                (vL - vR) / p.b,
                (w_cmd_L - wL) / p.tau_L_s,
                (w_cmd_R - wR) / p.tau_R_s,
            )

        s, h = self.state, self.dt
        y0 = (s.x, s.y, s.theta, s.omega_L, s.omega_R)
        k1 = f(y0[2], y0[3], y0[4])
        y1 = [a + 0.5 * h * b for a, b in zip(y0, k1, strict=True)]
        k2 = f(y1[2], y1[3], y1[4])
        y2 = [a + 0.5 * h * b for a, b in zip(y0, k2, strict=True)]
        k3 = f(y2[2], y2[3], y2[4])
        y3 = [a + h * b for a, b in zip(y0, k3, strict=True)]
        k4 = f(y3[2], y3[3], y3[4])
        x, y, th, wL, wR = (
            a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(y0, k1, k2, k3, k4, strict=True)
        )
        self.state = UGVState(s.t + h, x, y, th, wL, wR, self.params)
        return self.state

    def hold(self, duty_L: float, duty_R: float, duration_s: float) -> UGVState:
        """Hold the duty cycles for ``duration_s`` (a whole number of steps)."""
        n = round(duration_s / self.dt)
        if n < 1 or abs(n * self.dt - duration_s) > 1e-9:
            raise ValueError(
                f"UGV.hold: duration_s={duration_s} is not a whole number of dt={self.dt} steps"
            )
        for _ in range(n):
            self.step(duty_L, duty_R)
        return self.state
