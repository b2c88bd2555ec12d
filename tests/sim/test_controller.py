"""The tuned feedback controller (sim/controller.py): completes the catalogue, beats the
synthetic pilot, generalises with its family's gains, and no longer games mission-3d."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim import CATALOGUE, AirshipState, TaskError, make_task
from sim.controller import (
    DECISION_S,
    FAMILIES,
    FeedbackController,
    Gains,
    airship_vector,
    family,
    family_gains,
    fly,
    gains_table,
    hand_gains,
)
from sim.controller_kernel import GAIN_NAMES, law, one_axis, target_speed
from sim.params import AirshipParams
from sim.pilot import fly as pilot_fly
from sim.rc import STICK_MAX_US, STICK_MIN_US
from sim.tasks import leg_costs


@pytest.mark.parametrize("task_id", list(CATALOGUE))
def test_every_catalogue_task_ends_inside_the_box(task_id: str) -> None:
    flight = fly(CATALOGUE[task_id])
    assert flight.reached, f"{task_id} ({flight.family}): final error {flight.final_error}"
    assert flight.left_hangar_s is None
    assert flight.states[-1].t == pytest.approx(CATALOGUE[task_id].duration_s)


#: the issue's table (whole-task returns, seed 0): the tuned controller there, the synthetic
#: pilot here measured on the same simulator; (task, issue's tuned return)
ISSUE_TABLE = (("waypoint-x+7.0", -359.6), ("waypoint-z-1.0", -111.1), ("waypoint-psi-45", -3.5))


@pytest.mark.parametrize(("task_id", "issue_return"), ISSUE_TABLE)
def test_the_tuned_returns_of_the_issue_table(task_id: str, issue_return: float) -> None:
    flight = fly(make_task(task_id))
    assert flight.reached
    assert flight.return_ == pytest.approx(issue_return, rel=0.02)  # the issue's 2 %
    assert flight.return_ > pilot_fly(make_task(task_id), seed=0).return_


@pytest.mark.parametrize(
    "spec",
    [
        {"kind": "waypoint", "x": 5.0},
        {"kind": "waypoint", "x": -5.0},
        {"kind": "waypoint", "z": -2.0},
        {"kind": "waypoint", "z": -7.5},
        {"kind": "waypoint", "psi_deg": -30.0},
        {"kind": "waypoint", "psi_deg": 60.0},
    ],
)
def test_the_family_gains_generalise_to_undemonstrated_waypoints(spec: dict) -> None:
    task = make_task(spec)
    assert task.id not in CATALOGUE
    flight = fly(task)
    assert flight.family in ("waypoint-x", "waypoint-z", "waypoint-psi")
    assert flight.reached, f"{task.id}: {flight.final_error}"
    # better than the synthetic pilot flying the same undemonstrated task
    assert flight.return_ > pilot_fly(task, seed=0).return_


def test_mission_3d_under_the_old_reward_against_the_issue_table() -> None:
    # the issue's -297.8 for mission-3d is under the reward before the progress term:
    # the tracking return here, the mission gains tuned on it; within the issue's 2 %
    flight = fly(CATALOGUE["mission-3d"])
    assert flight.reached and flight.legs_done == 3
    assert flight.tracking_return == pytest.approx(-297.8, rel=0.02)
    # passing through its first two boxes (ahead, carry) is what brought it from -425.8
    settles = fly(CATALOGUE["mission-3d"], replace(family_gains("mission"), ahead=0.0, carry=0.0))
    assert flight.tracking_return > settles.tracking_return


#: missions neither demonstrated nor flown by the tuning (its checks are others)
UNDEMONSTRATED_MISSIONS = (
    [{"turn_deg": 45.0}, {"forward_m": 5.0}, {"climb_m": 1.0}],
    [{"forward_m": -4.0}, {"turn_deg": -60.0}, {"climb_m": -1.5}],
    [{"climb_m": 2.0}, {"turn_deg": 90.0}, {"forward_m": 10.0}],
)


@pytest.mark.parametrize("legs", UNDEMONSTRATED_MISSIONS)
def test_the_mission_gains_complete_undemonstrated_missions(legs: list) -> None:
    flight = fly(make_task({"kind": "mission", "legs": legs}))
    assert flight.family == "mission"
    assert flight.reached and flight.legs_done == 3 and flight.left_hangar_s is None


def test_mission_completes_and_never_finishing_no_longer_pays() -> None:
    # The issue: unconstrained, the search scored -24.1 on mission-3d by never finishing
    # its first leg (the staged return could be gamed). With the progress term
    # legs_to_go = sum of the later legs' costs (sim.tasks.leg_costs), a policy that never
    # enters the first box pays at least (c_2 + c_3) * T: c_2 = 7^2, c_3 = 2^2 (1/s) for
    # T = 300 s, 15 900, while the tuned controller completes all three legs.
    task = CATALOGUE["mission-3d"]
    c = leg_costs(task.spec)
    assert c[1:] == pytest.approx((49.0, 4.0))
    done = fly(task)
    assert done.reached and done.legs_done == 3

    class StopsShort(FeedbackController):
        """Turns to 15° short of the first box's heading and holds there."""

        def command(self, state: AirshipState, err: TaskError):  # type: ignore[no-untyped-def]
            short = err.dpsi - math.copysign(math.radians(15.0), err.dpsi)
            return super().command(
                state, TaskError(err.dx, err.dy, err.dz, short, err.du, err.dv, err.dw, err.dr)
            )

    gamed = fly(task, policy=StopsShort(family_gains("mission")))
    assert gamed.legs_done == 0 and not gamed.reached
    assert gamed.return_ < -sum(c[1:]) * task.duration_s
    assert gamed.return_ < done.return_
    # under the old reward (no progress term) the same policy beat completing: the
    # test above can fail, and did before the progress term
    assert gamed.tracking_return > done.tracking_return


