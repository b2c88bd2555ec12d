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
"""

from __future__ import annotations

import math
from bisect import bisect_right

from sim.airship import Command
from sim.params import AirshipParams
from sim.rc import STICK_CENTRE_US, STICK_MAX_US, STICK_MIN_US


def _clip_us(name: str, value: float) -> float:
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"stick {name} must be a finite pulse width in µs, got {value!r}")
    return float(min(max(float(value), STICK_MIN_US), STICK_MAX_US))


def _interp(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    """Linear interpolation in a table (xs increasing, x within it); scalar, no numpy."""
    i = min(max(bisect_right(xs, x), 1), len(xs) - 1)
    x0, x1 = xs[i - 1], xs[i]
    return ys[i - 1] + (x - x0) / (x1 - x0) * (ys[i] - ys[i - 1])


def main_thrust_from_us(us: float, params: AirshipParams) -> float:
    """Steady main thrust T_M (N) for a throttle pulse (µs), Fig. 5.7 table."""
    return _interp(_clip_us("main", us), params.main_table_us, params.main_table_N)


def main_us_from_thrust(thrust_N: float, params: AirshipParams) -> float:
    """Inverse of ``main_thrust_from_us``: the lowest pulse giving ``thrust_N``.

    Thrust is clipped to [0, max]; 0 N gives 1000 µs (throttle low).
    """
    T = min(max(thrust_N, 0.0), params.max_main_thrust_N)
    if T <= 0.0:
        return float(STICK_MIN_US)
    us, newton = params.main_table_us, params.main_table_N
    for i in range(1, len(us)):
        if newton[i] >= T and newton[i] > newton[i - 1]:
            frac = (T - newton[i - 1]) / (newton[i] - newton[i - 1])
            return us[i - 1] + frac * (us[i] - us[i - 1])
    return float(STICK_MAX_US)


def tilt_from_us(us: float, params: AirshipParams) -> float:
    """Tilt command mu (rad) for an elevator pulse (µs): linear each side of 1500."""
    x = _clip_us("tilt", us)
    if x >= STICK_CENTRE_US:
        return (x - STICK_CENTRE_US) / (STICK_MAX_US - STICK_CENTRE_US) * params.mu_max
    return (STICK_CENTRE_US - x) / (STICK_CENTRE_US - STICK_MIN_US) * params.mu_min


def tilt_us_from_tilt(mu: float, params: AirshipParams) -> float:
    """Inverse of ``tilt_from_us``; mu clipped to [mu_min, mu_max]."""
    m = min(max(mu, params.mu_min), params.mu_max)
    if m >= 0.0:
        return STICK_CENTRE_US + m / params.mu_max * (STICK_MAX_US - STICK_CENTRE_US)
    return STICK_CENTRE_US - m / params.mu_min * (STICK_CENTRE_US - STICK_MIN_US)


def tail_thrust_from_us(us: float, params: AirshipParams) -> float:
    """Steady tail thrust T_T (N) for a rudder pulse (µs), Fig. 5.9 tables."""
    return _interp(_clip_us("tail", us), params.tail_table_us, params.tail_table_N)


def tail_us_from_thrust(thrust_N: float, params: AirshipParams) -> float:
    """Inverse of ``tail_thrust_from_us``: the pulse nearest 1500 µs giving ``thrust_N``.

    Thrust is clipped to the table's range; 0 N gives 1500 µs.
    """
    lo, hi = params.tail_thrust_range_N
    T = min(max(thrust_N, lo), hi)
    if T == 0.0:
        return float(STICK_CENTRE_US)
    us, newton = params.tail_table_us, params.tail_table_N
    centre = us.index(STICK_CENTRE_US)
    # walk outwards from the centre on the side whose thrust has T's sign
    step = -1 if T > 0.0 else 1
    i = centre
    while 0 <= i + step < len(us):
        j = i + step
        a, b = newton[i], newton[j]
        if (b - T) * (a - T) <= 0.0 and a != b:
            frac = (T - a) / (b - a)
            return us[i] + frac * (us[j] - us[i])
        i = j
    return us[i]


def sticks_to_command(
    main_us: float, tilt_us: float, tail_us: float, params: AirshipParams | None = None
) -> Command:
    """Stick pulse widths (µs) → the commanded ``Command`` (N, rad, N)."""
    p = params if params is not None else AirshipParams()
    return Command(
        thrust_main=main_thrust_from_us(main_us, p),
        tilt=tilt_from_us(tilt_us, p),
        thrust_tail=tail_thrust_from_us(tail_us, p),
    )


def command_to_sticks(
    cmd: Command, params: AirshipParams | None = None
) -> tuple[float, float, float]:
    """``Command`` → (main, tilt, tail) pulse widths in µs (the inverse tables).

    Values beyond the actuators' ranges map to the end points (saturation).
    """
    p = params if params is not None else AirshipParams()
    return (
        main_us_from_thrust(cmd.thrust_main, p),
        tilt_us_from_tilt(cmd.tilt, p),
        tail_us_from_thrust(cmd.thrust_tail, p),
    )
