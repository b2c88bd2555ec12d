"""The MAE Blimp 6-DOF flight model (Daskiran 2016, Ch. 5.1), RK4 at 100 Hz.

State: :class:`sim.flight_data.AirshipState` (inertial NED, body x forward /
y right / z down, DESIGN.md §2): CB position x, y, z; 3-2-1 Euler angles
phi, theta, psi (Eq. 5.13); CB velocity relative to the air u, v, w (body,
Eq. 5.10); angular velocity p, q, r (body); the actual actuator values
thrust_main T_M (first-order lag), tilt mu (servo: lag + rate limit) and
thrust_tail T_T (lag, reversal stop).

Equations: kinematics (5.9) and (5.13); translational (5.12) and rotational
(5.14) dynamics with added mass omitted (A_1, A_2, M_1, M_2 = 0) as in Ch. 5.1.1;
aerodynamics (5.7)-(5.8); propulsion (5.15)-(5.17); gravity and buoyancy F_G
(inertial) with buoyancy at the body origin (the CB) and weight at rho_CM, so
M_G = rho_CM x (R_BI [0, 0, W]). Wind W is constant, so its derivative terms
in (5.12), (5.14) vanish. With S×(a) b = a × b (the dissertation's S(a) is
-S×(a)), Eqs. (5.12), (5.14) become, for nu = (U_A, omega):

    M_RB dnu/dt = [F - m omega x U_A - m omega x (omega x rho_CM),
                   M - omega x I_B omega - m rho_CM x (omega x U_A)]

with M_RB = AirshipParams.mass_matrix, inverted once. The derivative and the
RK4 step are compiled by numba (``@njit(cache=True)``): at this size a numpy
call costs more than the arithmetic (``airship-studio bench --only sim``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from sim.flight_data import STATE_FIELDS, AirshipState
from sim.params import AirshipParams

#: number of integrated states: 12 rigid-body + 3 actuators
N_STATE = 15
#: the rigid-body states (AirshipState between t and the actuators): what ``reset`` sets
_FIELDS_REST = STATE_FIELDS[1:13]


@dataclass(frozen=True)
class Command:
    """Commanded actuator values (what the pilot's sticks or the learner ask for).

    thrust_main: N, total of the twin main thrusters, saturates to [0, max table thrust].
    tilt: rad, main thrust tilt mu (> 0 tilts the thrust up), saturates to
    [mu_min, mu_max] (the servo's end stops; the ducts cannot tilt 180°).
    thrust_tail: N, tail thrust along body +y, saturates to the tail table's range.
    Out-of-range values are clipped by ``Airship.step`` (the actuators saturate);
    a non-finite value raises ``ValueError`` naming the field, here.
    """

    thrust_main: float = 0.0
    tilt: float = 0.0
    thrust_tail: float = 0.0

    def __post_init__(self) -> None:
        for name in ("thrust_main", "tilt", "thrust_tail"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"Command.{name} must be a finite number, got {value!r}")


def pack_params(params: AirshipParams) -> np.ndarray:
    """The float vector the compiled kernel reads (layout: see ``_derivatives``)."""
    Minv = np.linalg.inv(params.mass_matrix)
    I_B = params.inertia
    head = [
        params.m,
        params.weight_N,
        params.buoyancy_N,
        *params.rho_CM,
        *params.rho_M,
        *params.rho_T,
        params.c_u,
        params.c_v,
        params.c_w,
        params.c_p,
        params.c_q,
        params.c_r,
        *params.wind,
        params.tau_M,
        params.tau_mu,
        params.mu_rate_max,
    ]
    esc = [params.T_T_stopped_N, params.tau_T_brake, params.tail_stop_s, params.tau_T]
    return np.array(head + list(Minv.ravel()) + list(I_B.ravel()) + esc, dtype=np.float64)


@njit(cache=True)
def _derivatives_into(
    s: np.ndarray,
    P: np.ndarray,
    TM_cmd: float,
    mu_cmd: float,
    TT_cmd: float,
    tau_TT: float,
    d: np.ndarray,
) -> None:
    """ds/dt of the 15-state model into ``d``; actuator commands held over the step.

    P layout (``pack_params``): m, W, B, rho_CM(3), rho_M(3), rho_T(3),
    c_u, c_v, c_w, c_p, c_q, c_r, wind(3), tau_M, tau_mu, mu_rate_max,
    inv(M_RB) (36, row-major), I_B (9, row-major); then the tail ESC's
    T_T_stopped_N, tau_T_brake, tail_stop_s, tau_T (``_tail_target``).
    """
    m = P[0]
    W = P[1]
    B = P[2]
    xc, yc, zc = P[3], P[4], P[5]
    xm, ym, zm = P[6], P[7], P[8]
    xt, zt = P[9], P[11]  # (the tail force has no x, z part: y_T drops out)
    c_u, c_v, c_w, c_p, c_q, c_r = P[12], P[13], P[14], P[15], P[16], P[17]
    Wx, Wy, Wz = P[18], P[19], P[20]
    tau_M, tau_mu, mu_rate = P[21], P[22], P[23]
    Mi = P[24:60]
    Ib = P[60:69]

    phi, theta, psi = s[3], s[4], s[5]
    u, v, w, p, q, r = s[6], s[7], s[8], s[9], s[10], s[11]
    TM, mu, TT = s[12], s[13], s[14]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)

    # Eq. (5.9): r_dot = R_BI^T U_A + W, R_BI the 3-2-1 inertial → body rotation
    d[0] = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w + Wx
    d[1] = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w + Wy
    d[2] = -st * u + sf * ct * v + cf * ct * w + Wz
    # Eq. (5.13)
    d[5] = (q * sf + r * cf) / ct
    d[4] = q * cf - r * sf
    d[3] = p + (q * sf + r * cf) * st / ct

    # gravity direction in the body frame, R_BI [0, 0, 1]
    gx, gy, gz = -st, sf * ct, cf * ct
    Va = math.sqrt(u * u + v * v + w * w)
    # Eq. (5.16): propulsion forces; (5.15): P_A = P_AM + P_AT
    PMx, PMz = TM * math.cos(mu), -TM * math.sin(mu)
    # forces (body): Eq. (5.7) drag + R_BI F_G + P_A
    Fx = -c_u * u * Va + (W - B) * gx + PMx
    Fy = -c_v * v * Va + (W - B) * gy + TT
    Fz = -c_w * w * Va + (W - B) * gz + PMz
    # moments about the CB: Eq. (5.8) damping + M_G (weight at rho_CM) + Eq. (5.17)
    # (rho_M x P_AM = (ym PMz, zm PMx - xm PMz, -ym PMx); rho_T x P_AT = (-zt TT, 0, xt TT))
    Mx = -c_p * p + W * (yc * gz - zc * gy) + ym * PMz - zt * TT
    My = -c_q * q + W * (zc * gx - xc * gz) + zm * PMx - xm * PMz
    Mz = -c_r * r + W * (xc * gy - yc * gx) - ym * PMx + xt * TT

    # Coriolis-centripetal terms of Eqs. (5.12), (5.14)
    wxU_x = q * w - r * v
    wxU_y = r * u - p * w
    wxU_z = p * v - q * u
    wxr_x = q * zc - r * yc
    wxr_y = r * xc - p * zc
    wxr_z = p * yc - q * xc
    wwr_x = q * wxr_z - r * wxr_y
    wwr_y = r * wxr_x - p * wxr_z
    wwr_z = p * wxr_y - q * wxr_x
    Iw_x = Ib[0] * p + Ib[1] * q + Ib[2] * r
    Iw_y = Ib[3] * p + Ib[4] * q + Ib[5] * r
    Iw_z = Ib[6] * p + Ib[7] * q + Ib[8] * r
    rhs0 = Fx - m * (wxU_x + wwr_x)
    rhs1 = Fy - m * (wxU_y + wwr_y)
    rhs2 = Fz - m * (wxU_z + wwr_z)
    rhs3 = Mx - (q * Iw_z - r * Iw_y) - m * (yc * wxU_z - zc * wxU_y)
    rhs4 = My - (r * Iw_x - p * Iw_z) - m * (zc * wxU_x - xc * wxU_z)
    rhs5 = Mz - (p * Iw_y - q * Iw_x) - m * (xc * wxU_y - yc * wxU_x)
    for i in range(6):
        k = 6 * i
        d[6 + i] = (
            Mi[k] * rhs0
            + Mi[k + 1] * rhs1
            + Mi[k + 2] * rhs2
            + Mi[k + 3] * rhs3
            + Mi[k + 4] * rhs4
            + Mi[k + 5] * rhs5
        )

    # actuators: first-order lags; the tilt servo's rate is limited
    d[12] = (TM_cmd - TM) / tau_M
    mu_dot = (mu_cmd - mu) / tau_mu
    d[13] = min(max(mu_dot, -mu_rate), mu_rate)
    d[14] = (TT_cmd - TT) / tau_TT


@njit(cache=True)
def _derivatives(
    s: np.ndarray, P: np.ndarray, TM_cmd: float, mu_cmd: float, TT_cmd: float, tau_TT: float
) -> np.ndarray:
    """:func:`_derivatives_into` as a new array."""
    d = np.empty(15)
    _derivatives_into(s, P, TM_cmd, mu_cmd, TT_cmd, tau_TT, d)
    return d


@njit(cache=True)
def _rk4_into(
    s: np.ndarray,
    P: np.ndarray,
    dt: float,
    TM_cmd: float,
    mu_cmd: float,
    TT_cmd: float,
    tau_TT: float,
    k: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`rk4_step` into ``out`` (not ``s``) with the scratch rows ``k`` (5, 15): the
    same operations in the same order, element by element, without temporaries."""
    n = s.shape[0]
    k1, k2, k3, k4, x = k[0], k[1], k[2], k[3], k[4]
    half = 0.5 * dt
    _derivatives_into(s, P, TM_cmd, mu_cmd, TT_cmd, tau_TT, k1)
    for i in range(n):
        x[i] = s[i] + half * k1[i]
    _derivatives_into(x, P, TM_cmd, mu_cmd, TT_cmd, tau_TT, k2)
    for i in range(n):
        x[i] = s[i] + half * k2[i]
    _derivatives_into(x, P, TM_cmd, mu_cmd, TT_cmd, tau_TT, k3)
    for i in range(n):
        x[i] = s[i] + dt * k3[i]
    _derivatives_into(x, P, TM_cmd, mu_cmd, TT_cmd, tau_TT, k4)
    sixth = dt / 6.0
    for i in range(n):
        out[i] = s[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def rk4_step(
    s: np.ndarray,
    P: np.ndarray,
    dt: float,
    TM_cmd: float,
    mu_cmd: float,
    TT_cmd: float,
    tau_TT: float,
) -> np.ndarray:
    """One classical RK4 step of ``_derivatives`` with the commands held."""
    out = np.empty(s.shape[0])
    _rk4_into(s, P, dt, TM_cmd, mu_cmd, TT_cmd, tau_TT, np.empty((5, s.shape[0])), out)
    return out


def derivatives(
    s: np.ndarray,
    params_vector: np.ndarray,
    TM_cmd: float,
    mu_cmd: float,
    TT_cmd: float,
    tau_TT: float,
) -> np.ndarray:
    """ds/dt of the 15-state model (the compiled kernel; for other integrators)."""
    return _derivatives(
        s, params_vector, float(TM_cmd), float(mu_cmd), float(TT_cmd), float(tau_TT)
    )


# tail ESC modes (Ch. 1.1: on a sign change the motor goes through a full stop)
_RUN, _BRAKE, _STOPPED = 0.0, 1.0, 2.0


@njit(cache=True)
def _tail_target(
    TT: float, TT_cmd: float, t: float, esc: np.ndarray, P: np.ndarray
) -> tuple[float, float]:
    """Tail ESC (Ch. 1.1 reversal stop): (thrust target, time constant) of the step that
    starts at ``t`` (s) with tail thrust ``TT``; ``esc`` = (mode, direction, end of the
    stop, s), updated in place."""
    stopped, tau_brake, stop_s, tau_T = P[69], P[70], P[71], P[72]
    if esc[0] == _BRAKE:
        if abs(TT) <= stopped:
            esc[0] = _STOPPED
            esc[2] = t + stop_s
        else:
            return 0.0, tau_brake
    if esc[0] == _STOPPED:
        if t < esc[2] - 1e-9:
            return 0.0, tau_brake
        esc[0] = _RUN
        esc[1] = 0.0
    want = 0.0 if TT_cmd == 0.0 else math.copysign(1.0, TT_cmd)
    if esc[1] != 0.0 and want != 0.0 and want != esc[1]:
        esc[0] = _BRAKE
        return 0.0, tau_brake
    if want != 0.0:
        esc[1] = want
    elif abs(TT) <= stopped:
        esc[1] = 0.0
    return TT_cmd, tau_T


@njit(cache=True)
def _advance(
    s: np.ndarray,
    P: np.ndarray,
    dt: float,
    steps: int,
    n: int,
    TM: float,
    mu: float,
    TT: float,
    esc: np.ndarray,
    out: np.ndarray,
) -> tuple[float, float]:
    """``n`` RK4 steps from ``s`` (after ``steps`` steps of ``dt``) with the (saturated)
    commands held and the tail ESC in between; the states after each into ``out`` (n, 15).
    Returns the last step's tail (target, time constant)."""
    target, tau = 0.0, P[72]
    k = np.empty((5, s.shape[0]))
    for i in range(n):
        target, tau = _tail_target(s[14], TT, (steps + i) * dt, esc, P)
        _rk4_into(s, P, dt, TM, mu, target, tau, k, out[i])
        s = out[i]
    return target, tau


class Airship:
    """The MAE Blimp, integrated with fixed-step RK4 (default dt = 0.01 s, 100 Hz).

    ``step(cmd)`` clips the command to the actuators' ranges, runs the tail
    ESC's reversal logic (Ch. 1.1: a sign change of the tail thrust brakes the
    motor, target 0 N with ``tau_T_brake``, until |T_T| <= ``T_T_stopped_N``;
    holds it stopped for ``tail_stop_s``; then spins it up the other way with
    ``tau_T``), and advances one RK4 step with these actuator targets held over
    the step (between steps the model is a smooth ODE with piecewise-constant
    inputs, ``last_inputs``). Deterministic: the same commands from the same
    reset give the same flight, bit for bit.
    """

    def __init__(self, params: AirshipParams | None = None, *, dt: float = 0.01) -> None:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and 0.0 < dt <= 0.05):
            raise ValueError(f"Airship dt must be in (0, 0.05] s, got {dt!r}")
        self.params = params if params is not None else AirshipParams()
        self.dt = float(dt)
        self._P = pack_params(self.params)
        self._tail_lo, self._tail_hi = self.params.tail_thrust_range_N
        self.reset()

    def reset(self, **initial: float) -> AirshipState:
        """Back to the start pose (0, 0, -5), psi = 0, at rest at theta = theta_e.

        Keywords x, y, z, phi, theta, psi, u, v, w, p, q, r override the
        start values (SI units); actuators start at zero thrust, mu = 0.
        """
        values = dict(
            zip(
                _FIELDS_REST,
                (0.0, 0.0, -5.0, 0.0, self.params.theta_e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                strict=True,
            )
        )
        for name, value in initial.items():
            if name not in values:
                raise ValueError(
                    f"Airship.reset: unknown field {name!r}; use {', '.join(_FIELDS_REST)}"
                )
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"Airship.reset: {name} must be a finite number, got {value!r}")
            values[name] = float(value)
        if abs(values["theta"]) >= math.radians(80.0):
            raise ValueError("Airship.reset: |theta| must be < 80° (Eq. 5.13 is singular at 90°)")
        self._s = np.array([values[k] for k in _FIELDS_REST] + [0.0, 0.0, 0.0])
        self._t = 0.0
        self._steps = 0
        #: the tail ESC (``_tail_target``): mode, direction (±1, 0), end of the stop (s)
        self._esc = np.array([_RUN, 0.0, 0.0])
        self._out = np.empty((1, N_STATE))  # step()'s state, written by the kernel
        #: what the last step held: (T_M, mu, T_T targets, tau of the tail lag); the
        #: commands after saturation and the tail ESC, as given to ``derivatives``
        self.last_inputs = (0.0, 0.0, 0.0, self.params.tau_T)
        self._state = AirshipState(0.0, *self._s.tolist())
        return self._state

    @property
    def state(self) -> AirshipState:
        """The current state (frozen)."""
        return self._state

    @property
    def state_vector(self) -> np.ndarray:
        """The 15 integrated states (x … r, thrust_main, tilt, thrust_tail), a copy."""
        return self._s.copy()

    def _held(self, cmd: Command) -> tuple[float, float, float]:
        """The command saturated to the actuators' ranges."""
        if not isinstance(cmd, Command):
            raise ValueError(f"Airship.step needs a Command, got {type(cmd).__name__}")
        p = self.params
        # float(): the compiled kernel is specialised once, for floats (an int would
        # compile a second version, lazily: numba's compile is slow)
        return (
            float(min(max(cmd.thrust_main, 0.0), p.max_main_thrust_N)),
            float(min(max(cmd.tilt, p.mu_min), p.mu_max)),
            float(min(max(cmd.thrust_tail, self._tail_lo), self._tail_hi)),
        )

    def step(self, cmd: Command) -> AirshipState:
        """Advance one step of dt seconds under ``cmd`` and return the new state."""
        TM, mu, TT = self._held(cmd)
        out = self._out
        target, tau = _advance(
            self._s, self._P, self.dt, self._steps, 1, TM, mu, TT, self._esc, out
        )
        self.last_inputs = (TM, mu, target, tau)
        self._s = out[0].copy()
        self._steps += 1
        self._t = self._steps * self.dt
        self._state = AirshipState(self._t, *self._s.tolist())
        return self._state

    def mark(self) -> tuple[Any, ...]:
        """Where the flight is now (integrated states, step count, tail ESC, last inputs),
        to come back to with :meth:`restore`."""
        return (self._s.copy(), self._steps, self._esc.copy(), self.last_inputs, self._state)

    def restore(self, mark: tuple[Any, ...]) -> None:
        """Back to a :meth:`mark` of this airship: the next steps are the ones that
        followed it (the same commands give the same flight, bit for bit)."""
        s, self._steps, esc, self.last_inputs, self._state = mark
        self._s, self._esc = s.copy(), esc.copy()
        self._t = self._steps * self.dt

    def advance(self, cmd: Command, n: int) -> np.ndarray:
        """Advance ``n`` ≥ 1 steps of dt seconds under ``cmd`` (held), as ``n`` calls of
        :meth:`step` would; the state after each as AirshipState rows (n, 16) (t first).
        ``state`` is then the last of them."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"Airship.advance needs n >= 1 steps, got {n!r}")
        TM, mu, TT = self._held(cmd)
        rows = np.empty((n, N_STATE + 1))
        target, tau = _advance(
            self._s, self._P, self.dt, self._steps, n, TM, mu, TT, self._esc, rows[:, 1:]
        )
        rows[:, 0] = (self._steps + np.arange(1, n + 1)) * self.dt
        self.last_inputs = (TM, mu, target, tau)
        self._s = rows[-1, 1:].copy()
        self._steps += n
        self._t = self._steps * self.dt
        self._state = AirshipState(self._t, *self._s.tolist())
        return rows
