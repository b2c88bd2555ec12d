"""The forward/backward UGV worlds of Sec. 3.5 and their shared pieces.

State s = (p_target − p) / δ (Eq. 3.36) in units of δ = 0.00613 m, the
displacement of the smallest moving action (Table 3.1); action = the equal
duty cycle of both tracks, 21 values −100 % … 100 % in 10 % steps; reward
r = −|s| (Eq. 3.37) of the state reached.

* :class:`DiscreteWorld` — Eq. (3.35): p_{t+1} = p_t + T(a_t), the 17 states
  −8 … 8 (±8 stand for "farther than 7δ").
* :class:`UGVWorld` — the continuous UGV of Ch. 4.1 with one of the timing
  variants of Secs. 3.5.2–3.5.3: a decision every ``period_s``, the duty held
  for ``pulse_s`` and zero for the rest of the period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.ugv import TABLE_3_1_DELTA_M, UGV, UGVParams

#: the 21 discrete actions of Sec. 3.5: duty −1.0 … 1.0 in 0.1 steps
DUTIES: NDArray[np.float64] = np.round(np.arange(-10, 11) / 10.0, 1)
#: the 17 discrete states of Sec. 3.5.1 (δ units); ±8 = farther than 7δ
S_MAX = 8
N_STATES = 2 * S_MAX + 1


def delta_s(duty: float) -> int:
    """T(a) of Eq. (3.35): the Δs (δ units) of a 0.1 s pulse, Table 3.1."""
    steps = int(round(abs(duty) * 10))
    return int(np.sign(duty)) * max(0, steps - 3)


def state_index(s: float) -> int:
    """Table row of a (continuous) state: round to δ, clip to ±8, shift to 0 … 16."""
    return int(np.clip(np.round(s), -S_MAX, S_MAX)) + S_MAX


def demo_duty(s: float, tolerance: float = 0.5) -> float:
    """The pilot's suboptimal policy of Sec. 3.5.1: 40 % towards the target.

    The printed policy (40 % for s < 0) moves away from the target under
    Eq. (3.36)'s sign; we use the one that moves towards it. ``tolerance``
    (δ units) is where the pilot sees "s = 0" on a continuous state.
    """
    if abs(s) < tolerance:
        return 0.0
    return 0.4 if s > 0 else -0.4


def reward(s_next: float) -> float:
    """Eq. (3.37): r = −|s| of the state reached (δ units)."""
    return -abs(float(s_next))


class DiscreteWorld:
    """Eq. (3.35) on the 17 states: s' = clip(s − T(a), −8, 8)."""

    name = "discrete"

    def __init__(self) -> None:
        self.s = 0.0

    def reset(self, s0: float) -> float:
        self.s = float(np.clip(np.round(s0), -S_MAX, S_MAX))
        return self.s

    def step(self, duty: float) -> float:
        self.s = float(np.clip(self.s - delta_s(duty), -S_MAX, S_MAX))
        return self.s


@dataclass
class UGVWorld:
    """The UGV of Ch. 4.1 driven straight with equal duty (Secs. 3.5.2–3.5.3).

    Variants: (period 0.3 s, pulse 0.1 s) Sec. 3.5.2 and 3.5.3.3 — the speed
    settles before each decision; (0.1, 0.1) Sec. 3.5.3.1 and (0.3, 0.3)
    Sec. 3.5.3.2 — the duty is held, the speed is a hidden state.
    """

    period_s: float = 0.3
    pulse_s: float = 0.1
    dt: float = 0.01
    params: UGVParams | None = None

    def __post_init__(self) -> None:
        if not 0 < self.pulse_s <= self.period_s:
            raise ValueError(f"pulse_s={self.pulse_s} must lie in (0, period_s={self.period_s}]")
        self.ugv = UGV(self.params, self.dt)
        self.name = f"ugv-{self.period_s:g}s-pulse-{self.pulse_s:g}s"

    @property
    def s(self) -> float:
        """Current state in δ units (target at x = 0)."""
        return -self.ugv.state.x / TABLE_3_1_DELTA_M

    @property
    def V(self) -> float:
        return self.ugv.state.V

    def reset(self, s0: float) -> float:
        self.ugv.reset(x=-float(s0) * TABLE_3_1_DELTA_M)
        return self.s

    def step(self, duty: float) -> float:
        self.ugv.hold(duty, duty, self.pulse_s)
        rest = self.period_s - self.pulse_s
        if rest > 1e-12:
            self.ugv.hold(0.0, 0.0, rest)
        return self.s


World = DiscreteWorld | UGVWorld
