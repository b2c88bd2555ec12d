"""Action replay of demonstrations into a unit (Sec. 3.1, Ch. 6.1, Fig. 4.15)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from learner.airship.features import FloatArray
from learner.airship.transitions import Transitions
from learner.lwrq import LWRQ

Progress = Callable[[float, str], None]


class _Counted:
    """A unit whose updates are counted for progress reports (stages.replay has none)."""

    def __init__(self, unit: LWRQ, total: int, progress: Progress | None) -> None:
        self.unit, self.total, self.progress, self.calls = unit, max(total, 1), progress, 0

    def update(self, s: Any, a: Any, r: float, s_next: Any) -> float:
        self.calls += 1
        if self.progress is not None and self.calls % 200 == 0:
            self.progress(min(self.calls / self.total, 1.0), f"{self.calls} updates")
        return self.unit.update(s, a, r, s_next)

    def greedy_action(self, state: Any) -> Any:
        return self.unit.greedy_action(state)

    def random_action(self, rng: np.random.Generator) -> Any:
        return self.unit.random_action(rng)


def action_replay(
    unit: LWRQ,
    demos: Sequence[Transitions],
    sweeps: int,
    tol: float,
    progress: Progress | None = None,
) -> list[float]:
    """Pilot-demonstration stage with action replay (Sec. 3.1, Ch. 6.1, Fig. 4.15),
    by :func:`learner.stages.replay`.

    Each demonstration is replayed *last transition first*, so a reward
    reaches the start of its demonstration in one sweep rather than one step
    per sweep. Sweeps stop when no demonstrated pair's value moved by more
    than ``tol`` times the value scale max|R| / (1 − γ) ("until the values
    settle"), or after ``sweeps``. Returns the largest change of each sweep
    over that scale (the convergence curve; the first sweep counts from 0).
    """
    from learner.stages import Transition, replay

    backwards = [
        [
            Transition(tr.s[i], tr.a[i], float(tr.R[i]), tr.s_next[i])
            for i in range(len(tr) - 1, -1, -1)
        ]
        for tr in demos
    ]
    n = sum(len(d) for d in backwards)
    scale = max(max(float(np.max(np.abs(tr.R))) for tr in demos if len(tr)), 1e-9)
    scale /= 1.0 - unit.gamma

    def value_of(ts: Sequence[Transition]) -> FloatArray:
        return unit.predict(np.array([t.s for t in ts]), np.array([t.a for t in ts]))

    report = replay(
        _Counted(unit, n * sweeps, progress),
        backwards,
        value_of,
        tol=tol * scale,
        max_passes=sweeps,
    )
    history = np.vstack([np.zeros((1, report.history.shape[1])), report.history])
    return [float(c) for c in np.max(np.abs(np.diff(history, axis=0)), axis=1) / scale]
