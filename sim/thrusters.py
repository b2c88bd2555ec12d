"""PWM sticks ↔ actuator commands: the look-up tables of Ch. 5.2.1.

The one stick path for RC pilots, sliders, the synthetic pilot and the
learner (DESIGN.md §3): throttle (main, ch3), elevator (tilt, ch2), rudder
(tail, ch4), each in the stick range of ``sim.rc`` (1000–2000 µs).

- main: ``AirshipParams.main_table_us/_N`` (Fig. 5.7), 1000 µs = 0 N; linear
  interpolation between the table points.
- tilt: 1500 µs = mu 0; 1000 µs = ``mu_min`` (thrust down), 2000 µs = ``mu_max``
  (tilted up and back), linear on each side.
- tail: ``tail_table_us/_N`` (Fig. 5.9), 1500 µs = 0 N, right and left sides
  with different tables; rudder right (> 1500 µs) gives T_T < 0 (nose right).

Pulse widths outside the stick range are clipped (the receiver's end points);
non-finite values raise ``ValueError`` naming the stick. The dynamics of the
actuators (first-order lags, tilt servo, tail reversal stop) are in
``sim.airship``.

The maps are compiled (numba, ``to_sticks`` / ``held_command`` and the two they
are made of): the one implementation that the Python functions here, the
controller's compiled flight (``sim.controller_kernel``) and the learner's
decisions call. They read the airship as the vector ``C`` of
``sim.controller.airship_vector`` (c_u, c_w, c_r, x_T, mu_min, mu_max, T_max,
tail_lo, tail_hi; the maps use its last five) and the stick tables as arrays
(:func:`stick_tables`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.airship import Command
from sim.params import AirshipParams
from sim.rc import STICK_CENTRE_US, STICK_MAX_US, STICK_MIN_US

_LO, _MID, _HI = float(STICK_MIN_US), float(STICK_CENTRE_US), float(STICK_MAX_US)
_DEFAULT_PARAMS = AirshipParams()
#: id(params) → (params, its (C, main_us, main_N, tail_us, tail_N)); the params are kept,
#: so an id is never reused while its entry lives
_TABLES: dict[int, tuple[AirshipParams, tuple[np.ndarray, ...]]] = {}


def stick_tables(
    params: AirshipParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arguments the compiled maps read for ``params`` (default ``AirshipParams()``):
    (C, main_us, main_N, tail_us, tail_N), C as ``sim.controller.airship_vector``.
    Made once per params object (the last 16 are kept)."""
    p = params if params is not None else _DEFAULT_PARAMS
    entry = _TABLES.get(id(p))
    if entry is None or entry[0] is not p:
        lo, hi = p.tail_thrust_range_N
        C = np.array(
            [p.c_u, p.c_w, p.c_r, p.x_T, p.mu_min, p.mu_max, p.max_main_thrust_N, lo, hi],
            dtype=np.float64,
        )
        tables = tuple(
            np.array(v, dtype=np.float64)
            for v in (p.main_table_us, p.main_table_N, p.tail_table_us, p.tail_table_N)
        )
        if len(_TABLES) >= 16:
            _TABLES.clear()
        entry = _TABLES[id(p)] = (p, (C, *tables))
    return entry[1]  # type: ignore[return-value]


@njit(cache=True)
def _interp(x: float, xs: np.ndarray, ys: np.ndarray) -> float:
    """Linear interpolation in a table (xs increasing, x within it): i = bisect_right(xs, x)
    kept within [1, n − 1]."""
    i = 0
    while i < xs.shape[0] and xs[i] <= x:
        i += 1
    i = min(max(i, 1), xs.shape[0] - 1)
    return ys[i - 1] + (x - xs[i - 1]) / (xs[i] - xs[i - 1]) * (ys[i] - ys[i - 1])


@njit(cache=True)
def command_from_us(
    main: float,
    tilt: float,
    tail: float,
    C: np.ndarray,
    main_us: np.ndarray,
    main_N: np.ndarray,
    tail_us: np.ndarray,
    tail_N: np.ndarray,
) -> tuple[float, float, float]:
    """Sticks (µs, clipped to the stick range) → the commanded (T_M N, μ rad, T_T N):
    the main and tail tables, the tilt linear on each side of 1500 µs."""
    mu_min, mu_max = C[4], C[5]
    T_M = _interp(min(max(main, _LO), _HI), main_us, main_N)
    x = min(max(tilt, _LO), _HI)
    if x >= _MID:
        mu = (x - _MID) / (_HI - _MID) * mu_max
    else:
        mu = (_MID - x) / (_MID - _LO) * mu_min
    T_T = _interp(min(max(tail, _LO), _HI), tail_us, tail_N)
    return T_M, mu, T_T


