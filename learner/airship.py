"""The airship learning units of Ch. 6.1 and the learner that flies with them.

Two independent LfD/RL units (Ch. 6.1: "Airship longitudinal and lateral modes
are separated"), each its own :class:`learner.lwrq.LWRQ` with its own feature
weights M (Eq. 3.2) and kernel bandwidth h (Eq. 3.32):

=============  ==========================================  ==================
unit           states s (heading frame, DESIGN.md §2)      actions a
=============  ==========================================  ==================
longitudinal   u m/s, w m/s, q rad/s, θ rad, Δx m, Δz m,    T_M N, μ rad
               turn 1 − cos Δψ (dimensionless)
lateral        Δψ rad (wrapped to (−π, π]), r rad/s        T_T N
=============  ==========================================  ==================

The longitudinal unit's seventh state, ``turn`` = 1 − cos Δψ, is ours, not
Ch. 6.1's: the pilot's surge and heave during a turn depend on how far it has
to turn (it backs the hull so that the yaw pivot, not the CB, ends in the box:
``sim.pilot``), and without it a longitudinal unit trained on ψ = −45° and
−90° copies the −90° pilot's backing on the −45° turn (ch6-demonstrated:
return −5.57 against the pilot's −5.12; with it −5.11). It is even in Δψ, as
the pivot's surge offset PIVOT·(cos Δψ − 1), and 0 when there is no turn, so
straight flights see the six states of Ch. 6.1.

Rewards (reward *rates*, 1/s; a transition's reward is their integral over
the decision period, so it does not depend on the sampling rate). They are
the project's one reward, ``sim.reward`` (quadratic in the task errors and
speeds, in the spirit of Eqs. 4.4 and 4.6, weights ``sim.tasks.REWARD_WEIGHTS``
w_p, w_h, w_s, w_r), split by mode::

    r_lon = −[w_p (Δx² + Δz²) + w_s (Δu² + Δw²) + w_r q²]
    r_lat = −[w_h Δψ² + w_r Δr²]

so that r_lon + r_lat + r_rest = sim.reward with r_rest = −[w_p Δy² + w_s Δv²
+ w_r p²], the sway and roll terms neither unit controls (a test checks it).

Timing (Sec. 3.5.3): a decision is taken every ``decision_period_s``; the
chosen action is applied for the first ``hold_s`` of the period and the
thrusters are neutral for the rest (T_M = T_T = 0, μ kept) — Sec. 3.5.3.3's
"updated every 0.3 s but applied for the first 0.1 s". Demonstrations are
cut into transitions with the same period; the demonstrated action of a
period is the pilot's mean command over its apply window.

Actuator limits are the simulator's (``sim.AirshipParams``): T_M in [0,
max main thrust], μ in [μ_min, μ_max], T_T in [min, max] tail thrust.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from learner.lwrq import LWRQ

FloatArray = NDArray[np.float64]

LONGITUDINAL_STATES = ("u", "w", "q", "theta", "dx", "dz", "turn")
LONGITUDINAL_ACTIONS = ("T_M", "mu")
LATERAL_STATES = ("dpsi", "r")
LATERAL_ACTIONS = ("T_T",)

#: AirshipState field order (ARCHITECTURE.md): t x y z phi theta psi u v w p q r T_M mu T_T
STATE_FIELDS = ("t", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
                "thrust_main", "tilt", "thrust_tail")
_IDX = {name: i for i, name in enumerate(STATE_FIELDS)}
#: TaskError order (server.recording.schemas.ERROR_FIELDS): heading frame, m, rad, m/s, rad/s
ERROR_FIELDS = ("dx", "dy", "dz", "dpsi", "du", "dv", "dw", "dr")
_E = {name: i for i, name in enumerate(ERROR_FIELDS)}

FORMAT_VERSION = 2  # 2: the longitudinal ``turn`` state


# ---- features, rewards ---------------------------------------------------------------------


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


# ---- parameters ----------------------------------------------------------------------------


@dataclass(frozen=True)
class UnitParams:
    """Parameters of one LWRQ unit (Sec. 3.3-3.4).

    Attributes:
        state_weights: diagonal of M for the states (Eq. 3.2), 1/unit².
        action_weights: diagonal of M for the actions (Eq. 3.2), 1/unit².
        h: Gaussian kernel bandwidth in units of the weighted distance (Eq. 3.32).
        k: neighbours of a local regression (Sec. 3.3.2: 20).
        k_select: neighbour actions tried by the action selection (Sec. 3.2).
        alpha: learning rate α of Eqs. (3.33)-(3.34).
        gamma: discount rate γ of Eq. (3.33), per decision.
        sparsify_distance: entries closer than this (weighted distance) are
            one entry (Sec. 3.1 online sparsification).
        capacity: the most entries the dataset keeps.
        selector: ``neighbour`` (:class:`AirshipUnit`: the best stored
            neighbour action, the first step of Sec. 3.2.2), ``quadratic``
            (Sec. 3.2.1) or ``nelder-mead`` (Sec. 3.2.2), see :class:`learner.lwrq.LWRQ`.
        select_radius: the ``neighbour`` selector weighs the stored values of
            the entries within this state distance (Eq. 3.1) beyond the
            nearest one; 0 takes the nearest state's action (ties: the higher value).
        trust_region: the ``neighbour`` selector then searches Q(s, a) (Eq. 3.31)
            on the 5^A lattice a0 + {-1, -1/2, 0, 1/2, 1} x trust_region x (each
            action's range) about the chosen action a0, within the limits, and
            takes the highest (the Q-based step of Sec. 3.2.2 kept inside a
            trust region); 0 (default) stops at a0. Fraction of the range, ≤ 0.5.
    """

    state_weights: tuple[float, ...]
    action_weights: tuple[float, ...]
    h: float = 0.3
    k: int = 20
    k_select: int = 10
    alpha: float = 0.45
    gamma: float = 0.9
    sparsify_distance: float = 0.02
    capacity: int = 50_000
    selector: str = "neighbour"
    select_radius: float = 0.0
    trust_region: float = 0.0

    def check(self, name: str, n_state: int, n_action: int) -> None:
        """ValueError naming the first absurd field."""
        if len(self.state_weights) != n_state or len(self.action_weights) != n_action:
            raise ValueError(f"{name}: need {n_state} state_weights and {n_action} "
                             f"action_weights, got {len(self.state_weights)} and "
                             f"{len(self.action_weights)}")
        for w in (*self.state_weights, *self.action_weights):
            if not (math.isfinite(w) and w > 0):
                raise ValueError(f"{name}: feature weights must be finite and > 0, got {w}")
        checks = [("h", 1e-6 <= self.h <= 1e3), ("k", 2 <= self.k <= 200),
                  ("k_select", 1 <= self.k_select <= 200), ("alpha", 0 < self.alpha <= 1),
                  ("gamma", 0 <= self.gamma < 1),
                  ("sparsify_distance", 0 <= self.sparsify_distance < 10),
                  ("select_radius", 0 <= self.select_radius <= 100),
                  ("trust_region", 0 <= self.trust_region <= 0.5),
                  ("capacity", 100 <= self.capacity <= 10_000_000)]
        checks.append(("selector", self.selector in ("neighbour", "quadratic", "nelder-mead")))
        for key, ok in checks:
            if not ok:
                raise ValueError(f"{name}.{key} = {getattr(self, key)!r} is out of range")


def _default_longitudinal() -> UnitParams:
    # Hand-picked on the bundled demonstrations (as the dissertation picked h and k, "from
    # trial and error", Sec. 3.3.2): speeds scaled by their anticipated max 0.3 m/s (Sec. 3.1);
    # position errors, pitch rate and pitch by 1 m, 1 rad/s, 1 rad, so that a 1 m error
    # weighs as much as 0.3 m/s and the small pitch motion hardly separates states;
    # the turn state by 0.3 (1 - cos 45 deg: the -45 and -90 deg turns' starts lie 2.4 apart);
    # actions by their ranges (T_M 0.8 N, mu pi rad).
    return UnitParams(state_weights=(1 / 0.3**2, 1 / 0.3**2, 1.0, 1.0, 1.0, 1.0, 1 / 0.3**2),
                      action_weights=(1 / 0.8**2, 1 / math.pi**2))


def _default_lateral() -> UnitParams:
    # dpsi by 0.5 rad, r by 0.2 rad/s (the fastest demonstrated turn, Fig. 6.12); T_T 0.22 N
    return UnitParams(state_weights=(1 / 0.5**2, 1 / 0.2**2), action_weights=(1 / 0.22**2,))


@dataclass(frozen=True)
class AirshipLearnerParams:
    """Everything that shapes an airship learner; ``from_dict`` validates a request body.

    Attributes:
        decision_period_s: time between two decisions (and two learning updates), s.
        hold_s: how long a decided action is applied within its period, s (≤ period).
        replay_sweeps: most passes of action replay over the demonstrations.
        replay_tol: replay stops when the largest value change of a pass is
            below this fraction of the value range ("until the values settle").
        auto: choose h and feature weights from the data (:func:`auto_params`).
        longitudinal, lateral: the two units' :class:`UnitParams`.
    """

    decision_period_s: float = 0.2  # s: with 0.3 s the learner's return on the demonstrated
    hold_s: float = 0.2  # x = 7 m fell just below the pilot's; 0.1 s missed mission-3d's box
    replay_sweeps: int = 20
    replay_tol: float = 0.01
    auto: bool = False
    longitudinal: UnitParams = field(default_factory=_default_longitudinal)
    lateral: UnitParams = field(default_factory=_default_lateral)

    def __post_init__(self) -> None:
        if not 0.01 <= self.decision_period_s <= 5.0:
            raise ValueError(f"decision_period_s = {self.decision_period_s} s is out of "
                             "range 0.01-5 s")
        if not 0 < self.hold_s <= self.decision_period_s + 1e-12:
            raise ValueError(f"hold_s = {self.hold_s} s must be in (0, decision_period_s]")
        if not 1 <= self.replay_sweeps <= 1000:
            raise ValueError(f"replay_sweeps = {self.replay_sweeps} is out of range 1-1000")
        if not 0 < self.replay_tol < 1:
            raise ValueError(f"replay_tol = {self.replay_tol} is out of range (0, 1)")
        self.longitudinal.check("longitudinal", len(LONGITUDINAL_STATES),
                                len(LONGITUDINAL_ACTIONS))
        self.lateral.check("lateral", len(LATERAL_STATES), len(LATERAL_ACTIONS))

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> AirshipLearnerParams:
        """Defaults overridden by ``data`` (unit fields nested); ValueError names a bad key."""
        data = dict(data or {})
        top = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - top)
        if unknown:
            raise ValueError(f"unknown learner parameter(s): {', '.join(unknown)}")
        base = cls()
        units: dict[str, UnitParams] = {}
        for unit in ("longitudinal", "lateral"):
            sub = data.pop(unit, None) or {}
            if not isinstance(sub, dict):
                raise ValueError(f"{unit} must be an object of unit parameters")
            known = {f.name for f in fields(UnitParams)}
            bad = sorted(set(sub) - known)
            if bad:
                raise ValueError(f"unknown {unit} parameter(s): {', '.join(bad)}")
            for key in ("state_weights", "action_weights"):
                if key in sub:
                    sub[key] = tuple(float(v) for v in sub[key])
            units[unit] = replace(getattr(base, unit), **sub)
        kwargs: dict[str, Any] = {**data, **units}
        try:
            return replace(base, **kwargs)
        except TypeError as exc:
            raise ValueError(f"bad learner parameters: {exc}") from None


# ---- demonstrations → transitions ----------------------------------------------------------


@dataclass(frozen=True)
class Demonstration:
    """One recorded pilot flight as arrays (what ``server.recording.reader`` gives).

    Attributes:
        name: where it came from (recording id).
        t: (N,) state sample times, s; ``state`` (N, 16) AirshipState rows;
            ``error`` (N, 8) TaskError rows (heading frame).
        t_cmd: (M,) command times, s; ``cmd`` (M, 3) = (T_M N, μ rad, T_T N) commanded.
    """

    name: str
    t: FloatArray
    state: FloatArray
    error: FloatArray
    t_cmd: FloatArray
    cmd: FloatArray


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
        raise ValueError(f"{demo.name}: the flight ({t[-1] - t[0]:.2f} s) is shorter than "
                         f"one decision period ({decision_period_s} s)")
    k = np.clip(np.searchsorted(t, edges - 1e-9), 0, t.size - 1)
    dt = np.diff(t, append=t[-1])
    cum_lon = np.concatenate([[0.0], np.cumsum(longitudinal_reward(state, error) * dt)])
    cum_lat = np.concatenate([[0.0], np.cumsum(lateral_reward(state, error) * dt)])
    lo = np.clip(np.searchsorted(t_cmd, edges[:-1] - 1e-9), 0, t_cmd.size - 1)
    hi = np.clip(np.maximum(np.searchsorted(t_cmd, edges[:-1] + hold_s - 1e-9), lo + 1),
                 1, t_cmd.size)
    cum_cmd = np.concatenate([np.zeros((1, 3)), np.cumsum(cmd, axis=0)])
    a = (cum_cmd[hi] - cum_cmd[lo]) / (hi - lo)[:, None]
    s_lon = longitudinal_state(state[k], error[k])
    s_lat = lateral_state(state[k], error[k])
    return (Transitions(s_lon[:-1], a[:, :2], cum_lon[k[1:]] - cum_lon[k[:-1]], s_lon[1:]),
            Transitions(s_lat[:-1], a[:, 2:], cum_lat[k[1:]] - cum_lat[k[:-1]], s_lat[1:]))


# ---- the units -------------------------------------------------------------------------------


def actuator_limits(sim_params: Any = None) -> dict[str, tuple[float, float]]:
    """(low, high) of T_M (N), μ (rad) and T_T (N) from ``sim.AirshipParams`` tables."""
    from sim import AirshipParams

    p = sim_params or AirshipParams()
    return {"T_M": (0.0, float(max(p.main_table_N))), "mu": (float(p.mu_min), float(p.mu_max)),
            "T_T": (float(min(p.tail_table_N)), float(max(p.tail_table_N)))}


UNITS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "longitudinal": (LONGITUDINAL_STATES, LONGITUDINAL_ACTIONS),
    "lateral": (LATERAL_STATES, LATERAL_ACTIONS),
}


#: lattice steps of the trust-region search, in units of ``trust_region`` × the action range
TRUST_STEPS = (-1.0, -0.5, 0.0, 0.5, 1.0)


class AirshipUnit(LWRQ):
    """An LWRQ whose action selection stops at the first step of Sec. 3.2.2.

    Fig. 3.5 starts its direct search from "among closest k neighbors, the
    action with the highest action-value"; this unit takes that action as the
    best one: of the ``k_select`` stored entries nearest the state (d_s, Eq.
    3.1), those within ``select_radius`` of the nearest, the demonstrated
    action whose stored action-value is highest (radius 0, the default: the
    nearest state's action, exact ties broken by value; wider radii let the
    values pick among neighbours and, measured, fly worse). The
    search beyond it (Nelder-Mead or the quadratic fits of Sec. 3.2.1) reads
    Q(s, a) off a local linear model (Eq. 3.31) fitted to pairs in which,
    along a demonstration, the action is a function of the state; its slope
    in a is then poorly identified and the optimum lands on the edge of the
    neighbours' action hull. Measured on the bundled demonstrations
    (``airship-studio reproduce``, case ``ch6-selector``: learners of the whole
    set, the three demonstrated waypoints), the quadratic selector holds
    none of them for more than 0.3 s at a stretch and its x = 7 m return is
    65 % below the pilot's (−1016.9 against −615.7); this choice holds z and ψ
    for 46-53 s and matches the pilot's x = 7 m return. The same choice gives
    max_a' Q(s', a') in the update Eq. (3.33), so learning and acting agree.

    So by default the flight is imitation: the learned values only pick among
    equally near stored actions. ``trust_region`` > 0 makes the values steer:
    Q(s, ·) of the local model is searched on a small lattice about that
    action (:meth:`_trust_region_search`) and its maximum is both the action
    and max_a' Q(s', a'). Measured with 0.05 of the range in both units: on
    ``mission-3d`` (``ch6-mission-3d``) the forward-leg climb is 0.13 m
    (default 0.24 m) but the descent drifts 1.27 m in x beyond the 0.5 m it
    starts with (default 1.36 m) and the mission ends outside the box;
    flying the ``ch6-demonstrated`` waypoints with it, x = 7 m is not
    reached (return −739.3, pilot −615.7) and ψ = −45° returns −5.82 / −5.90
    with one / two demonstrations (default −5.11 / −5.11, pilot −5.12); hence
    the default 0.
    """

    #: candidates lie within this state distance (Eq. 3.1) beyond the nearest one
    select_radius: float = 0.0
    #: half-width of the Q search about the chosen action, fraction of each action's range
    trust_region: float = 0.0

    def best_action(self, state: Any) -> tuple[NDArray[np.float64], float]:
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        if s.shape != (self.state_dim,) or not np.all(np.isfinite(s)):
            raise ValueError(f"state must be {self.state_dim} finite numbers, got {state!r}")
        if len(self) == 0:
            raise ValueError("the dataset is empty: no best action")
        zs = self.lwr.scale(np.concatenate([s, np.zeros(self.action_dim)]))[: self.state_dim]
        slots = self.lwr.state_neighbours(zs[None, :], min(self.k_select, len(self)))[0]
        d = self.lwr.scaled_at(slots)[:, : self.state_dim] - zs
        d_s = np.sqrt(np.einsum("kd,kd->k", d, d))
        slots = slots[d_s <= d_s[0] + self.select_radius]
        values = self.lwr.value_at(slots)
        best = int(np.argmax(values))
        action = self.lwr.features_at(slots[best : best + 1])[0, self.state_dim :]
        action = np.clip(action, self.action_low, self.action_high)
        if self.trust_region <= 0:
            return action, float(values[best])
        return self._trust_region_search(s, action)

    def _trust_region_search(self, s: FloatArray, a0: FloatArray
                             ) -> tuple[NDArray[np.float64], float]:
        """argmax of the LWR's Q(s, a) (Eq. 3.31) over the lattice of
        :attr:`trust_region` about ``a0`` (``a0`` itself included), within the limits."""
        span = self.action_high - self.action_low
        steps = np.stack(np.meshgrid(*[TRUST_STEPS] * self.action_dim, indexing="ij"),
                         axis=-1).reshape(-1, self.action_dim)
        cand = np.clip(a0 + steps * self.trust_region * span, self.action_low, self.action_high)
        q = self.predict(np.repeat(s[None, :], len(cand), axis=0), cand)
        best = int(np.argmax(q))
        return cand[best].copy(), float(q[best])

    def mission_update(self, s: Any, a: Any, r: float, s_next: Any) -> float:
        """The mission-stage Q-update (Ch. 6.3: "new entries on the dataset are rarely
        generated and, mostly, action-values of existing points are updated"):
        Eq. (3.33) applied to the stored pair nearest (s, a) in d_sa (Eq. 3.2) — the
        demonstrated pair the action was taken from. No entry is added: the
        learner's own pairs would otherwise be the nearest at the next decision,
        and the nearest-state choice would repeat its own action for ever."""
        x = np.concatenate([np.asarray(s, float).reshape(-1), np.asarray(a, float).reshape(-1)])
        slot = self.lwr.neighbours(self.lwr.scale(x)[None, :], 1)[0, :1]
        q_sa = float(self.lwr.value_at(slot)[0])
        q_new = q_sa + self.alpha * (float(r) + self.gamma * self.best_action(s_next)[1] - q_sa)
        self.lwr.set_values(slot, np.array([q_new]))
        return q_new


def make_unit(name: str, params: UnitParams, limits: dict[str, tuple[float, float]]) -> LWRQ:
    """An empty unit (``longitudinal`` or ``lateral``): :class:`AirshipUnit` for the
    ``neighbour`` selector, else a plain LWRQ with that selector."""
    states, actions = UNITS[name]
    cls = AirshipUnit if params.selector == "neighbour" else LWRQ
    unit = cls(len(states), len(actions), state_weights=np.array(params.state_weights),
               action_weights=np.array(params.action_weights), h=params.h, k=params.k,
               k_select=params.k_select, alpha=params.alpha, gamma=params.gamma,
               action_low=np.array([limits[a][0] for a in actions]),
               action_high=np.array([limits[a][1] for a in actions]),
               sparsify_distance=params.sparsify_distance, capacity=params.capacity,
               selector="quadratic" if params.selector == "neighbour" else params.selector)
    if isinstance(unit, AirshipUnit):
        unit.select_radius = params.select_radius
        unit.trust_region = params.trust_region
    return unit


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


def action_replay(unit: LWRQ, demos: Sequence[Transitions], sweeps: int, tol: float,
                  progress: Progress | None = None) -> list[float]:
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

    backwards = [[Transition(tr.s[i], tr.a[i], float(tr.R[i]), tr.s_next[i])
                  for i in range(len(tr) - 1, -1, -1)] for tr in demos]
    n = sum(len(d) for d in backwards)
    scale = max(max(float(np.max(np.abs(tr.R))) for tr in demos if len(tr)), 1e-9)
    scale /= 1.0 - unit.gamma

    def value_of(ts: Sequence[Transition]) -> FloatArray:
        return unit.predict(np.array([t.s for t in ts]), np.array([t.a for t in ts]))

    report = replay(_Counted(unit, n * sweeps, progress), backwards, value_of,
                    tol=tol * scale, max_passes=sweeps)
    history = np.vstack([np.zeros((1, report.history.shape[1])), report.history])
    return [float(c) for c in np.max(np.abs(np.diff(history, axis=0)), axis=1) / scale]


# ---- automatic choice of the feature weights and h (Ch. 7's open problem) --------------------

#: bandwidths tried by :func:`choose_h`, in units of the weighted distance (Eq. 3.32)
H_GRID = (0.03, 0.1, 0.3, 1.0, 3.0)
#: factors on the position-error weights tried by :func:`choose_weights`
ERROR_EMPHASIS = (0.25, 1.0, 4.0)
#: factors on one feature weight at a time in the coordinate pass of :func:`choose_weights`
COORDINATE_STEPS = (0.25, 4.0)


def action_cv_error(trs: Sequence[Transitions], state_weights: FloatArray,
                    action_weights: FloatArray) -> float:
    """Leave-one-demonstration-out error of the policy the units fly with.

    Each demonstration's actions are predicted by the action of the nearest
    state (d_s, Eq. 3.1, weights ``state_weights``) in the *other*
    demonstrations, and the squared error is weighted by ``action_weights``
    (the action part of M, Eq. 3.2): mean over all transitions.
    """
    from scipy.spatial import cKDTree

    scale = np.sqrt(np.asarray(state_weights, float))
    errors = []
    for i, held in enumerate(trs):
        rest = [t for j, t in enumerate(trs) if j != i and len(t)]
        if not rest or not len(held):
            continue
        s_rest = np.concatenate([t.s for t in rest]) * scale
        a_rest = np.concatenate([t.a for t in rest])
        _, idx = cKDTree(s_rest).query(held.s * scale)
        errors.append(((a_rest[idx] - held.a) ** 2 * action_weights).sum(axis=1))
    if not errors:
        raise ValueError("the automatic choice needs at least two demonstrations")
    return float(np.mean(np.concatenate(errors)))


def choose_weights(name: str, trs: Sequence[Transitions], base: UnitParams
                   ) -> tuple[tuple[float, ...], dict[str, float]]:
    """State weights of M from the data, by :func:`action_cv_error` (lowest wins).

    Candidates: the hand-picked ``base`` weights; 1/σ² of each state feature
    over the demonstrations (their spread), the position-error features (Δx,
    Δz or Δψ) scaled by each of :data:`ERROR_EMPHASIS`; then one coordinate
    pass from the best of those: each feature's weight times each of
    :data:`COORDINATE_STEPS` in turn, kept when it lowers the error. Returns
    the weights and each candidate's error (coordinate steps named
    ``"<start>, <feature> x<factor>"``).
    """
    s_all = np.concatenate([t.s for t in trs])
    spread = 1.0 / np.maximum(np.std(s_all, axis=0), 1e-6) ** 2
    features = UNITS[name][0]
    errors_at = [i for i, n in enumerate(features) if n in ("dx", "dz", "dpsi")]
    aw = np.asarray(base.action_weights)
    candidates: dict[str, FloatArray] = {"hand-picked": np.asarray(base.state_weights, float)}
    for f in ERROR_EMPHASIS:
        w = spread.copy()
        w[errors_at] *= f
        candidates[f"spread, errors x{f:g}"] = w
    scores = {k: action_cv_error(trs, w, aw) for k, w in candidates.items()}
    best = min(scores, key=lambda k: scores[k])
    weights, score, label = candidates[best], scores[best], best
    for i, feature in enumerate(features):
        for f in COORDINATE_STEPS:
            w = weights.copy()
            w[i] *= f
            key = f"{label}, {feature} x{f:g}"
            scores[key] = action_cv_error(trs, w, aw)
            if scores[key] < score:
                weights, score, label = w, scores[key], key
    return tuple(float(v) for v in weights), scores


def choose_h(name: str, unit: LWRQ, params: UnitParams, limits: dict[str, tuple[float, float]],
             folds: int = 5, seed: int = 0) -> tuple[float, dict[str, float]]:
    """h by ``folds``-fold cross-validated prediction error of the action values:
    the entries of a trained ``unit`` (its states, actions, values) are split
    at random (``seed``); each fold's values are predicted by an LWR (Eq.
    3.31-3.32) built on the other folds, for each h of :data:`H_GRID`.
    Returns the h of the lowest RMS error and every h's error.

    With the ``neighbour`` selector h shapes only the values (Eq. 3.32), which
    break ties between equally near stored actions and steer the trust-region
    search; the flown actions are the weights' (:func:`choose_weights`) doing."""
    rng = np.random.default_rng(seed)
    n = len(unit)
    if n < 2 * folds:
        return params.h, {}
    fold_of = rng.permutation(n) % folds
    S, A, Q = unit.states, unit.actions, unit.values
    scores: dict[str, float] = {}
    for h in H_GRID:
        sq = 0.0
        for k in range(folds):
            train, test = fold_of != k, fold_of == k
            probe = make_unit(name, replace(params, h=h, sparsify_distance=0.0,
                                            capacity=max(n, 100)), limits)
            probe.add(S[train], A[train], Q[train])
            sq += float(np.sum((probe.predict(S[test], A[test]) - Q[test]) ** 2))
        scores[f"{h:g}"] = math.sqrt(sq / n)
    best = min(scores, key=lambda k: scores[k])
    return float(best), scores