def test_deterministic_and_decides_every_period_in_whole_microseconds() -> None:
    task = CATALOGUE["waypoint-psi-45"]
    a, b = fly(task), fly(task)
    assert a.return_ == b.return_ and a.states == b.states and a.sticks == b.sticks
    gaps = {round(t1 - t0, 9) for t0, t1 in zip(a.stick_t[:-1], a.stick_t[1:], strict=True)}
    assert gaps == {DECISION_S}
    assert len(a.sticks) == round(task.duration_s / DECISION_S)
    for us in a.sticks:
        assert all(isinstance(v, int) and STICK_MIN_US <= v <= STICK_MAX_US for v in us)


def test_families_and_the_shipped_gains() -> None:
    assert family(make_task("waypoint-x-3.5")) == "waypoint-x"
    assert family(make_task({"kind": "waypoint", "y": 2.0})) == "waypoint-x"
    assert family(make_task("waypoint-z-9.0")) == "waypoint-z"
    assert family(make_task("waypoint-psi+90")) == "waypoint-psi"
    assert family(make_task({"kind": "waypoint", "x": 3.0, "z": -4.0})) == "mission"
    assert family(CATALOGUE["mission-3d"]) == "mission"
    assert family(make_task("speed-r+0.10")) == "speed"
    table = gains_table()["families"]
    assert set(table) == set(FAMILIES)
    for name in FAMILIES:
        assert family_gains(name) == Gains.from_dict(table[name]["gains"])
        assert family_gains(name) != hand_gains()  # every family was tuned
    with pytest.raises(ValueError, match="unknown controller family"):
        family_gains("waypoint-q")
    with pytest.raises(ValueError, match="unknown gain"):
        Gains.from_dict({"k_q": 1.0})
    with pytest.raises(ValueError, match="k_x"):
        Gains(k_x=-1.0)
    # the compiled law reads the gains by position: every field once, each in its place
    g = Gains(**{name: float(i) for i, name in enumerate(GAIN_NAMES)})
    assert sorted(GAIN_NAMES) == sorted(g.as_dict())
    assert g.vector().tolist() == [float(i) for i in range(len(GAIN_NAMES))]


@pytest.mark.parametrize(("dpsi_deg", "carried"), [(12.0, True), (-5.0, True), (-12.0, False)])
def test_no_carry_on_an_axis_already_past_the_box(dpsi_deg: float, carried: bool) -> None:
    # a turn's box whose next box turns +60° further, entered by y only (0.8 m out):
    # psi is carried on towards +60° unless it is past the box by more than 0.8 of its
    # 10° (8°); with the aim point 8° ahead as well, the equilibrium would be 16° past,
    # outside the box (an undemonstrated mission once stuck there at 15.3°)
    g = replace(family_gains("mission"), carry=0.05)
    err = np.array([0.0, 0.8, 0.0, math.radians(dpsi_deg), 0.0, 0.0, 0.0, 0.0])
    step = np.array([0.0, 0.0, 0.0, math.radians(60.0)])
    C = airship_vector(AirshipParams())
    with_carry = law(g.vector(), C, 0.0, 0.0, 0.0, 0.0, err, step, 0.0)
    without = law(replace(g, carry=0.0).vector(), C, 0.0, 0.0, 0.0, 0.0, err, step, 0.0)
    assert (with_carry[2] != without[2]) == carried  # the tail thrust, N
    if carried:  # towards the next box's heading: more yaw moment to starboard
        assert with_carry[2] * math.copysign(1.0, C[3]) > without[2] * math.copysign(1.0, C[3])


_DEG = math.pi / 180.0
_MU = (-90.0 * _DEG, 135.0 * _DEG)  # AirshipParams' tilt range, rad


