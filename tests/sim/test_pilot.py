"""The synthetic pilot (sim/pilot.py): completes the catalogue, flies like Ch. 6.1's pilot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import CATALOGUE, Airship, SyntheticPilot, make_task
from sim.pilot import Flight, fly
from sim.tasks import SPEED_OFF_S, SPEED_ON_S


@pytest.mark.parametrize("task_id", list(CATALOGUE))
def test_every_catalogue_task_ends_inside_the_box(task_id: str) -> None:
    flight = fly(CATALOGUE[task_id], seed=0)
    assert flight.reached, f"{task_id}: final error {flight.final_error}"
    assert flight.final_error.inside()
    assert flight.states[-1].t == pytest.approx(CATALOGUE[task_id].duration_s)


def test_other_seeds_complete_the_hard_tasks() -> None:
    # the tasks where underactuation bites: backing up (thrust tilts up), big turns
    # (the tail thruster also pushes sideways)
    for task_id in ("waypoint-x-7.0", "waypoint-psi+90", "speed-r+0.15"):
        for seed in (1, 2):
            flight = fly(CATALOGUE[task_id], seed=seed)
            assert flight.reached, f"{task_id} seed {seed}: {flight.final_error}"


def _series(flight: Flight, name: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([s.t for s in flight.states])
    return t, np.array([getattr(s, name) for s in flight.states])


def test_forward_speed_demo_has_lag_overshoot_and_steady_error() -> None:
    # Fig. 6.2 (u = 0.1 m/s): the pilot starts "a few seconds" late, overshoots, and
    # holds the speed with some error
    flight = fly(make_task("speed-u+0.10"), seed=0)
    first_thrust = next(
        t for t, (main, _, _) in zip(flight.stick_t, flight.sticks, strict=True) if main > 1000
    )
    assert 1.0 < first_thrust - SPEED_ON_S < 5.0
    t, u = _series(flight, "u")
    moving = (t > SPEED_ON_S) & (t < SPEED_OFF_S)
    assert u[moving].max() > 0.12  # > 20 % overshoot of 0.1 m/s
    hold = (t > SPEED_OFF_S - 10.0) & (t < SPEED_OFF_S)
    assert 0.005 < abs(u[hold].mean() - 0.1) < 0.05
    # the forward push pitches the nose and stirs up vertical motion (Ch. 6.1.1)
    _, w = _series(flight, "w")
    assert np.abs(w[moving]).max() > 0.002


def test_waypoint_demo_overshoots_then_settles() -> None:
    # Fig. 6.14 (x = 7 m): slow response with overshoot
    flight = fly(make_task("waypoint-x+7.0"), seed=0)
    _, x = _series(flight, "x")
    assert x.max() > 7.0 + 0.3
    assert abs(x[-1] - 7.0) < 0.5


def test_backing_up_climbs_because_the_ducts_cannot_tilt_180() -> None:
    # Ch. 6.1.2: backward thrust has an upward part; the pilot must fight the altitude
    flight = fly(make_task("waypoint-x-7.0"), seed=0)
    _, z = _series(flight, "z")
    assert z.min() < -5.5
    assert flight.reached


def test_pilot_is_deterministic_per_seed() -> None:
    a = fly(make_task("waypoint-psi+45"), seed=3)
    b = fly(make_task("waypoint-psi+45"), seed=3)
    c = fly(make_task("waypoint-psi+45"), seed=4)
    assert a.states == b.states and a.sticks == b.sticks
    assert a.sticks != c.sticks


def test_sticks_are_integer_pulses_in_range() -> None:
    flight = fly(make_task("mission-3d"), seed=0)
    assert len(flight.sticks) == pytest.approx(len(flight.states) / 2, abs=1)  # 50 Hz
    for sample in flight.sticks:
        assert all(isinstance(v, int) and 1000 <= v <= 2000 for v in sample)


def test_pilot_acts_on_what_it_saw_a_reaction_time_ago() -> None:
    task = make_task("waypoint-psi+90")
    ship = Airship()
    state = ship.reset()
    pose = task.start(state).update(state)
    slow = SyntheticPilot(task, seed=0, reaction_s=1.0)
    assert slow.act(state, pose)[2] != 1500  # the box is 90° off from the start: rudder
    with pytest.raises(ValueError, match="reaction_s"):
        SyntheticPilot(task, reaction_s=math.nan)


def test_flight_return_is_the_sum_of_reward_rates() -> None:
    flight = fly(make_task("waypoint-z-3.5"), seed=0)
    assert flight.return_ < 0.0
    # a better flight (reaching sooner) has a higher return than a slow one
    slow = fly(make_task("waypoint-z-1.0"), seed=0)
    assert slow.return_ < flight.return_


def test_pilot_holds_x_while_descending_after_a_surge() -> None:
    # mission-3d: the descent leg starts the moment the forward box is entered (|dx| <=
    # 0.5 m, sim.REACH_TOL), the airship still surging at ~0.17 m/s; the pilot stops and
    # holds x within that tolerance while descending 2 m (without the x-first rule it
    # drifted 1.4 m past the target: measured, sim/pilot.py history)
    task = make_task("mission-3d")
    flight = fly(task, seed=0)
    run = task.start(flight.states[0])
    descent_dx = []
    for state in flight.states[1:]:
        run.update(state)
        if run.leg == 2:
            descent_dx.append(abs(run.error(state).dx))
    assert descent_dx, "the pilot never got to the descent"
    assert max(descent_dx) <= 0.5 + 0.02  # the box's x tolerance at entry, 2 cm of sampling
    assert flight.reached
