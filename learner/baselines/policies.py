"""A policy of the environments, and one whole-task episode flown with it.

A policy maps the observation and the step's ``info`` (``learner.envs``: the state
and error rows among it) to the action, stick pulse widths in µs (3,).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from learner.airship.learner import AirshipLearner
from learner.envs.airship import AirshipEnv
from sim.flight_data import AirshipState, TaskError

Policy = Callable[[np.ndarray, dict[str, Any]], np.ndarray]


@dataclass(frozen=True)
class Episode:
    """One episode: its return (the whole-task return, Σ of the step rewards), steps,
    whether it left the hangar (terminated), reached the final box, and the task."""

    return_: float
    steps: int
    terminated: bool
    reached: bool
    task: str


def run_episode(env: AirshipEnv, policy: Policy, seed: int | None = None) -> Episode:
    """Fly one episode of ``env`` (unwrapped: pulse-width actions) with ``policy``."""
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        steps += 1
        if terminated or truncated:
            return Episode(total, steps, bool(terminated), bool(info["reached"]), info["task"])


class StickPathPolicy:
    """A stick path ``sticks(t, state, error)`` (the learner's controller,
    ``sim.controller.FeedbackController``) as a policy; ``make()`` builds a fresh one
    for each episode (:meth:`reset`)."""

    def __init__(self, make: Callable[[], Any]) -> None:
        self._make = make
        self.reset()

    def reset(self) -> None:
        self._controller = self._make()

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        state = AirshipState(*(float(v) for v in info["state"]))
        error = TaskError(*(float(v) for v in info["error"]))
        return np.array(self._controller.sticks(state.t, state, error), dtype=np.float64)


class LearnerPolicy(StickPathPolicy):
    """The project's learner (:class:`AirshipLearner`) as a policy: its controller's
    greedy decision (no learning as it flies) at every step, through its stick path
    (rounded µs, as ``learner.airship.practice.fly`` flies it)."""

    def __init__(self, learner: AirshipLearner) -> None:
        self.learner = learner
        super().__init__(lambda: learner.controller(learn=False))
