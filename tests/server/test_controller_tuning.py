"""The controller's tuning script (server/cli/controller_tuning.py): seeded, reproducible, and
it keeps the best flight it saw."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from server.cli.controller_tuning import (
    MISSION_CHECKS,
    POPSIZE,
    family_checks,
    main,
    score,
    tune,
)
from sim import CATALOGUE, make_task
from sim.controller import Gains, family, family_gains, fly, hand_gains
from tests.sim.test_controller import UNDEMONSTRATED_MISSIONS


def test_the_same_seed_gives_the_same_search(tmp_path: Path) -> None:
    out = tmp_path / "gains.json"
    out.write_text(json.dumps({"families": {}}))
    assert (
        main(
            [
                "--family",
                "waypoint-z",
                "--flights",
                str(1 + POPSIZE),
                "--seed",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    entry = json.loads(out.read_text())["families"]["waypoint-z"]
    again = tune("waypoint-z", 1 + POPSIZE, seed=3)
    assert again.gains == Gains.from_dict(entry["gains"]) and again.return_ == entry["return"]
    assert entry["flights"] == 1 + POPSIZE and entry["seed"] == 3
    # the start is the hand gains, and the search keeps the best flight it flew
    start_score, start_return, legs = score("waypoint-z-1.0", hand_gains())
    assert entry["start_return"] == start_return and legs == 1
    assert again.score >= start_score


def test_bad_requests_are_refused() -> None:
    with pytest.raises(ValueError, match="not tuned"):
        tune("waypoint-q", 20)
    with pytest.raises(ValueError, match="flights must be"):
        tune("waypoint-z", POPSIZE)


def test_the_tracking_objective_drops_the_progress_term() -> None:
    # --tracking scores a flight on the reward's error terms alone (the table)
    flight, gains = fly(CATALOGUE["mission-3d"]), family_gains("mission")
    tracked, ret, legs = score("mission-3d", gains, (), True)
    assert (tracked, ret, legs) == (flight.tracking_return, flight.tracking_return, 3)
    assert score("mission-3d", gains)[1] == flight.return_ < flight.tracking_return
    with pytest.raises(ValueError, match="sigma0"):
        tune("mission", 20, sigma0=0.0)


@pytest.mark.parametrize("spec", MISSION_CHECKS)
def test_the_shipped_mission_gains_complete_the_checks(spec: dict) -> None:
    # the last round required them (the gains file's "checks"); the last of them, backing
    # up after a descent and a turn, once ended on the floor (the ducts pushed down at
    # their end stop towards a box above)
    flight = fly(make_task(spec))
    assert flight.family == "mission" and flight.legs_done == 3
    assert flight.reached and flight.left_hangar_s is None


def test_the_checks_cost_a_leg_each_for_a_box_not_reached() -> None:
    # the family's other catalogue tasks, each required to end in its box
    psi = ("waypoint-psi+45", "waypoint-psi+90", "waypoint-psi-90")
    assert tuple(task.id for task in family_checks("waypoint-psi")) == psi
    # the catalogue's one mission is the tuned one: the mission family's checks are
    # missions of their own, none of them one the tests call undemonstrated
    missions = family_checks("mission")
    assert [task.spec for task in missions] == list(MISSION_CHECKS)
    assert all(family(task) == "mission" and task.id not in CATALOGUE for task in missions)
    undemonstrated = [
        make_task({"kind": "mission", "legs": legs}).spec for legs in UNDEMONSTRATED_MISSIONS
    ]
    assert not any(task.spec in undemonstrated for task in missions)
    no_yaw = replace(hand_gains(), v_psi=0.0)  # asks for no yaw rate: never turns
    plain, ret, legs = score("waypoint-z-1.0", no_yaw)
    checked, ret_checked, _ = score("waypoint-z-1.0", no_yaw, (make_task("waypoint-psi+90"),))
    assert legs == 1 and ret_checked == ret
    assert checked == pytest.approx(plain - 1000.0)


def test_the_unconstrained_search_completes_mission_3d() -> None:
    # the search without completion required (it once scored -24.1 by never
    # finishing the first leg): on the return with the progress term a flight that never
    # enters the first box pays at least 15 900 (test_controller), so the search's best
    # completes all three legs and beats the start, with no penalty in its score
    result = tune("mission", 33, seed=0, required=False)
    best = fly(CATALOGUE["mission-3d"], result.gains)
    assert best.legs_done == 3 and best.reached
    assert result.score == result.return_ == pytest.approx(best.return_)
    assert result.return_ > result.start_return
    assert score("mission-3d", result.gains, required=False)[0] == result.score
