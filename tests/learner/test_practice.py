"""Returns-to-go, headless flights and the practice stage (learner.airship.values, .practice)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from learner.airship import AirshipLearner
from learner.airship.practice import PracticeParams, fly, practise
from learner.airship.values import return_to_go
from sim import make_task

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"


def test_return_to_go_hand_worked() -> None:
    # γ = 0.5, R = (-1, -2, -0.5): tail = -0.5 / 0.5 = -1; G2 = -0.5 + 0.5 (-1) = -1;
    # G1 = -2 + 0.5 (-1) = -2.5; G0 = -1 + 0.5 (-2.5) = -2.25
    np.testing.assert_allclose(
        return_to_go(np.array([-1.0, -2.0, -0.5]), 0.5), [-2.25, -2.5, -1.0], rtol=0, atol=1e-15
    )


def test_return_to_go_of_a_constant_reward_is_the_geometric_series() -> None:
    # R_k = c for ever: G = c / (1 - γ) at every decision (closed form)
    g = return_to_go(np.full(50, -0.3), 0.995)
    np.testing.assert_allclose(g, -0.3 / 0.005, rtol=1e-12)


def test_return_to_go_is_scipys_recursive_filter() -> None:
    # independent reference: scipy.signal.lfilter runs y_n = x_n + γ y_(n-1) over the
    # reversed rewards from the initial state γ G_tail
    from scipy.signal import lfilter

    rng = np.random.default_rng(3)
    for size, gamma in ((1, 0.9), (37, 0.0), (600, 0.995)):
        R = rng.normal(size=size)
        ref, _ = lfilter([1.0], [1.0, -gamma], R[::-1], zi=[gamma * R[-1] / (1.0 - gamma)])
        np.testing.assert_allclose(return_to_go(R, gamma), ref[::-1], rtol=1e-13, atol=1e-13)


def test_return_to_go_refuses_gamma_one() -> None:
    with pytest.raises(ValueError, match="gamma"):
        return_to_go(np.ones(3), 1.0)


@pytest.fixture(scope="module")
def learner() -> AirshipLearner:
    from server.learning.training import load_demonstration

    demos = [
        load_demonstration(BUNDLED / f"{rid}.mcap")
        for rid in ("demo-waypoint-xp3_5", "demo-waypoint-xp7_0")
    ]
    trained = AirshipLearner()
    trained.train(demos)
    return trained


def test_a_recordings_task_id_is_its_demonstrations_task() -> None:
    # the bundled demonstration of waypoint-x+7.0 (server.cli.demos writes its task_id)
    from server.learning.training import load_demonstration

    assert load_demonstration(BUNDLED / "demo-waypoint-xp7_0.mcap").task == "waypoint-x+7.0"


#: a 20 s waypoint flight keeps the practice tests short
SHORT = replace(make_task("waypoint-x+3.5"), duration_s=20.0)


def test_flight_is_the_studios_mission_flight(learner: AirshipLearner) -> None:
    # the headless practice flight and the studio's mission path (FlightSession +
    # LearnerSource, recorded) fly the same learner to the same return
    from server.learning.missions import fly_mission

    mission = fly_mission(learner, SHORT, None, "test", learn=False)
    assert fly(learner, SHORT).return_ == pytest.approx(mission["return"], abs=1e-9)


def test_practice_curve_never_goes_down_and_the_practised_learner_flies_it(
    learner: AirshipLearner,
) -> None:
    before = fly(learner, SHORT).return_
    practised, result = practise(learner, SHORT, PracticeParams(flights=6, seed=3, offset=0.3))
    assert result.imitation_return == before
    curve = [result.imitation_return, *result.curve]
    for i, kept in enumerate(result.accepted):
        if kept:  # a kept change improved the greedy return, and beat the old one in practice
            assert curve[i + 1] > curve[i]
            assert result.practice_returns[i] > curve[i]
        else:  # otherwise the greedy learner is the one before
            assert curve[i + 1] == curve[i]
    assert fly(practised, SHORT).return_ == result.curve[-1]  # what the curve says it flies
    assert fly(learner, SHORT).return_ == before  # the learner practised from is unchanged
    assert practised.info["practice"][-1]["curve"] == result.curve
    if any(result.accepted):
        assert len(practised.longitudinal) > len(learner.longitudinal)


def test_practice_params_are_checked() -> None:
    for bad in (
        {"flights": 0},
        {"flights": 201},
        {"offset": 0.0},
        {"offset": 0.6},
        {"window_s": (3.0, 1.0)},
        {"window_s": (0.0, 1.0)},
        {"seed": -1},
    ):
        with pytest.raises(ValueError):
            PracticeParams(**bad)  # type: ignore[arg-type]


def test_a_practice_flights_pairs_supersede_the_stored_pairs_at_their_states() -> None:
    # stored: (dpsi 0.1, r 0) -> T_T 0.05 valued 0, and (0.5, 0) -> 0.02 valued 0.
    # A practice flight through (0.1, 0) and (0.2, 0) with R = (-1, -1), gamma 0.995:
    # tail -1 / 0.005 = -200, G1 = -1 + 0.995 (-200) = -200, G0 = -1 + 0.995 G1 = -200.
    # At (0.1, 0) the old pair (value 0) would win the exact tie by its value; it is
    # removed, so the learner flies the practice flight's action there again.
    learner = AirshipLearner()
    learner.add_transitions(
        "lateral", np.array([[0.1, 0.0], [0.5, 0.0]]), np.array([[0.05], [0.02]]), np.zeros(2)
    )
    learner.add_transitions(
        "lateral",
        np.array([[0.1, -0.0], [0.2, 0.0]]),
        np.array([[-0.05], [0.0]]),
        np.array([-1.0, -1.0]),
        sparsify=False,
    )
    assert len(learner.lateral) == 3
    action, value = learner.lateral.best_action(np.array([0.1, 0.0]))
    assert action[0] == -0.05 and value == pytest.approx(-200.0, rel=1e-12)
    np.testing.assert_array_equal(learner.lateral.best_action(np.array([0.5, 0.0]))[0], [0.02])
