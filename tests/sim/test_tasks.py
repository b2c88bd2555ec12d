"""Tasks, catalogue, target box, task error and reward (sim/tasks.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim import (
    CATALOGUE,
    REACH_TOL,
    Airship,
    AirshipState,
    Command,
    TargetPose,
    TaskError,
    make_task,
    reward,
    task_error,
    wrap_angle,
)
from sim.flight_data import STATE_FIELDS
from sim.tasks import SPEED_OFF_S, SPEED_ON_S


def state_at(t: float = 0.0, **kw: float) -> AirshipState:
    """A state at rest at z = -5 m and time t, but for the fields kw."""
    return AirshipState(**{**dict.fromkeys(STATE_FIELDS, 0.0), "z": -5.0, "t": t, **kw})


def test_catalogue_has_the_24_demonstrations_and_the_mission() -> None:
    # Ch. 6.1: 12 speed commands (Figs. 6.2-6.13), 12 waypoints (Figs. 6.14-6.25); Ch. 6.3
    assert len(CATALOGUE) == 25
    speeds = [k for k in CATALOGUE if k.startswith("speed-")]
    waypoints = [k for k in CATALOGUE if k.startswith("waypoint-")]
    assert len(speeds) == 12 and len(waypoints) == 12
    for known in (
        "speed-u+0.10",
        "speed-u-0.15",
        "speed-w+0.10",
        "speed-r-0.15",
        "waypoint-x+7.0",
        "waypoint-x-3.5",
        "waypoint-z-1.0",
        "waypoint-z-9.0",
        "waypoint-psi+45",
        "waypoint-psi-90",
        "mission-3d",
    ):
        assert known in CATALOGUE
    assert CATALOGUE["waypoint-z-6.5"].spec == {"kind": "waypoint", "z": -6.5}
    assert CATALOGUE["mission-3d"].spec["legs"] == [
        {"turn_deg": -30.0},
        {"forward_m": 7.0},
        {"climb_m": -2.0},
    ]


def test_make_task_by_id_and_by_spec() -> None:
    assert make_task("waypoint-x+7.0") is CATALOGUE["waypoint-x+7.0"]
    assert make_task({"kind": "waypoint", "x": 7}) is CATALOGUE["waypoint-x+7.0"]
    custom = make_task({"kind": "waypoint", "x": 2.0, "psi_deg": 30})
    assert custom.id == "waypoint-x+2.0-psi+30"
    assert custom.duration_s > 0 and "x = 2 m" in custom.description


@pytest.mark.parametrize(
    "spec, words",
    [
        ("no-such-task", "unknown task id"),
        ({"kind": "dance"}, "kind must be"),
        ({"kind": "speed", "axis": "v", "value": 0.1}, "speed axis"),
        ({"kind": "speed", "axis": "u", "value": math.nan}, "value must be a finite"),
        ({"kind": "speed", "axis": "u", "value": 3.0}, "speed value"),
        ({"kind": "waypoint"}, "at least one of"),
        ({"kind": "waypoint", "x": "far"}, "x must be a finite"),
        ({"kind": "waypoint", "x": 1.0, "colour": 1}, "unknown key"),
        ({"kind": "mission", "legs": []}, "non-empty list"),
        ({"kind": "mission", "legs": [{"jump_m": 1}]}, "unknown key 'jump_m'"),
        ([1, 2], "JSON object"),
    ],
)
def test_bad_specs_raise_naming_the_problem(spec: object, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        make_task(spec)  # type: ignore[arg-type]


def test_wrap_angle_range() -> None:
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


@given(a=st.floats(-50.0, 50.0))
def test_wrap_angle_is_in_half_open_range_and_equivalent(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_error_is_in_the_heading_frame() -> None:
    # airship heading 90° (east); a box 2 m east and 1 m north is 2 m ahead, 1 m left
    s = state_at(x=0.0, y=0.0, psi=math.pi / 2)
    e = task_error(s, TargetPose(1.0, 2.0, -6.0, math.radians(-170.0)))
    assert (e.dx, e.dy, e.dz) == pytest.approx((2.0, -1.0, -1.0), abs=1e-12)
    # psi error wrapped: -170° - 90° = -260° → +100°
    assert math.degrees(e.dpsi) == pytest.approx(100.0, abs=1e-9)


def test_speed_task_box_moves_between_the_two_steps() -> None:
    run = make_task("speed-u+0.10").start(state_at(psi=math.pi / 2))
    assert run.pose_at(SPEED_ON_S) == TargetPose(0.0, 0.0, -5.0, math.pi / 2, u=0.1)
    mid = run.pose_at(SPEED_ON_S + 10.0)
    assert (mid.x, mid.y, mid.u) == pytest.approx((0.0, 1.0, 0.1), abs=1e-12)
    end = run.pose_at(SPEED_OFF_S + 5.0)
    assert end.y == pytest.approx(0.1 * (SPEED_OFF_S - SPEED_ON_S)) and end.u == 0.0
    yaw = make_task("speed-r-0.15").start(state_at())
    assert yaw.pose_at(SPEED_ON_S + 2.0).psi == pytest.approx(-0.3)
    down = make_task("speed-w+0.10").start(state_at())
    assert down.pose_at(SPEED_ON_S + 4.0).z == pytest.approx(-4.6)


def test_speed_error_is_relative_to_the_box() -> None:
    run = make_task("speed-u+0.15").start(state_at())
    run.update(state_at(t=10.0, u=0.1))
    assert run.error(state_at(t=10.0, u=0.1)).du == pytest.approx(0.05)


def test_waypoint_keeps_missing_fields_of_the_start_pose() -> None:
    run = make_task("waypoint-psi+45").start(state_at(x=1.0, y=2.0, z=-4.0))
    assert run.update(state_at()) == TargetPose(1.0, 2.0, -4.0, math.radians(45.0))


def test_reached_uses_the_box_tolerances() -> None:
    tx, ty, tz, tpsi = REACH_TOL
    run = make_task("waypoint-x+7.0").start(state_at())
    run.update(state_at(t=1.0, x=7.0 - 0.99 * tx, y=0.99 * ty, z=-5.0 + 0.99 * tz))
    assert run.reached and run.time_reached_s == 1.0
    run.update(state_at(t=1.5, x=7.0, psi=-0.99 * tpsi))
    assert run.reached
    run.update(state_at(t=1.5, x=7.0, psi=-1.01 * tpsi))
    assert not run.reached
    run.update(state_at(t=2.0, x=7.0 - 1.01 * tx))
    assert not run.reached and run.time_reached_s == 1.0
    assert not run.finished
    run.update(state_at(t=run.task.duration_s))
    assert run.finished


def test_speed_task_is_reached_only_after_the_box_stops() -> None:
    run = make_task("speed-w+0.10").start(state_at())
    run.update(state_at(t=1.0))
    assert not run.reached  # inside the (still) box, but the task has not played out
    z_end = -5.0 + 0.1 * (SPEED_OFF_S - SPEED_ON_S)
    run.update(state_at(t=SPEED_OFF_S + 1.0, z=z_end))
    assert run.reached


def test_mission_legs_advance_when_reached() -> None:
    run = make_task("mission-3d").start(state_at())
    turn = math.radians(-30.0)
    assert run.update(state_at()).psi == pytest.approx(turn)
    run.update(state_at(t=1.0, psi=turn))  # leg 1 reached → leg 2: 7 m ahead
    assert run.leg == 1 and not run.reached
    assert (run.pose.x, run.pose.y) == pytest.approx((7 * math.cos(turn), 7 * math.sin(turn)))
    run.update(state_at(t=2.0, x=run.pose.x, y=run.pose.y, psi=turn))
    assert run.leg == 2 and run.pose.z == pytest.approx(-3.0)
    run.update(state_at(t=3.0, x=run.pose.x, y=run.pose.y, z=-3.0, psi=turn))
    assert run.reached and run.time_reached_s == 3.0


def test_reward_terms_add_up() -> None:
    # r = -[(dx²+dy²+dz²) + dpsi² + 0.2 (du²+dv²+dw²) + 0.2 (dr² + p² + q²)]
    e = TaskError(1.0, 2.0, 3.0, 0.5, du=0.1, dv=0.2, dw=0.3, dr=0.4)
    s = state_at(p=0.5, q=0.6)
    expected = -(14.0 + 0.25 + 0.2 * 0.14 + 0.2 * (0.16 + 0.25 + 0.36))
    assert reward(e, s) == pytest.approx(expected, abs=1e-12)
    assert reward(TaskError(0.0, 0.0, 0.0, 0.0), state_at()) == 0.0


def test_return_does_not_depend_on_the_sampling_rate() -> None:
    # the same coast (no thrust, initial speed) summed at 100 Hz and at 25 Hz: Σ r dt agrees
    # to the rectangle rule's O(dt) error (1 %)
    ship = Airship()
    states = [ship.reset(u=0.2, r=0.05)]
    for _ in range(3000):
        states.append(ship.step(Command()))
    run = make_task("waypoint-x+3.5").start(states[0])
    returns = []
    for every in (1, 4):
        dt = 0.01 * every
        returns.append(sum(reward(run.error(s), s) * dt for s in states[1::every]))
    assert returns[0] == pytest.approx(returns[1], rel=0.01)
