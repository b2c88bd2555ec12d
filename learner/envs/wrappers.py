"""The other action space: normalised sticks in [−1, 1]³ (what SAC and most RL libraries
expect) onto the environments' pulse widths (µs, ``sim.rc``'s stick range)."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from sim.rc import STICK_MAX_US, STICK_MIN_US

_CENTRE = 0.5 * (STICK_MIN_US + STICK_MAX_US)
_HALF = 0.5 * (STICK_MAX_US - STICK_MIN_US)


class NormalisedSticks(gymnasium.ActionWrapper[np.ndarray, np.ndarray, np.ndarray]):
    """Actions a ∈ [−1, 1]³ → pulse widths 1500 + 500·a µs per stick (main, tilt, tail):
    −1 is the stick's low end (throttle low: no main thrust; μ_min; full left rudder),
    0 its centre, +1 its high end. :meth:`sticks_to_action` is the inverse."""

    def __init__(self, env: gymnasium.Env[Any, Any]) -> None:
        super().__init__(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)

    def action(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return _CENTRE + _HALF * a

    @staticmethod
    def sticks_to_action(sticks_us: np.ndarray) -> np.ndarray:
        """Pulse widths (µs, …, 3) → normalised actions (the inverse of :meth:`action`)."""
        return (np.asarray(sticks_us, dtype=np.float64) - _CENTRE) / _HALF
