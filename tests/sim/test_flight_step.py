"""Blocks of physics steps (Airship.advance, TaskRun.update_rows, sim.flight_step) against
the step-by-step path they stand in for (Airship.step, TaskRun.update, sim.reward)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sim import Airship, AirshipState, make_task, reward, sticks_to_command
from sim.flight_data import ERROR_FIELDS, reward_rate, term_rates, within_box
from sim.flight_step import FlightStepper
from sim.hangar import inside_hangar


def _sticks(seed: int, n: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(1000.0, 2000.0, (n, 3))


def test_advance_is_n_steps_bit_for_bit() -> None:
    # rudder flipping every 0.13 s drives the tail ESC through brake, stop and reversal
    one, block = Airship(), Airship()
    for k, (main, tilt, _) in enumerate(_sticks(1, 40)):
        cmd = sticks_to_command(main, tilt, 2000.0 if k % 2 else 1000.0)
        stepped = np.array([one.step(cmd).as_array() for _ in range(13)])
        rows = block.advance(cmd, 13)
        np.testing.assert_array_equal(rows, stepped)
        assert block.last_inputs == one.last_inputs
    assert block.state == one.state
    with pytest.raises(ValueError, match="n >= 1"):
        block.advance(cmd, 0)


def test_update_rows_is_update_row_by_row() -> None:
    # mission-3d flown by the synthetic pilot's sticks: legs advance inside the blocks
    from sim import fly

    task = make_task("mission-3d")
    flight = fly(task, seed=0)
    rows = np.array([s.as_array() for s in flight.states])
    one, block = task.start(flight.states[0]), task.start(flight.states[0])
    one.update(flight.states[0])
    block.update(flight.states[0])
    errors, legs, reached = [], [], []
    for state in flight.states[1:]:
        one.update(state)
        err = one.error(state)
        errors.append([getattr(err, f) for f in ERROR_FIELDS])
        legs.append(one.legs_to_go)
    got_errors, got_legs = [], []
    for start in range(1, rows.shape[0], 20):
        e, g = block.update_rows(rows[start : start + 20])
        got_errors.append(e)
        got_legs.append(g)
        reached.append(block.reached)
    np.testing.assert_allclose(np.vstack(got_errors), errors, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.concatenate(got_legs), legs)
    assert block.leg == one.leg == 2 and block.reached == one.reached
    assert block.time_reached_s == one.time_reached_s and block.finished == one.finished
    assert one.time_reached_s is not None  # the pilot completes the mission


def test_update_rows_stops_at_the_row_that_leaves_the_hangar() -> None:
    task = make_task("waypoint-z-1.0")
    ship = Airship()
    run = task.start(ship.state)
    run.update(ship.state)
    rows = ship.advance(sticks_to_command(2000, 1000, 1500), 3000)  # dive into the floor
    errors, legs = run.update_rows(rows)
    first_out = int(np.argmax(rows[:, 3] > 0.0))
    assert errors.shape == (first_out + 1, 8) and legs.shape == (first_out + 1,)
    assert run.finished and run.left_hangar_s == pytest.approx(rows[first_out, 0], abs=1e-12)


def test_a_speed_task_goes_row_by_row() -> None:
    task = make_task("speed-u+0.10")
    ship = Airship()
    one, block = task.start(ship.state), task.start(ship.state)
    rows = ship.advance(sticks_to_command(1700, 1500, 1500), 1000)
    errors, _ = block.update_rows(rows)
    for row, got in zip(rows, errors, strict=True):
        state = AirshipState(*row.tolist())
        one.update(state)
        np.testing.assert_array_equal(got, [getattr(one.error(state), f) for f in ERROR_FIELDS])


def test_term_rates_add_up_to_the_reward() -> None:
    rng = np.random.default_rng(3)
    states, errors = rng.normal(size=(50, 16)), rng.normal(size=(50, 8))
    rates = term_rates(states, errors)
    np.testing.assert_allclose(rates.sum(axis=1), reward_rate(states, errors), rtol=1e-13)
    # dx alone: −1·dx² (weight 1 per m² s, REWARD_WEIGHTS)
    np.testing.assert_array_equal(rates[:, 0], -(errors[:, 0] ** 2))


def test_box_and_hangar_tests_take_arrays() -> None:
    dx = np.array([0.5, 0.51, 0.0])
    np.testing.assert_array_equal(within_box(dx, 0.0, 0.0, 0.0), [True, False, True])
    assert within_box(0.5, 0.5, 0.4, 0.1) is True
    np.testing.assert_array_equal(
        inside_hangar(np.array([0.0, 55.1]), 0.0, np.array([-1.0, -1.0])), [True, False]
    )
    assert inside_hangar(0.0, 0.0, 0.1) is False


def test_the_stepper_returns_the_flights_reward() -> None:
    task = replace(make_task("waypoint-psi-45"), duration_s=4.0)
    stepper = FlightStepper(task)
    ship = Airship()
    run = task.start(ship.state)
    run.update(ship.state)
    for main, tilt, tail in _sticks(2, 20):
        block = stepper.advance(main, tilt, tail, 20)
        cmd = sticks_to_command(main, tilt, tail)
        for k in range(20):
            state = ship.step(cmd)
            run.update(state)
            assert block.rewards[k] == pytest.approx(
                reward(run.error(state), state, run.legs_to_go), rel=1e-12
            )
    assert stepper.finished and stepper.state == ship.state
