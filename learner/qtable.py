"""Tabular Q-learning for discrete states and actions (Sec. 2.1, Eq. 2.7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from learner import persistence


def _check_index(name: str, value: int, size: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer index, got {type(value).__name__}")
    if not 0 <= int(value) < size:
        raise ValueError(f"{name}={value} is outside 0..{size - 1}")
    return int(value)


def _check_rate(name: str, value: float) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value}")
    return value


class QTable:
    """Action values Q(s, a) in a table, learned by Q-learning (Eq. 2.7).

    ``q`` is the (n_states, n_actions) table, zeros at the start (Fig. 2.4(a)).
    States and actions are integer indices; the reward r is whatever unit the
    task uses (Fig. 2.4: the reward of the block entered, Sec. 3.5.1: r = -|s|).

    Parameters
    ----------
    n_states, n_actions:
        table size (Fig. 2.4: 6 x 3; Sec. 3.5.1: 17 x 21).
    alpha:
        learning rate, 0 <= alpha <= 1.
    gamma:
        discount rate, 0 <= gamma <= 1 (Eq. 2.2).
    """

    def __init__(self, n_states: int, n_actions: int, *, alpha: float, gamma: float) -> None:
        if int(n_states) < 1 or int(n_actions) < 1:
            raise ValueError(f"the table needs >= 1 state and action, got {n_states} x {n_actions}")
        self.alpha = _check_rate("alpha", alpha)
        self.gamma = _check_rate("gamma", gamma)
        self.q: NDArray[np.float64] = np.zeros((int(n_states), int(n_actions)))

    @property
    def n_states(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.q.shape[1])

    def update(self, s: int, a: int, r: float, s_next: int) -> float:
        """One Q-learning step (Eq. 2.7); returns the new Q(s, a).

        Q(s,a) <- Q(s,a) + alpha [r + gamma max_a' Q(s',a') - Q(s,a)]
        """
        s = _check_index("s", s, self.n_states)
        a = _check_index("a", a, self.n_actions)
        s_next = _check_index("s_next", s_next, self.n_states)
        if not np.isfinite(r):
            raise ValueError(f"reward must be finite, got {r}")
        target = float(r) + self.gamma * float(self.q[s_next].max())
        self.q[s, a] += self.alpha * (target - self.q[s, a])
        return float(self.q[s, a])

    def best_action(self, s: int) -> int:
        """The greedy action argmax_a Q(s, a) (lowest index on ties)."""
        s = _check_index("s", s, self.n_states)
        return int(np.argmax(self.q[s]))

    def greedy_action(self, s: int) -> int:
        """The best action (for the stage runners)."""
        return self.best_action(s)

    def random_action(self, rng: np.random.Generator) -> int:
        """A uniformly random action (ε-greedy exploration)."""
        return int(rng.integers(self.n_actions))

    def save(self, path: str | Path) -> None:
        """Write the table and its parameters to one file (:mod:`learner.persistence`)."""
        params = {
            "n_states": self.n_states,
            "n_actions": self.n_actions,
            "alpha": self.alpha,
            "gamma": self.gamma,
        }
        persistence.write(path, "qtable", params, {"q": self.q})

    @classmethod
    def load(cls, path: str | Path) -> QTable:
        """Read a table written by :meth:`save`; ValueError if the file is not one."""
        params, arrays = persistence.read(path, "qtable", ("q",))
        try:
            table = cls(**params)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: bad table parameters: {exc}") from exc
        q = arrays["q"]
        if q.shape != table.q.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"{path}: table of shape {q.shape} does not fit {table.q.shape}")
        table.q[:] = q
        return table
