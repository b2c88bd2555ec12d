"""Behaviour cloning: k-nearest-neighbour regression from observations to the pilot's sticks.

The policy answers an observation (``learner.envs``) with the mean pulse widths
of the ``k`` demonstrated decisions nearest to it, each observation component
scaled by its spread in the demonstrations (so metres and rad/s weigh alike),
found with scipy's ``cKDTree`` (a maintained k-d tree; scipy is already a
dependency, and a mean of k neighbours needs nothing more).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from learner.baselines.demos import Steps


class BehaviourCloning:
    """k-NN behaviour cloning (module docstring) from demonstration ``steps``."""

    def __init__(self, steps: Steps, k: int = 5) -> None:
        if not 1 <= k <= len(steps):
            raise ValueError(f"k = {k} must be within 1..{len(steps)} (the demonstrated steps)")
        self.k = k
        spread = steps.obs.std(axis=0)
        self.scale = np.where(spread > 1e-12, spread, 1.0)
        self.tree = cKDTree(steps.obs / self.scale)
        self.actions = steps.action

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        _, idx = self.tree.query(np.asarray(obs, float) / self.scale, k=self.k)
        return np.asarray(self.actions[np.atleast_1d(idx)].mean(axis=0), dtype=np.float64)
