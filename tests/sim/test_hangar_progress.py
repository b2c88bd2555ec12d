"""The hangar geofence and the mission progress term of the reward (sim.hangar, sim.tasks)."""

from __future__ import annotations

import math

import pytest

from sim import Airship, Command, fly, make_task
from sim.hangar import HANGAR_HALF_WIDTH_M, HANGAR_HEIGHT_M, inside_hangar
from sim.tasks import leg_costs, reward


def test_hangar_walls_floor_and_ceiling() -> None:
    assert inside_hangar(0.0, 0.0, -5.0)
    assert inside_hangar(HANGAR_HALF_WIDTH_M, -HANGAR_HALF_WIDTH_M, -HANGAR_HEIGHT_M)
    assert not inside_hangar(HANGAR_HALF_WIDTH_M + 0.01, 0.0, -5.0)
    assert not inside_hangar(0.0, -HANGAR_HALF_WIDTH_M - 0.01, -5.0)
    assert not inside_hangar(0.0, 0.0, 0.01)  # below the floor (NED: z down)
    assert not inside_hangar(0.0, 0.0, -HANGAR_HEIGHT_M - 0.01)


def test_leaving_the_hangar_ends_the_flight() -> None:
    ship = Airship()
    state = ship.reset()
    run = make_task("waypoint-x+7.0").start(state)
    run.update(state)
    assert run.left_hangar_s is None and not run.finished
    outside = ship.reset(x=HANGAR_HALF_WIDTH_M + 1.0)
    run.update(outside)
    assert run.left_hangar_s == pytest.approx(0.0) and run.finished


def test_leg_costs_of_mission_3d() -> None:
    # turn -30 deg, forward 7 m, climb -2 m: w_h (pi/6)^2, w_p 7^2, w_p 2^2 (weights 1)
    costs = leg_costs(make_task("mission-3d").spec)
    assert costs == pytest.approx((math.radians(30.0) ** 2, 49.0, 4.0), rel=1e-12)
    assert leg_costs(make_task("waypoint-x+7.0").spec) == ()
    state = Airship().reset()
    run = make_task("mission-3d").start(state)
    run.update(state)
    assert run.legs_to_go == pytest.approx(53.0)  # legs 2 and 3 are still to go
    err = run.error(state)
    assert reward(err, state, run.legs_to_go) == pytest.approx(reward(err, state) - 53.0)


def test_a_mission_that_stops_short_scores_worse_than_one_that_completes() -> None:
    task = make_task("mission-3d")
    pilot = fly(task, seed=0)
    assert pilot.reached
    # hovering at the start never finishes the first leg (the turn): every later leg's
    # cost is paid for the whole task
    ship = Airship()
    state = ship.reset()
    run = task.start(state)
    run.update(state)
    hover = 0.0
    for _ in range(round(task.duration_s / 0.01)):
        state = ship.step(Command())
        run.update(state)
        hover += reward(run.error(state), state, run.legs_to_go) * 0.01
    assert run.leg == 0
    assert hover < pilot.return_