@njit(cache=True)
def command_us(
    T_M: float,
    mu: float,
    T_T: float,
    C: np.ndarray,
    main_us: np.ndarray,
    main_N: np.ndarray,
    tail_us: np.ndarray,
    tail_N: np.ndarray,
) -> tuple[float, float, float]:
    """The inverse tables: (T_M, μ, T_T) saturated → (main, tilt, tail) µs. Main: the
    lowest pulse giving T_M (0 N → 1000 µs); tail: the pulse nearest 1500 µs giving T_T."""
    mu_min, mu_max, T_max, lo, hi = C[4], C[5], C[6], C[7], C[8]
    T = min(max(T_M, 0.0), T_max)
    main = _HI
    if T <= 0.0:
        main = _LO
    else:
        for i in range(1, main_us.shape[0]):
            if main_N[i] >= T and main_N[i] > main_N[i - 1]:
                frac = (T - main_N[i - 1]) / (main_N[i] - main_N[i - 1])
                main = main_us[i - 1] + frac * (main_us[i] - main_us[i - 1])
                break
    m = min(max(mu, mu_min), mu_max)
    if m >= 0.0:
        tilt = _MID + m / mu_max * (_HI - _MID)
    else:
        tilt = _MID - m / mu_min * (_MID - _LO)
    T = min(max(T_T, lo), hi)
    tail = _MID
    if T != 0.0:
        centre = 0
        while tail_us[centre] != _MID:
            centre += 1
        step = -1 if T > 0.0 else 1  # outwards from the centre on the side of T's sign
        i = centre
        tail = tail_us[i]
        while 0 <= i + step < tail_us.shape[0]:
            j = i + step
            a, b = tail_N[i], tail_N[j]
            if (b - T) * (a - T) <= 0.0 and a != b:
                tail = tail_us[i] + (T - a) / (b - a) * (tail_us[j] - tail_us[i])
                break
            i = j
            tail = tail_us[i]
    return main, tilt, tail


@njit(cache=True)
def to_sticks(
    T_M: float,
    mu: float,
    T_T: float,
    C: np.ndarray,
    main_us: np.ndarray,
    main_N: np.ndarray,
    tail_us: np.ndarray,
    tail_N: np.ndarray,
) -> tuple[float, float, float]:
    """:func:`command_us` rounded to whole µs (half to even, as ``round``), as an RC frame
    carries them."""
    main, tilt, tail = command_us(T_M, mu, T_T, C, main_us, main_N, tail_us, tail_N)
    return np.rint(main), np.rint(tilt), np.rint(tail)


@njit(cache=True)
def held_command(
    main: float,
    tilt: float,
    tail: float,
    C: np.ndarray,
    main_us: np.ndarray,
    main_N: np.ndarray,
    tail_us: np.ndarray,
    tail_N: np.ndarray,
) -> tuple[float, float, float]:
    """:func:`command_from_us` saturated as ``Airship._held``: (T_M, μ, T_T) as flown."""
    mu_min, mu_max, T_max, lo, hi = C[4], C[5], C[6], C[7], C[8]
    T_M, mu, T_T = command_from_us(main, tilt, tail, C, main_us, main_N, tail_us, tail_N)
    return (
        min(max(T_M, 0.0), T_max),
        min(max(mu, mu_min), mu_max),
        min(max(T_T, lo), hi),
    )


def _us(name: str, value: float) -> float:
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"stick {name} must be a finite pulse width in µs, got {value!r}")
    return float(value)


def main_thrust_from_us(us: float, params: AirshipParams) -> float:
    """Steady main thrust T_M (N) for a throttle pulse (µs), Fig. 5.7 table."""
    return sticks_to_command(us, _MID, _MID, params).thrust_main


def tilt_from_us(us: float, params: AirshipParams) -> float:
    """Tilt command mu (rad) for an elevator pulse (µs): linear each side of 1500."""
    return sticks_to_command(_LO, us, _MID, params).tilt


def tail_thrust_from_us(us: float, params: AirshipParams) -> float:
    """Steady tail thrust T_T (N) for a rudder pulse (µs), Fig. 5.9 tables."""
    return sticks_to_command(_LO, _MID, us, params).thrust_tail


def sticks_to_command(
    main_us: float, tilt_us: float, tail_us: float, params: AirshipParams | None = None
) -> Command:
    """Stick pulse widths (µs) → the commanded ``Command`` (N, rad, N)."""
    T_M, mu, T_T = command_from_us(
        _us("main", main_us), _us("tilt", tilt_us), _us("tail", tail_us), *stick_tables(params)
    )
    return Command(thrust_main=T_M, tilt=mu, thrust_tail=T_T)


def command_to_sticks(
    cmd: Command, params: AirshipParams | None = None
) -> tuple[float, float, float]:
    """``Command`` → (main, tilt, tail) pulse widths in µs (the inverse tables).

    Values beyond the actuators' ranges map to the end points (saturation).
    """
    return command_us(
        float(cmd.thrust_main), float(cmd.tilt), float(cmd.thrust_tail), *stick_tables(params)
    )
