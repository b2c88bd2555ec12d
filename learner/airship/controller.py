"""Flying with a learner: decisions every period, hold/apply timing, learning as it flies."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from learner.airship.features import (
    UNITS,
    FloatArray,
    lateral_reward,
    lateral_state,
    longitudinal_reward,
    longitudinal_state,
)
from learner.airship.units import AirshipUnit

if TYPE_CHECKING:
    from learner.airship.learner import AirshipLearner


class AirshipController:
    """Flies with an :class:`AirshipLearner`: decisions every period, hold/apply
    timing, and (if ``learn``) the Q-update of Eq. (3.33) after each period —
    the mission-execution stage of Ch. 6.3 ("learning continues parallel to
    the execution of the mission"; :meth:`AirshipUnit.mission_update`).

    :meth:`act` is called at every physics step with the current state and
    task error; it returns the command (T_M N, μ rad, T_T N) to apply.
    """

    def __init__(self, learner: AirshipLearner, learn: bool = True) -> None:
        self.learner = learner
        self.learn = learn
        self.decisions = 0
        self.decision_s: list[float] = []  # wall time of each decision, s (latency)
        self._t_decision: float | None = None
        self._s: tuple[FloatArray, FloatArray] | None = None
        self._a: tuple[FloatArray, FloatArray] | None = None
        self._R = np.zeros(2)
        self._last: tuple[float, FloatArray, FloatArray] | None = None

    def act(self, t: float, state: FloatArray, error: FloatArray) -> tuple[float, float, float]:
        """The command at sim time ``t`` (s) for an AirshipState row and a TaskError row."""
        p = self.learner.params
        if self._last is not None:  # integrate the unit rewards (rectangle rule, Eq. 2.1)
            t_prev, st_prev, er_prev = self._last
            dt = t - t_prev
            self._R += dt * np.array([float(longitudinal_reward(st_prev, er_prev)),
                                      float(lateral_reward(st_prev, er_prev))])
        self._last = (t, np.asarray(state, float), np.asarray(error, float))
        if self._t_decision is None or t >= self._t_decision + p.decision_period_s - 1e-9:
            wall = time.perf_counter()
            s_now = (longitudinal_state(state, error), lateral_state(state, error))
            if self.learn and self._s is not None and self._a is not None:
                for i, name in enumerate(UNITS):
                    unit = self.learner.units[name]
                    learn = unit.mission_update if isinstance(unit, AirshipUnit) else unit.update
                    learn(self._s[i], self._a[i], float(self._R[i]), s_now[i])
            self._a = self.learner.decide(state, error)
            self._s, self._R = s_now, np.zeros(2)
            self._t_decision = t
            self.decisions += 1
            self.decision_s.append(time.perf_counter() - wall)
        assert self._a is not None and self._t_decision is not None
        (T_M, mu), (T_T,) = self._a
        if t < self._t_decision + p.hold_s - 1e-9:
            return float(T_M), float(mu), float(T_T)
        return 0.0, float(mu), 0.0  # the rest of the period: thrusters neutral, tilt kept
