"""The two units' states and reward rates (Ch. 6.1), from AirshipState and TaskError rows.

=============  ==========================================  ==================
unit           states s (heading frame, DESIGN.md §2)      actions a
=============  ==========================================  ==================
longitudinal   u m/s, w m/s, q rad/s, θ rad, Δx m, Δz m,    T_M N, μ rad
               turn 1 − cos Δψ (dimensionless)
lateral        Δψ rad (wrapped to (−π, π]), r rad/s        T_T N
=============  ==========================================  ==================

The longitudinal unit's seventh state, ``turn`` = 1 − cos Δψ, is ours, not
Ch. 6.1's: the pilot's surge and heave during a turn depend on how far it has
to turn (it backs the hull so that the yaw pivot, not the CB, ends in the
box: ``sim.pilot``), so without it a unit trained on two turns copies one
turn's backing on the other (README, "measured"). It is even in Δψ, as the
pivot's surge offset PIVOT·(cos Δψ − 1), and 0 when there is no turn, so
straight flights see the six states of Ch. 6.1.

Rewards are reward *rates* (1/s): the project's one reward, ``sim.reward``
(weights ``sim.flight_data.REWARD_WEIGHTS`` w_p, w_h, w_s, w_r), split by
mode into its named terms (:data:`LONGITUDINAL_TERMS`, :data:`LATERAL_TERMS`)::

    r_lon = −[w_p (Δx² + Δz²) + w_s (Δu² + Δw²) + w_r q²]
    r_lat = −[w_h Δψ² + w_r Δr²]

so that r_lon + r_lat + r_rest = sim.reward with r_rest = −[w_p Δy² + w_s Δv²
+ w_r p²], the sway and roll terms neither unit controls.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sim.flight_data import ERROR_COLUMNS, REWARD_WEIGHTS, STATE_COLUMNS, reward_rate

FloatArray = NDArray[np.float64]

LONGITUDINAL_STATES = ("u", "w", "q", "theta", "dx", "dz", "turn")
LONGITUDINAL_ACTIONS = ("T_M", "mu")
LATERAL_STATES = ("dpsi", "r")
LATERAL_ACTIONS = ("T_T",)

#: each unit's (state names, action names)
UNITS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "longitudinal": (LONGITUDINAL_STATES, LONGITUDINAL_ACTIONS),
    "lateral": (LATERAL_STATES, LATERAL_ACTIONS),
}

#: the reward terms (:data:`sim.flight_data.REWARD_TERMS`) each unit's reward sums; the rest,
#: dy, dv and p (sway and roll), neither unit controls
LONGITUDINAL_TERMS = ("dx", "dz", "du", "dw", "q")
LATERAL_TERMS = ("dpsi", "dr")

_S, _E = STATE_COLUMNS, ERROR_COLUMNS
#: the columns the states read: of a TaskError row du, dw, dx, dz, dpsi, dr; of an
#: AirshipState row q, theta
_DU, _DW, _DX, _DZ, _DPSI, _DR = (_E.index[k] for k in ("du", "dw", "dx", "dz", "dpsi", "dr"))
_Q, _THETA = _S.index["q"], _S.index["theta"]


def longitudinal_state(state: FloatArray, error: FloatArray) -> FloatArray:
    """(u, w, q, θ, Δx, Δz, 1 − cos Δψ) from AirshipState rows (…, 16) and TaskError
    rows (…, 8) (the module docstring's table).

    u and w are taken relative to the target box (u − u_box = −Δu, w − w_box = −Δw):
    the airship's own speeds for a waypoint, and what the pilot tracks in a
    speed command (Ch. 6.1.1), so both kinds of demonstration mean the same.
    """
    state, error = np.asarray(state, float), np.asarray(error, float)
    if state.ndim == 1 and error.ndim == 1:  # one step (a decision): no stack of 0-d arrays
        e = error
        return np.array(
            [-e[_DU], -e[_DW], state[_Q], state[_THETA], e[_DX], e[_DZ], 1.0 - np.cos(e[_DPSI])]
        )
    return np.stack(
        [
            -_E(error, "du"),
            -_E(error, "dw"),
            _S(state, "q"),
            _S(state, "theta"),
            _E(error, "dx"),
            _E(error, "dz"),
            1.0 - np.cos(_E(error, "dpsi")),
        ],
        axis=-1,
    )


def lateral_state(state: FloatArray, error: FloatArray) -> FloatArray:
    """(Δψ, r) from AirshipState rows (…, 16) and TaskError rows (…, 8); r relative to
    the box (r − r_box = −Δr), as u and w in :func:`longitudinal_state`."""
    error = np.asarray(error, float)
    if error.ndim == 1:  # one step (a decision)
        return np.array([error[_DPSI], -error[_DR]])
    return np.stack([_E(error, "dpsi"), -_E(error, "dr")], axis=-1)


def longitudinal_reward(state: FloatArray, error: FloatArray) -> FloatArray:
    """r_lon (1/s) of the module docstring, per row: the :data:`LONGITUDINAL_TERMS`."""
    return np.asarray(reward_rate(state, error, LONGITUDINAL_TERMS), dtype=float)


def lateral_reward(state: FloatArray, error: FloatArray) -> FloatArray:
    """r_lat (1/s) of the module docstring, per row: the :data:`LATERAL_TERMS`."""
    return np.asarray(reward_rate(state, error, LATERAL_TERMS), dtype=float)


def unit_rewards(state: FloatArray, error: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(r_lon, r_lat) (1/s) of AirshipState rows (k, 16) and TaskError rows (k, 8) at once:
    :func:`longitudinal_reward` and :func:`lateral_reward` by the same operations in the
    same order (``sim.flight_data.reward_rate``'s: each weight's squares summed, the
    weights' parts in ``REWARD_WEIGHTS`` order), so equal bit for bit, with the squares
    taken in one call."""
    w = REWARD_WEIGHTS
    sq = np.asarray(error, float)[:, [_DX, _DZ, _DU, _DW, _DPSI, _DR]] ** 2
    q2 = np.asarray(state, float)[:, _Q] ** 2
    lon = w["position"] * (sq[:, 0] + sq[:, 1]) + w["speed"] * (sq[:, 2] + sq[:, 3])
    lat = w["heading"] * sq[:, 4] + w["rate"] * sq[:, 5]
    return -(lon + w["rate"] * q2), -lat
