"""Demonstrations (recorded pilot flights as arrays) cut into decision-period transitions.

Timing (Sec. 3.5.3): a decision is taken every ``decision_period_s``; the
chosen action is applied for the first ``hold_s`` of the period and the
thrusters are neutral for the rest (:class:`learner.airship.AirshipController`).
Demonstrations are cut with the same period; the demonstrated action of a
period is the pilot's mean command over its apply window, its reward the
integral of the unit's reward rate over the period (so it does not depend on
the sampling rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learner.airship.features import (
    FloatArray,
    lateral_reward,
    lateral_state,
    longitudinal_reward,
    longitudinal_state,
)


@dataclass(frozen=True)
class Demonstration:
    """One recorded pilot flight as arrays (what ``server.recording.reader`` gives).

    Attributes:
        name: where it came from (recording id).
        t: (N,) state sample times, s; ``state`` (N, 16) AirshipState rows;
            ``error`` (N, 8) TaskError rows (heading frame).
        t_cmd: (M,) command times, s; ``cmd`` (M, 3) = (T_M N, μ rad, T_T N) commanded.
        task: the task id the flight flew (the recording's ``task_id``), or None:
            demonstrations of one task from one start state are compared by their
            values (:meth:`learner.airship.AirshipLearner.train`).
    """

    name: str
    t: FloatArray
    state: FloatArray
    error: FloatArray
    t_cmd: FloatArray
    cmd: FloatArray
    task: str | None = None


@dataclass(frozen=True)
class Transitions:
    """Decision-period transitions (s_k, a_k, R_k, s_{k+1}) of one unit, in time order.

    ``R`` (dimensionless) is the integral of the unit's reward rate over the period.
    """

    s: FloatArray
    a: FloatArray
    R: FloatArray
    s_next: FloatArray

    def __len__(self) -> int:
        return int(self.s.shape[0])


def demonstration_transitions(
    demo: Demonstration, decision_period_s: float, hold_s: float
) -> tuple[Transitions, Transitions]:
    """Cut one demonstration into (longitudinal, lateral) transitions.

    Decision k starts at t_k = t_0 + k·decision_period_s. Its action is the
    pilot's mean command over the apply window [t_k, t_k + hold_s); its
    reward the integral (rectangle rule, Eq. 2.1) of the unit reward rate
    over [t_k, t_{k+1}).
    """
    t, state, error = (np.asarray(v, float) for v in (demo.t, demo.state, demo.error))
    t_cmd, cmd = np.asarray(demo.t_cmd, float), np.asarray(demo.cmd, float).reshape(-1, 3)
    if t.size < 2 or t_cmd.size == 0:
        raise ValueError(f"{demo.name}: a demonstration needs state samples and commands")
    edges = np.arange(t[0], t[-1] + 1e-9, decision_period_s)
    if edges.size < 2:
        raise ValueError(
            f"{demo.name}: the flight ({t[-1] - t[0]:.2f} s) is shorter than "
            f"one decision period ({decision_period_s} s)"
        )
    k = np.clip(np.searchsorted(t, edges - 1e-9), 0, t.size - 1)
    dt = np.diff(t, append=t[-1])
    cum_lon = np.concatenate([[0.0], np.cumsum(longitudinal_reward(state, error) * dt)])
    cum_lat = np.concatenate([[0.0], np.cumsum(lateral_reward(state, error) * dt)])
    lo = np.clip(np.searchsorted(t_cmd, edges[:-1] - 1e-9), 0, t_cmd.size - 1)
    hi = np.clip(
        np.maximum(np.searchsorted(t_cmd, edges[:-1] + hold_s - 1e-9), lo + 1), 1, t_cmd.size
    )
    cum_cmd = np.concatenate([np.zeros((1, 3)), np.cumsum(cmd, axis=0)])
    a = (cum_cmd[hi] - cum_cmd[lo]) / (hi - lo)[:, None]
    s_lon = longitudinal_state(state[k], error[k])
    s_lat = lateral_state(state[k], error[k])
    return (
        Transitions(s_lon[:-1], a[:, :2], cum_lon[k[1:]] - cum_lon[k[:-1]], s_lon[1:]),
        Transitions(s_lat[:-1], a[:, 2:], cum_lat[k[1:]] - cum_lat[k[:-1]], s_lat[1:]),
    )