@pytest.mark.parametrize(
    ("F", "weights", "tilt_deg", "hold", "mu_deg", "T"),
    [
        # back and up, the vertical error outweighs: the ducts straight up, T = F_up
        ((-1.0, 0.2), (2.0, 1.0), 0.0, 1.0, 90.0, 0.2),
        # back and down: straight down
        ((-1.0, -0.2), (2.0, 1.0), 0.0, 1.0, -90.0, 0.2),
        # the forward error outweighs: the 135° end stop, T = |F_x| / |cos 135°|
        ((-1.0, 0.2), (1.0, 2.0), 0.0, 1.0, 135.0, math.sqrt(2.0)),
        # hysteresis: at the 135° stop the vertical must outweigh the forward by hold
        # before the ducts swing the 225° down (2 < 1.5 × 1.5)
        ((-1.0, -0.2), (2.0, 1.5), 135.0, 1.5, 135.0, math.sqrt(2.0)),
        ((-1.0, -0.2), (2.0, 1.5), 135.0, 1.0, -90.0, 0.2),
        ((-1.0, -0.2), (2.0, 1.5), -90.0, 1.5, -90.0, 0.2),
    ],
)
def test_one_axis_beyond_the_tilt_range(
    F: tuple[float, float],
    weights: tuple[float, float],
    tilt_deg: float,
    hold: float,
    mu_deg: float,
    T: float,
) -> None:
    mu, thrust = one_axis(*F, *weights, tilt_deg * _DEG, hold, *_MU)
    assert math.degrees(mu) == pytest.approx(mu_deg, abs=1e-9)
    assert thrust == pytest.approx(T, rel=1e-12)


def test_a_box_above_and_behind_is_climbed_towards() -> None:
    # box 1 m behind and 0.3 m above (NED: dz < 0), still: the force asked for points
    # back and up, beyond the 135° end stop. The law once served the vertical at the
    # −90° end stop (thrust down, away from the box) and an undemonstrated mission,
    # climb −1.5 m, turn +75°, forward −6 m, flew into the floor
    g = family_gains("mission")
    C = airship_vector(AirshipParams())
    err = np.array([-1.0, 0.0, -0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    for tilt in (-math.pi / 2, 0.0, math.pi / 2):  # the ducts down, forward, up
        T_M, mu, _, _ = law(g.vector(), C, 0.0, 0.0, 0.0, tilt, err, np.zeros(4), 0.0)
        assert math.sin(mu) > 0.5  # upwards (sim.airship: F_down = −T_M sin μ)
        assert (T_M > 0.0) == (abs(mu - tilt) <= math.radians(g.swing_deg))  # cut in a swing


def test_target_speed_is_the_smallest_of_the_three_laws() -> None:
    # sign(e) min(k |e|, sqrt(2 A |e|), cap) of the error led by the speed
    k, a, cap = 0.3, 0.05, 0.4
    assert target_speed(0.1, 0.0, k, a, cap, 0.0) == pytest.approx(0.03)  # proportional
    assert target_speed(-2.0, 0.0, k, a, 0.5, 0.0) == pytest.approx(-math.sqrt(0.2))  # braking
    assert target_speed(50.0, 0.0, k, a, 0.4, 0.0) == pytest.approx(0.4)  # cap
    assert target_speed(0.1, 0.25, k, a, cap, 0.4) == pytest.approx(0.0)  # led to zero


#: a z gain set that flies through the floor: the flight ends mid-block, out of the hangar
FLOOR = {"v_z": 2.0, "k_z": 5.0, "a_z": 2.0, "lead_s": 0.0, "kv_z": 0.5}


@pytest.mark.parametrize(
    ("task", "gains"),
    [
        ("mission-3d", {}),
        ("mission-3d", {"ahead": 0.08}),
        ("speed-r+0.10", {}),
        ({"kind": "waypoint", "z": -0.3}, FLOOR),
    ],
)
def test_the_compiled_flight_is_the_step_by_step_flight(task: str | dict, gains: dict) -> None:
    # fly() flies the controller in one compiled call (sim.controller_kernel.fly_kernel);
    # any other policy is asked at every 0.01 s step, as the studio does, through the
    # Python stick path (FeedbackController.sticks, command_to_sticks, FlightStepper):
    # the same flight, state for state
    t = make_task(task)
    g = replace(family_gains(family(t)), **gains)

    class EveryStep:
        """The controller behind a policy that is not a FeedbackController."""

        def __init__(self) -> None:
            self.inner = FeedbackController(g, task=t)

        @property
        def decisions(self) -> int:
            return self.inner.decisions

        def sticks(self, t: float, state: AirshipState, error: TaskError):  # type: ignore[no-untyped-def]
            return self.inner.sticks(t, state, error)

    compiled, steps = fly(t, g), fly(t, policy=EveryStep())
    assert np.array_equal(compiled.rows, steps.rows) and compiled.states == steps.states
    assert compiled.sticks == steps.sticks and compiled.stick_t == steps.stick_t
    assert compiled.legs_done == steps.legs_done and compiled.reached == steps.reached
    assert compiled.return_ == pytest.approx(steps.return_, rel=1e-12)
    assert compiled.tracking_return == pytest.approx(steps.tracking_return, rel=1e-12)
    assert compiled.time_reached_s == steps.time_reached_s
    assert compiled.left_hangar_s == steps.left_hangar_s
    assert compiled.final_error == steps.final_error
    if gains is FLOOR:  # ended out of the hangar, between two decisions
        assert compiled.left_hangar_s is not None and (compiled.rows.shape[0] - 1) % 20 != 0
