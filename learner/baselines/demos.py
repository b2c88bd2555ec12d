"""Demonstrations as environment steps: (observation, action µs, reward, next observation).

Cut at the decision period as the learner cuts them
(``learner.airship.demonstration_transitions``: the same edges, the pilot's mean
command over each period as its action); the action is that command's pulse
widths (``sim.command_to_sticks``), the reward the integral of ``sim.reward``
over the period (Eq. 2.1), every term of it: what the environment's step
returns for the same flight.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from learner.airship.transitions import Demonstration, demonstration_transitions
from learner.envs.airship import DECISION_PERIOD_S
from sim import AirshipParams, Command, command_to_sticks
from sim.flight_data import reward_rate


@dataclass(frozen=True)
class Steps:
    """Environment steps of demonstrations: ``obs`` (K, 9), ``action`` (K, 3) µs,
    ``reward`` (K,), ``next_obs`` (K, 9)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray

    def __len__(self) -> int:
        return int(self.obs.shape[0])


def demonstration_steps(
    demos: Sequence[Demonstration],
    decision_period_s: float = DECISION_PERIOD_S,
    params: AirshipParams | None = None,
) -> Steps:
    """Every demonstration's decision periods as environment steps (module docstring)."""
    p = params if params is not None else AirshipParams()
    parts: list[tuple[np.ndarray, ...]] = []
    for demo in demos:
        lon, lat = demonstration_transitions(demo, decision_period_s, decision_period_s)
        t = np.asarray(demo.t, float)
        edges = np.arange(t[0], t[-1] + 1e-9, decision_period_s)
        k = np.clip(np.searchsorted(t, edges - 1e-9), 0, t.size - 1)
        dt = np.diff(t, append=t[-1])
        cum = np.concatenate([[0.0], np.cumsum(reward_rate(demo.state, demo.error) * dt)])
        reward = cum[k[1:]] - cum[k[:-1]]
        cmd = np.hstack([lon.a, lat.a])
        sticks = np.array([command_to_sticks(Command(*map(float, c)), p) for c in cmd])
        parts.append(
            (np.hstack([lon.s, lat.s]), sticks, reward, np.hstack([lon.s_next, lat.s_next]))
        )
    obs, action, reward, next_obs = (np.concatenate(v) for v in zip(*parts, strict=True))
    return Steps(obs, action, reward, next_obs)