# ---- the learner -----------------------------------------------------------------------------


class AirshipLearner:
    """The longitudinal and lateral units together, with their parameters and history.

    ``info`` records what the learner was made from: recordings, dataset
    sizes, replay convergence curves, the automatic parameter choice.
    """

    def __init__(self, params: AirshipLearnerParams | None = None, sim_params: Any = None,
                 info: dict[str, Any] | None = None) -> None:
        self.params = params or AirshipLearnerParams()
        self.limits = actuator_limits(sim_params)
        self.units: dict[str, LWRQ] = {
            "longitudinal": make_unit("longitudinal", self.params.longitudinal, self.limits),
            "lateral": make_unit("lateral", self.params.lateral, self.limits),
        }
        self.info: dict[str, Any] = dict(info or {})

    @property
    def longitudinal(self) -> LWRQ:
        return self.units["longitudinal"]

    @property
    def lateral(self) -> LWRQ:
        return self.units["lateral"]

    def dataset_sizes(self) -> dict[str, int]:
        """Entries of each unit's dataset."""
        return {name: len(unit) for name, unit in self.units.items()}

    def transitions(self, demos: Sequence[Demonstration]) -> dict[str, list[Transitions]]:
        """Each unit's transitions of each demonstration, at the decision period."""
        out: dict[str, list[Transitions]] = {"longitudinal": [], "lateral": []}
        for demo in demos:
            lon, lat = demonstration_transitions(demo, self.params.decision_period_s,
                                                 self.params.hold_s)
            out["longitudinal"].append(lon)
            out["lateral"].append(lat)
        return out

    def train(self, demos: Sequence[Demonstration], progress: Progress | None = None) -> None:
        """The pilot-demonstration stage (Ch. 6.1): action replay of every
        demonstration into both units (:func:`action_replay`)."""
        if not demos:
            raise ValueError("training needs at least one demonstration")
        per_unit = self.transitions(demos)
        if self.params.auto:
            self._choose_params(per_unit, progress)
        curves: dict[str, list[float]] = {}
        # progress: the longitudinal unit costs most (2 actions, 7 states): 85 %
        share = {"longitudinal": (0.0, 0.85), "lateral": (0.85, 0.15)}
        for name, trs in per_unit.items():
            lo, width = share[name]

            def report(f: float, msg: str, lo: float = lo, width: float = width,
                       name: str = name) -> None:
                if progress is not None:
                    progress(lo + width * f, f"{name}: {msg}")

            curves[name] = action_replay(self.units[name], trs, self.params.replay_sweeps,
                                         self.params.replay_tol, report)
        self.info.setdefault("demonstrations", []).extend(d.name for d in demos)
        self.info["transitions"] = {n: int(sum(len(t) for t in trs))
                                    for n, trs in per_unit.items()}
        self.info["replay_change"] = curves
        self.info["dataset_sizes"] = self.dataset_sizes()

    def _choose_params(self, per_unit: dict[str, list[Transitions]],
                       progress: Progress | None) -> None:
        """The automatic choice (``params.auto``): each unit's state weights by
        :func:`choose_weights`, then its h by :func:`choose_h` on a one-sweep
        replay; the units are rebuilt empty with the chosen values."""
        chosen: dict[str, UnitParams] = {}
        report: dict[str, Any] = {}
        for name, trs in per_unit.items():
            base: UnitParams = getattr(self.params, name)
            weights, w_scores = choose_weights(name, trs, base)
            unit_params = replace(base, state_weights=weights)
            probe = make_unit(name, unit_params, self.limits)
            action_replay(probe, trs, 1, 1.0)
            h, h_scores = choose_h(name, probe, unit_params, self.limits)
            chosen[name] = replace(unit_params, h=h)
            report[name] = {"weights_cv": w_scores, "h_cv_rmse": h_scores,
                            "state_weights": list(weights), "h": h}
            if progress is not None:
                progress(0.0, f"{name}: chose h = {h:g}")
        self.params = replace(self.params, longitudinal=chosen["longitudinal"],
                              lateral=chosen["lateral"])
        self.units = {name: make_unit(name, getattr(self.params, name), self.limits)
                      for name in UNITS}
        self.info["auto"] = report

    def decide(self, state: FloatArray, error: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Best actions (Sec. 3.2) of both units: ((T_M, μ), (T_T,)), within the limits."""
        a_lon, _ = self.longitudinal.best_action(longitudinal_state(state, error))
        a_lat, _ = self.lateral.best_action(lateral_state(state, error))
        return a_lon, a_lat

    def controller(self, learn: bool = True) -> AirshipController:
        """A controller flying with this learner (learning as it flies if ``learn``)."""
        return AirshipController(self, learn)

    # ---- persistence -----------------------------------------------------------------------

    def save(self, folder: str | Path) -> None:
        """Write ``learner.json`` (parameters, info) and one LWRQ file per unit into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, unit in self.units.items():
            unit.save(folder / f"{name}.npz")
        meta = {"format": "airship-studio-airship-learner", "version": FORMAT_VERSION,
                "params": self.params.as_dict(), "limits": self.limits, "info": self.info}
        (folder / "learner.json").write_text(json.dumps(meta, indent=1))

    @classmethod
    def load(cls, folder: str | Path) -> AirshipLearner:
        """Read a learner written by :meth:`save`; ValueError naming what is wrong."""
        folder = Path(folder)
        try:
            meta = json.loads((folder / "learner.json").read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{folder}: not an airship learner ({exc})") from None
        if meta.get("format") != "airship-studio-airship-learner":
            raise ValueError(f"{folder}: not an airship learner (format {meta.get('format')!r})")
        if meta.get("version") != FORMAT_VERSION:
            raise ValueError(f"{folder}: learner version {meta.get('version')}, "
                             f"expected {FORMAT_VERSION}")
        learner = cls(AirshipLearnerParams.from_dict(meta["params"]), info=meta.get("info"))
        learner.limits = {k: (float(v[0]), float(v[1])) for k, v in meta["limits"].items()}
        for name in UNITS:
            unit_params: UnitParams = getattr(learner.params, name)
            cls_ = AirshipUnit if unit_params.selector == "neighbour" else LWRQ
            unit = cls_.load(folder / f"{name}.npz")
            if isinstance(unit, AirshipUnit):
                unit.select_radius = unit_params.select_radius
                unit.trust_region = unit_params.trust_region
            learner.units[name] = unit
        return learner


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
        import time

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
