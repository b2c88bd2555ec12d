"""Blocks of physics steps (Airship.advance, TaskRun.update_rows, sim.flight_step) against
the step-by-step path they stand in for (Airship.step, TaskRun.update, sim.reward)."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest

from sim import Airship, AirshipState, make_task, reward, sticks_to_command
from sim.flight_data import ERROR_FIELDS, REWARD_TERMS, reward_rate, term_rates, within_box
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
        reached.append(one.reached)
    got_errors, got_legs, got_reached = [], [], []
    for start in range(1, rows.shape[0], 20):
        e, g, _, final = block.update_rows(rows[start : start + 20])
        got_errors.append(e)
        got_legs.append(g)
        got_reached.append(final)
        assert block.reached == final[-1]
    np.testing.assert_allclose(np.vstack(got_errors), errors, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.concatenate(got_legs), legs)
    # the final-box column: reached after each row, False on the first two legs' rows
    np.testing.assert_array_equal(np.concatenate(got_reached), reached)
    assert 0 < sum(reached) < len(reached)
    assert block.leg == one.leg == 2 and block.reached == one.reached
    assert block.time_reached_s == one.time_reached_s and block.finished == one.finished
    assert one.time_reached_s is not None  # the pilot completes the mission


def test_update_rows_stops_at_the_row_that_leaves_the_hangar() -> None:
    task = make_task("waypoint-z-1.0")
    ship = Airship()
    run = task.start(ship.state)
    run.update(ship.state)
    rows = ship.advance(sticks_to_command(2000, 1000, 1500), 3000)  # dive into the floor
    errors, legs, terms, final = run.update_rows(rows)
    first_out = int(np.argmax(rows[:, 3] > 0.0))
    assert errors.shape == (first_out + 1, 8) and legs.shape == (first_out + 1,)
    # a waypoint's one box is its final box: the box test of each row
    np.testing.assert_array_equal(final, within_box(*errors[:, :4].T))
    assert terms.shape == (first_out + 1, len(REWARD_TERMS))
    assert run.finished and run.left_hangar_s == pytest.approx(rows[first_out, 0], abs=1e-12)


@pytest.mark.parametrize("task_id", ["speed-u+0.10", "speed-w-0.15", "speed-r+0.15"])
def test_a_speed_tasks_moving_box_is_update_row_by_row(task_id: str) -> None:
    task = make_task(task_id)
    ship = Airship()
    one, block = task.start(ship.state), task.start(ship.state)
    rows = ship.advance(sticks_to_command(1700, 1600, 1800), 4000)  # past SPEED_OFF_S
    errors, legs, _, final = block.update_rows(rows)
    for row, got, got_final in zip(rows, errors, final, strict=True):
        state = AirshipState(*row.tolist())
        one.update(state)
        want = [getattr(one.error(state), f) for f in ERROR_FIELDS]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        assert got_final == one.reached
    np.testing.assert_array_equal(legs, 0.0)
    assert (block.reached, block.time_reached_s) == (one.reached, one.time_reached_s)


@functools.cache
def _flown_rows(task_id: str) -> tuple[np.ndarray, AirshipState]:
    """The synthetic pilot's flight of ``task_id`` (seed 1) as state rows, and its first
    state."""
    from sim import fly

    flight = fly(make_task(task_id), seed=1)
    return np.array([s.as_array() for s in flight.states]), flight.states[0]


@pytest.mark.parametrize(
    ("task_id", "block_rows"),
    [
        ("waypoint-x+7.0", 20),
        ("waypoint-psi-45", 7),
        ("mission-3d", 20),
        ("mission-3d", 7),
        ("speed-u-0.15", 20),
        ("speed-r+0.10", 13),
    ],
)
def test_the_compiled_update_is_the_numpy_reference(task_id: str, block_rows: int) -> None:
    # the kernel (update_rows) against its numpy form (update_rows_numpy), block by block,
    # over the pilot's whole flight: legs advance inside blocks, the box is reached
    rows, first = _flown_rows(task_id)
    task = make_task(task_id)
    compiled, numpy_form = task.start(first), task.start(first)
    compiled.update(first)
    numpy_form.update(first)
    for start in range(1, rows.shape[0], block_rows):
        block = rows[start : start + block_rows]
        got, want = compiled.update_rows(block), numpy_form.update_rows_numpy(block)
        for g, w in zip(got[:3], want[:3], strict=True):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(got[3], want[3])  # inside the final box
        for name in ("leg", "reached", "time_reached_s", "left_hangar_s", "finished", "pose"):
            assert getattr(compiled, name) == getattr(numpy_form, name), name
    assert compiled.time_reached_s is not None  # the pilot gets there


def test_the_compiled_update_leaves_the_hangar_as_the_reference() -> None:
    task = make_task("mission-3d")
    ship = Airship()
    compiled, numpy_form = task.start(ship.state), task.start(ship.state)
    rows = ship.advance(sticks_to_command(2000, 1000, 2000), 3000)  # dive into the floor
    got, want = compiled.update_rows(rows), numpy_form.update_rows_numpy(rows)
    assert got[0].shape == want[0].shape and got[0].shape[0] < rows.shape[0]
    for g, w in zip(got[:3], want[:3], strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[3], want[3])
    assert compiled.left_hangar_s == numpy_form.left_hangar_s is not None
    assert compiled.finished and numpy_form.finished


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
