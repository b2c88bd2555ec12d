"""The Gymnasium environments (learner.envs) and the baselines' policies (learner.baselines)."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import learner.envs
from learner.airship import AirshipLearner
from learner.airship.practice import fly, fly_sticks
from learner.baselines import BehaviourCloning, LearnerPolicy, demonstration_steps, run_episode
from learner.envs import AirshipEnv, NormalisedSticks, WaypointEnv, observation
from sim import make_task
from sim.flight_data import REWARD_TERMS

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
#: a 20 s flight keeps the episode tests short
SHORT_Z = replace(make_task("waypoint-z-1.0"), duration_s=20.0)


def _sticks(seed: int, n: int) -> np.ndarray:
    """A seeded random stick sequence (µs), each stick across its whole range."""
    return np.random.default_rng(seed).uniform(1000.0, 2000.0, (n, 3))


def _replayed(actions: np.ndarray, period_s: float = 0.2):
    """A stick source for ``fly_sticks`` that holds ``actions[k]`` over [k·period, …)."""

    def sticks(t: float, state, error) -> tuple[float, float, float]:
        k = min(int(t / period_s + 1e-9), len(actions) - 1)
        return tuple(actions[k])

    return sticks


@pytest.mark.parametrize("env_id", list(learner.envs.ENV_IDS))
def test_check_env_passes_on_every_registered_id(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice on µs actions, not errors
        check_env(env.unwrapped)
    check_env(NormalisedSticks(AirshipEnv("waypoint-psi-45")).unwrapped)


def test_the_spaces_are_the_documented_ones() -> None:
    env = gymnasium.make("AirshipStudio/Task-v0", task="waypoint-z-1.0")
    assert env.observation_space.shape == (9,)
    np.testing.assert_array_equal(env.action_space.low, [1000, 1000, 1000])
    np.testing.assert_array_equal(env.action_space.high, [2000, 2000, 2000])
    obs, info = env.reset(seed=0)
    # at the start pose, at rest: dz = -1 - (-5) = 4 m of climb is the only error
    np.testing.assert_allclose(obs, [0, 0, 0, obs[3], 0, 4.0, 0, 0, 0], atol=1e-12)
    assert info["task"] == "waypoint-z-1.0"


def test_the_same_seed_gives_the_same_episode() -> None:
    def episode(seed: int) -> tuple[dict, list[np.ndarray], list[float]]:
        env = WaypointEnv()
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        seen, rewards = [obs], []
        for _ in range(40):
            obs, reward, *_ = env.step(env.action_space.sample())
            seen.append(obs)
            rewards.append(reward)
        return info["spec"], seen, rewards

    spec, seen, rewards = episode(7)
    spec2, seen2, rewards2 = episode(7)
    assert spec == spec2 and rewards == rewards2  # bit for bit
    for a, b in zip(seen, seen2, strict=True):
        np.testing.assert_array_equal(a, b)
    assert episode(8)[0] != spec


def test_waypoints_are_drawn_from_the_documented_range() -> None:
    env = WaypointEnv()
    specs = [env.reset(seed=s)[1]["spec"] for s in range(40)]
    for key, (lo, hi) in learner.envs.WAYPOINT_RANGE.items():
        values = np.array([spec[key] for spec in specs])
        assert np.all((values >= lo) & (values <= hi))
        assert values.max() - values.min() > 0.5 * (hi - lo)  # spread over the range
    with pytest.raises(ValueError, match="waypoint range"):
        WaypointEnv(ranges={"y": (0.0, 1.0)})


def test_an_episode_return_is_the_flight_path_return() -> None:
    # one seeded stick sequence through the env and through fly_sticks (the headless
    # flight of practice and missions, which asks for sticks every 0.01 s step); each
    # observation is the learner's states of the step's last rows (learner.envs.observation)
    actions = _sticks(0, 100)
    env = AirshipEnv(SHORT_Z)
    env.reset(seed=0)
    total, n = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(actions[n])
        np.testing.assert_array_equal(obs, observation(info["state"], info["error"]))
        total += reward
        n += 1
        if terminated or truncated:
            break
    assert n == 100 and truncated and not terminated
    reference, run, _ = fly_sticks(SHORT_Z, _replayed(actions))
    assert total == pytest.approx(reference, rel=0, abs=1e-9)
    assert reference < -10.0  # a real flight, not an empty sum


def test_leaving_the_hangar_terminates() -> None:
    # full throttle with the ducts tilted fully down drives the blimp into the floor
    # (z = 0, 5 m below the start): terminated, not truncated, and the return ends there
    dive = np.tile([2000.0, 1000.0, 1500.0], (600, 1))
    env = AirshipEnv("waypoint-z-1.0")
    env.reset(seed=0)
    total = 0.0
    for k in range(600):
        _, reward, terminated, truncated, info = env.step(dive[k])
        total += reward
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["left_hangar_s"] is not None and info["left_hangar_s"] < 120.0
    assert info["state"][3] > 0.0  # z below the floor
    reference, run, _ = fly_sticks(make_task("waypoint-z-1.0"), _replayed(dive))
    assert run.left_hangar_s == pytest.approx(info["left_hangar_s"], abs=1e-9)
    assert total == pytest.approx(reference, rel=0, abs=1e-9)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(dive[0])


def test_info_carries_the_reward_terms_that_add_up_to_the_reward() -> None:
    env = AirshipEnv(replace(make_task("mission-3d"), duration_s=2.0))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([1600.0, 1500.0, 1700.0]))
    terms = info["reward_terms"]
    assert set(terms) == {*REWARD_TERMS, "legs_to_go"}
    assert all(v <= 0.0 for v in terms.values())
    assert sum(terms.values()) == pytest.approx(reward, rel=1e-12)
    # mission-3d's first leg is the turn: the later legs' costs, 7² + 2² (1/s), for 0.2 s
    assert terms["legs_to_go"] == pytest.approx(-(49.0 + 4.0) * 0.2, rel=1e-12)
    # the turn of −30° is the heading error: ∫ dψ² dt over the first 0.2 s ≈ (π/6)² 0.2
    assert terms["dpsi"] == pytest.approx(-((np.pi / 6) ** 2) * 0.2, rel=0.01)
    assert info["state"].shape == (16,) and info["error"].shape == (8,)


def test_bad_input_is_refused_clearly() -> None:
    env = AirshipEnv("waypoint-x+7.0")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([1500.0, 1500.0, 1500.0]))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 1500.0, 1500.0]))
    with pytest.raises(ValueError, match="3 finite"):
        env.step(np.array([1500.0, 1500.0]))
    with pytest.raises(ValueError, match="multiple of dt"):
        AirshipEnv("waypoint-x+7.0", decision_period_s=0.015)
    with pytest.raises(ValueError, match="unknown task id"):
        AirshipEnv("waypoint-nowhere")
    with pytest.raises(ValueError, match="render_mode"):
        AirshipEnv("waypoint-x+7.0", render_mode="human")


def test_normalised_sticks_span_the_stick_range() -> None:
    env = NormalisedSticks(AirshipEnv("waypoint-x+7.0"))
    np.testing.assert_array_equal(env.action(np.array([-1.0, 0.0, 1.0])), [1000, 1500, 2000])
    np.testing.assert_array_equal(env.action(np.array([-3.0, 0.5, 9.0])), [1000, 1750, 2000])
    sticks = np.array([1234.0, 1500.0, 1999.0])
    np.testing.assert_allclose(
        env.action(NormalisedSticks.sticks_to_action(sticks)), sticks, rtol=0, atol=1e-12
    )


def test_rgb_array_shows_the_box_and_the_airship() -> None:
    env = AirshipEnv("waypoint-x+7.0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([1500.0, 1500.0, 1500.0]))
    img = env.render()
    assert img is not None and img.shape == (160, 320, 3) and img.dtype == np.uint8
    red = np.all(img == (220, 40, 40), axis=-1)
    blue = np.all(img == (20, 60, 200), axis=-1)
    # the box at x = 7 m: 7 m north of the centre = 160/30·7 ≈ 37 px above it (top view)
    rows = np.nonzero(red[:, :160])[0]
    assert abs(0.5 * (rows.min() + rows.max()) - (80 - 7 * 160 / 30)) <= 2
    assert blue[:, :160].any() and blue[:, 160:].any()
    assert AirshipEnv("waypoint-x+7.0").render() is None


@pytest.fixture(scope="module")
def trained() -> tuple[AirshipLearner, list]:
    from server.learning.training import load_demonstration

    demos = [
        load_demonstration(BUNDLED / f"{rid}.mcap")
        for rid in ("demo-waypoint-z-1_0", "demo-waypoint-psi-45")
    ]
    learner = AirshipLearner()
    learner.train(demos)
    return learner, demos


def test_the_learner_as_a_policy_flies_its_own_flight(trained) -> None:
    # the learner through the env at 0.2 s steps and through practice.fly (its
    # controller asked every 0.01 s): the same decisions, the same return
    learner, _ = trained
    task = replace(make_task("mission-3d"), duration_s=30.0)
    episode = run_episode(AirshipEnv(task), LearnerPolicy(learner), seed=0)
    flight = fly(learner, task)
    assert episode.return_ == pytest.approx(flight.return_, rel=0, abs=1e-9)
    assert episode.steps == 150


def test_behaviour_cloning_repeats_a_demonstrated_decision(trained) -> None:
    _, demos = trained
    steps = demonstration_steps(demos)
    assert steps.obs.shape[1] == 9 and steps.action.shape[1] == 3
    assert np.all((steps.action >= 1000.0) & (steps.action <= 2000.0))
    # k = 1 at a demonstrated observation answers that decision's sticks
    bc = BehaviourCloning(steps, k=1)
    np.testing.assert_allclose(bc(steps.obs[17]), steps.action[17], rtol=0, atol=1e-9)
    assert np.all(steps.reward <= 0.0)
    with pytest.raises(ValueError, match="k = 0"):
        BehaviourCloning(steps, k=0)
