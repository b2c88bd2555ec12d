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
(weights ``sim.tasks.REWARD_WEIGHTS`` w_p, w_h, w_s, w_r), split by mode::

    r_lon = −[w_p (Δx² + Δz²) + w_s (Δu² + Δw²) + w_r q²]
    r_lat = −[w_h Δψ² + w_r Δr²]

so that r_lon + r_lat + r_rest = sim.reward with r_rest = −[w_p Δy² + w_s Δv²
+ w_r p²], the sway and roll terms neither unit controls.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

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

#: AirshipState field order (ARCHITECTURE.md): t x y z phi theta psi u v w p q r T_M mu T_T
STATE_FIELDS = ("t", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
                "thrust_main", "tilt", "thrust_tail")
_IDX = {name: i for i, name in enumerate(STATE_FIELDS)}
#: TaskError order (server.recording.schemas.ERROR_FIELDS): heading frame, m, rad, m/s, rad/s
ERROR_FIELDS = ("dx", "dy", "dz", "dpsi", "du", "dv", "dw", "dr")
_E = {name: i for i, name in enumerate(ERROR_FIELDS)}


def longitudinal_state(state: FloatArray, error: FloatArray) -> FloatArray:
    """(u, w, q, θ, Δx, Δz, 1 − cos Δψ) from AirshipState rows (…, 16) and TaskError
    rows (…, 8) (the module docstring's table).

    u and w are taken relative to the target box (u − u_box = −Δu, w − w_box = −Δw):
    the airship's own speeds for a waypoint, and what the pilot tracks in a
    speed command (Ch. 6.1.1), so both kinds of demonstration mean the same.
    """
    state, error = np.asarray(state, float), np.asarray(error, float)
    return np.stack([-error[..., _E["du"]], -error[..., _E["dw"]], state[..., _IDX["q"]],
                     state[..., _IDX["theta"]], error[..., _E["dx"]], error[..., _E["dz"]],
                     1.0 - np.cos(error[..., _E["dpsi"]])], axis=-1)


def lateral_state(state: FloatArray, error: FloatArray) -> FloatArray:
    """(Δψ, r) from AirshipState rows (…, 16) and TaskError rows (…, 8); r relative to
    the box (r − r_box = −Δr), as u and w in :func:`longitudinal_state`."""
    error = np.asarray(error, float)
    return np.stack([error[..., _E["dpsi"]], -error[..., _E["dr"]]], axis=-1)


def _weights() -> tuple[float, float, float, float]:
    from sim.tasks import REWARD_WEIGHTS as W

    return W["position"], W["heading"], W["speed"], W["rate"]


def longitudinal_reward(state: FloatArray, error: FloatArray) -> FloatArray:
    """r_lon (1/s) of the module docstring, per row."""
    wp, _, ws, wr = _weights()
    state, e = np.asarray(state, float), np.asarray(error, float)
    return -(wp * (e[..., _E["dx"]] ** 2 + e[..., _E["dz"]] ** 2)
             + ws * (e[..., _E["du"]] ** 2 + e[..., _E["dw"]] ** 2)
             + wr * state[..., _IDX["q"]] ** 2)


def lateral_reward(state: FloatArray, error: FloatArray) -> FloatArray:
    """r_lat (1/s) of the module docstring, per row."""
    _, wh, _, wr = _weights()
    e = np.asarray(error, float)
    return -(wh * e[..., _E["dpsi"]] ** 2 + wr * e[..., _E["dr"]] ** 2)
