"""Soft actor-critic (Haarnoja et al. 2018) from stable-baselines3, on the environments.

An optional extra (``pip install '.[baselines]'``: torch and stable-baselines3),
imported only when :func:`train_sac` runs; the studio and the test suite never
need it. SAC acts in :class:`learner.envs.NormalisedSticks`' [−1, 1]³ with
stable-baselines3's default hyper-parameters (two 256-unit layers, learning
rate 3e-4, batch 256, γ 0.99 per step, automatic entropy, 100 random steps
first), one gradient step per environment step, on one CPU thread; the actor's and
critics' Adam is torch's fused implementation (the same update in one kernel per step).

With ``demos`` the replay buffer starts with the demonstrations' steps
(:func:`learner.baselines.demos.demonstration_steps`; their actions normalised,
none terminal: a demonstration ends by a cut, not by leaving the hangar), which
SAC then samples like its own.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from learner.baselines.demos import Steps
from learner.baselines.policies import run_episode
from learner.envs.airship import AirshipEnv
from learner.envs.wrappers import NormalisedSticks

#: called at every evaluation: (training steps so far, the greedy whole-task return)
Progress = Callable[[int, float], None]


@dataclass
class SACResult:
    """The greedy whole-task return after ``steps[i]`` training steps is ``returns[i]``;
    ``wall_s`` the wall time of the run (training and evaluations)."""

    steps: list[int] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    wall_s: float = 0.0


def train_sac(
    task: Any,
    total_steps: int,
    eval_at: Sequence[int],
    seed: int = 0,
    demos: Steps | None = None,
    progress: Progress | None = None,
) -> SACResult:
    """Train SAC on ``task`` (id, spec or ``sim.Task``) for ``total_steps`` environment
    steps; after each step count of ``eval_at`` fly one greedy (deterministic) episode
    on a separate environment and record its whole-task return."""
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    wall = time.perf_counter()
    env = NormalisedSticks(AirshipEnv(task))
    evaluation = AirshipEnv(task)
    buffer = total_steps + (len(demos) if demos is not None else 0)
    model = SAC(
        "MlpPolicy",
        env,
        seed=seed,
        device="cpu",
        buffer_size=max(buffer, 1),
        policy_kwargs={"optimizer_kwargs": {"fused": True}},
        verbose=0,
    )
    if demos is not None:
        actions = NormalisedSticks.sticks_to_action(demos.action)
        assert model.replay_buffer is not None
        for i in range(len(demos)):
            model.replay_buffer.add(
                demos.obs[i : i + 1],
                demos.next_obs[i : i + 1],
                actions[i : i + 1],
                demos.reward[i : i + 1],
                np.zeros(1),
                [{}],
            )
    result = SACResult()
    marks = sorted(set(int(s) for s in eval_at if 0 < s <= total_steps))

    def greedy(obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return env.action(action)

    class Evaluate(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            if marks and self.num_timesteps >= marks[0]:
                marks.pop(0)
                ret = run_episode(evaluation, greedy, seed=seed).return_
                result.steps.append(int(self.num_timesteps))
                result.returns.append(ret)
                if progress is not None:
                    progress(int(self.num_timesteps), ret)
            return True

    model.learn(total_timesteps=total_steps, callback=Evaluate())
    result.wall_s = time.perf_counter() - wall
    return result
