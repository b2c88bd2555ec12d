"""PWM ↔ command tables (sim/thrusters.py): neutral sticks, inverses, saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import AirshipParams, Command, command_to_sticks, sticks_to_command
from sim.thrusters import main_thrust_from_us, tail_thrust_from_us, tilt_from_us

P = AirshipParams()


def test_neutral_sticks_mean_neutral_airship() -> None:
    # DESIGN.md §3: throttle low = no thrust, elevator centred = mu 0, rudder centred = 0 N
    assert sticks_to_command(1000, 1500, 1500, P) == Command(0.0, 0.0, 0.0)
    assert command_to_sticks(Command(), P) == (1000.0, 1500.0, 1500.0)


def test_table_end_points() -> None:
    assert main_thrust_from_us(2000, P) == P.max_main_thrust_N
    assert tilt_from_us(2000, P) == P.mu_max and tilt_from_us(1000, P) == P.mu_min
    lo, hi = P.tail_thrust_range_N
    assert tail_thrust_from_us(1000, P) == hi and tail_thrust_from_us(2000, P) == lo


def test_tail_left_and_right_tables_differ() -> None:
    # Fig. 5.9: the two directions are not symmetric
    for d in (150, 300, 500):
        assert tail_thrust_from_us(1500 - d, P) != -tail_thrust_from_us(1500 + d, P)
    # rudder right (> 1500 µs) pushes the stern left: T_T < 0, the nose yaws right
    assert tail_thrust_from_us(1800, P) < 0.0 < tail_thrust_from_us(1200, P)


def test_main_table_interpolates_linearly() -> None:
    # halfway between two table points (np.interp as the reference)
    us = 0.5 * (P.main_table_us[3] + P.main_table_us[4])
    assert main_thrust_from_us(us, P) == pytest.approx(
        0.5 * (P.main_table_N[3] + P.main_table_N[4]), abs=1e-15
    )


@given(
    T=st.floats(0.0, 0.78), mu=st.floats(-math.pi / 2, 3 * math.pi / 4), TT=st.floats(-0.22, 0.18)
)
def test_command_to_sticks_inverts_sticks_to_command(T: float, mu: float, TT: float) -> None:
    cmd = Command(T, mu, TT)
    back = sticks_to_command(*command_to_sticks(cmd, P), P)
    assert back.thrust_main == pytest.approx(T, abs=1e-12)
    assert back.tilt == pytest.approx(mu, abs=1e-12)
    assert back.thrust_tail == pytest.approx(TT, abs=1e-12)


@given(main=st.floats(1000, 2000), tilt=st.floats(1000, 2000), tail=st.floats(1000, 2000))
def test_sticks_round_trip_outside_dead_bands(main: float, tilt: float, tail: float) -> None:
    main_us, tilt_us, tail_us = command_to_sticks(sticks_to_command(main, tilt, tail, P), P)
    assert tilt_us == pytest.approx(tilt, abs=1e-9)
    # dead bands (no thrust below 1100 µs, none in 1440..1560 µs) map to their edge
    if main > P.main_table_us[1]:
        assert main_us == pytest.approx(main, abs=1e-9)
    else:
        assert main_us == 1000.0
    if not 1440.0 <= tail <= 1560.0:
        assert tail_us == pytest.approx(tail, abs=1e-9)
    else:
        assert tail_us == 1500.0


def test_pulses_outside_1000_2000_are_clipped() -> None:
    assert sticks_to_command(2300, 700, 900, P) == sticks_to_command(2000, 1000, 1000, P)


def test_out_of_range_commands_map_to_end_points() -> None:
    assert command_to_sticks(Command(5.0, 9.0, 9.0), P) == (2000.0, 2000.0, 1000.0)
    assert command_to_sticks(Command(-1.0, -9.0, -9.0), P) == (1000.0, 1000.0, 2000.0)


@pytest.mark.parametrize("position", [0, 1, 2])
def test_non_finite_stick_raises_naming_it(position: int) -> None:
    sticks = [1500.0, 1500.0, 1500.0]
    sticks[position] = math.nan
    name = ("main", "tilt", "tail")[position]
    with pytest.raises(ValueError, match=f"stick {name}"):
        sticks_to_command(*sticks, P)


def test_tables_are_monotone() -> None:
    us = np.linspace(1000, 2000, 501)
    main = [main_thrust_from_us(x, P) for x in us]
    tail = [tail_thrust_from_us(x, P) for x in us]
    assert np.all(np.diff(main) >= 0.0) and np.all(np.diff(tail) <= 0.0)


@settings(deadline=None)  # the first example may compile the maps
@given(main=st.floats(900, 2100), tilt=st.floats(900, 2100), tail=st.floats(900, 2100))
def test_compiled_stick_map_is_the_tables_interpolated(
    main: float, tilt: float, tail: float
) -> None:
    # the reference: numpy's linear interpolation of the Fig. 5.7 / 5.9 tables (it holds the
    # end values outside them, as the stick range's clipping does), the tilt's two lines
    cmd = sticks_to_command(main, tilt, tail, P)
    assert cmd.thrust_main == pytest.approx(
        np.interp(main, P.main_table_us, P.main_table_N), abs=1e-12
    )
    assert cmd.thrust_tail == pytest.approx(
        np.interp(tail, P.tail_table_us, P.tail_table_N), abs=1e-12
    )
    x = min(max(tilt, 1000.0), 2000.0)
    mu = (x - 1500) / 500 * P.mu_max if x >= 1500 else (1500 - x) / 500 * P.mu_min
    assert cmd.tilt == pytest.approx(mu, abs=1e-12)


@settings(deadline=None)  # the first example may compile the maps and the airship
@given(T=st.floats(-1.0, 1.0), mu=st.floats(-3.0, 3.0), TT=st.floats(-0.5, 0.5))
def test_rounded_sticks_and_held_command_kernels(T: float, mu: float, TT: float) -> None:
    from sim import Airship
    from sim.thrusters import held_command, stick_tables, to_sticks

    tables = stick_tables(P)
    sticks = to_sticks(T, mu, TT, *tables)
    # whole µs, half to even as Python's round, of the unrounded inverse tables
    assert sticks == tuple(float(round(v)) for v in command_to_sticks(Command(T, mu, TT), P))
    # the held command: the stick map saturated to the actuators' ranges (Airship._held)
    held = held_command(*sticks, *tables)
    assert held == Airship(P)._held(sticks_to_command(*sticks, P))
