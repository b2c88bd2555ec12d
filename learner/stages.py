"""The three stages of the LfD/RL framework (Sec. 3.1) and the return (Eq. 2.1).

The runners are generic over the learner (:class:`learner.QTable` or
:class:`learner.LWRQ`, anything with ``update``, ``greedy_action`` and
``random_action``) and over the environment, a callable

    env_step(action) -> (reward, next_state)

that applies one action for one learning period and reports the reward
earned and the state reached (the environment keeps its own full state; the
caller resets it and passes the first learning state ``s0``). A pilot is a
callable ``pilot(state) -> action``.

1. Pilot demonstration: :func:`demonstrate` records the pilot's transitions;
   :func:`replay` learns from recorded transitions, repeating them until the
   action-values settle (action replay, Ch. 4.2, Fig. 4.15).
2. Exploration: :func:`explore`, ε-greedy around the current policy.
3. Mission execution: :func:`mission`, greedy, learning continues.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

EnvStep = Callable[[Any], tuple[float, Any]]
Pilot = Callable[[Any], Any]


class Learner(Protocol):
    def update(self, s: Any, a: Any, r: float, s_next: Any) -> float: ...
    def greedy_action(self, state: Any) -> Any: ...
    def random_action(self, rng: np.random.Generator) -> Any: ...


@dataclass(frozen=True)
class Transition:
    """One learning step: state s_t, action a_t, reward r_{t+1}, state s_{t+1}."""

    s: Any
    a: Any
    r: float
    s_next: Any


@dataclass(frozen=True)
class Episode:
    """A run of one stage: its transitions, in order, and the undiscounted return."""

    transitions: tuple[Transition, ...]

    @property
    def rewards(self) -> NDArray[np.float64]:
        return np.array([t.r for t in self.transitions])

    @property
    def ret(self) -> float:
        """Undiscounted return (Eq. 2.1)."""
        return undiscounted_return(self.rewards)


def undiscounted_return(rewards: Sequence[float] | NDArray[np.float64]) -> float:
    """R = r_1 + r_2 + ... + r_T (Eq. 2.1)."""
    r = np.asarray(rewards, dtype=np.float64)
    if r.ndim != 1 or not np.all(np.isfinite(r)):
        raise ValueError("rewards must be a 1-D sequence of finite numbers")
    return float(r.sum())


def epsilon_greedy(learner: Learner, s: Any, epsilon: float, rng: np.random.Generator) -> Any:
    """ε-greedy (Sec. 3.1): a random action with probability ``epsilon``, else
    the greedy one; ``rng`` makes the choice repeatable."""
    if not 0.0 <= float(epsilon) <= 1.0:
        raise ValueError(f"epsilon must lie in [0, 1], got {epsilon}")
    if rng.random() < epsilon:
        return learner.random_action(rng)
    return learner.greedy_action(s)


def _run(
    env_step: EnvStep, s0: Any, n_moves: int, policy: Pilot, learner: Learner | None
) -> Episode:
    if int(n_moves) < 0:
        raise ValueError(f"n_moves must be >= 0, got {n_moves}")
    s, out = s0, []
    for _ in range(int(n_moves)):
        a = policy(s)
        r, s_next = env_step(a)
        if learner is not None:
            learner.update(s, a, r, s_next)
        out.append(Transition(s, a, float(r), s_next))
        s = s_next
    return Episode(tuple(out))


def demonstrate(env_step: EnvStep, s0: Any, n_moves: int, pilot: Pilot) -> Episode:
    """Stage 1, first part: the pilot flies and the transitions are recorded."""
    return _run(env_step, s0, n_moves, pilot, None)


@dataclass(frozen=True)
class ReplayReport:
    """Action replay: ``history`` (passes, pairs) of Q(s_t, a_t) at every
    demonstrated pair after each pass (Fig. 4.15); ``settled`` tells whether
    the last pass changed no value by more than the tolerance."""

    history: NDArray[np.float64]
    settled: bool

    @property
    def passes(self) -> int:
        return int(self.history.shape[0])


def replay(
    learner: Learner,
    demonstrations: Sequence[Sequence[Transition]],
    value_of: Callable[[Sequence[Transition]], NDArray[np.float64]],
    *,
    tol: float,
    max_passes: int = 25,
) -> ReplayReport:
    """Stage 1, second part: Q-learning on the recorded transitions, repeated
    until the action-values settle (Ch. 4.2, Fig. 4.15: 25 passes).

    Each pass updates the learner with every transition of every
    demonstration, in order; ``value_of(transitions)`` gives the learner's
    current Q at their (s, a) pairs (e.g. ``lambda ts: lwrq.predict(...)``).
    Stops when no value moved by more than ``tol`` over a pass, or after
    ``max_passes``.
    """
    if int(max_passes) < 1:
        raise ValueError(f"max_passes must be >= 1, got {max_passes}")
    if not tol >= 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    pairs = [t for demo in demonstrations for t in demo]
    if not pairs:
        raise ValueError("no demonstrated transitions to replay")
    history: list[NDArray[np.float64]] = []
    settled = False
    for _ in range(int(max_passes)):
        for t in pairs:
            learner.update(t.s, t.a, t.r, t.s_next)
        history.append(np.asarray(value_of(pairs), dtype=np.float64))
        if len(history) > 1 and np.max(np.abs(history[-1] - history[-2])) <= tol:
            settled = True
            break
    return ReplayReport(np.array(history), settled)


def explore(
    learner: Learner,
    env_step: EnvStep,
    s0: Any,
    n_moves: int,
    *,
    epsilon: float,
    rng: np.random.Generator,
) -> Episode:
    """Stage 2: ε-greedy moves around the current policy, learning each step."""
    return _run(env_step, s0, n_moves, lambda s: epsilon_greedy(learner, s, epsilon, rng), learner)


def mission(
    learner: Learner, env_step: EnvStep, s0: Any, n_moves: int, *, learn: bool = True
) -> Episode:
    """Stage 3: greedy actions; learning continues unless ``learn`` is False."""
    return _run(env_step, s0, n_moves, learner.greedy_action, learner if learn else None)
