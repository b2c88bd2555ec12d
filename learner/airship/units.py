"""The learning units: :class:`AirshipUnit` (the ``neighbour`` selector) and their construction.

A unit is built in one place, :func:`make_unit`, from its :class:`UnitParams`
and the actuator limits; :func:`load_unit` reads one back through the same
construction and refuses a file that does not match the learner's parameters.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from learner.airship.params import Limits, NeighbourParams, UnitParams
from learner.lwrq import LWRQ

FloatArray = NDArray[np.float64]

#: lattice steps of the trust-region search, in units of ``trust_region`` × the action range
TRUST_STEPS = (-1.0, -0.5, 0.0, 0.5, 1.0)
#: a unit's LWR spread tolerance is tau = sqrt(ISOTROPIC_SHARE / D) for D features: a
#: column of an isotropic neighbourhood holds 1/D of the total spread, so it is kept
#: unless sampling noise halves it
ISOTROPIC_SHARE = 0.5


def spread_tolerance(dim: int) -> float:
    """tau of :class:`learner.lwr.LWR` for a unit of ``dim`` features (states and actions):
    tau^2 = :data:`ISOTROPIC_SHARE` / D: a column is dropped when it holds less than that
    fraction of an isotropic neighbourhood's share (1/D of the total spread each)."""
    return math.sqrt(ISOTROPIC_SHARE / dim)


class AirshipUnit(LWRQ):
    """An LWRQ whose action selection stops at the first step of Sec. 3.2.2 (``neighbour``).

    Fig. 3.5 starts its direct search from "among closest k neighbors, the
    action with the highest action-value"; this unit takes that action as the
    best one: of the stored entries within ``select_radius`` (d_s, Eq. 3.1) of
    the nearest state's distance, the flown action whose stored action-value
    is highest (radius 0: the nearest state's action, every exact tie weighed,
    the oldest entry first among equal values). Entries at the same state
    differ only in their actions, so comparing their values (returns-to-go) is
    comparing actions at that state: the advantage, with the state's value
    cancelling. Why not the search beyond
    it: along a demonstration the action is a function of the state, so the
    slope in a of the local linear model (Eq. 3.31) is poorly identified and
    its optimum lands on the edge of the neighbours' action hull (README,
    "measured": case ``ch6-selector``). The same choice gives max_a' Q(s', a')
    in the update Eq. (3.33), so learning and acting agree.

    So by default the flight is imitation: the learned values only pick among
    equally near stored actions. ``trust_region`` > 0 makes the values steer:
    Q(s, ·) of the local model is searched on a small lattice about that
    action (:meth:`_trust_region_search`) and its maximum is both the action
    and max_a' Q(s', a') (README, "measured", for why the default is 0).

    How Q(s, a) is read (Fig. 3.6, :meth:`predict`, :meth:`explain`, the
    trust-region search): the demonstrations are curves through the state
    space, and a flown state lies beside them, so among a query's neighbours
    most columns carry little spread of their own once the first few are
    fitted (the action, a function of the state along a flight; the pitch,
    that hardly separates states). The LWR's spread tolerance is
    :func:`spread_tolerance` (tau^2 = 0.5 / D instead of 0.01): a column holding
    less than half an isotropic neighbourhood's share of the neighbours' spread
    is neither fitted nor tested by the hull, so the hull is the ellipse of the
    directions the neighbours span. And the visited test is an
    exact match (``visited_distance`` 0): a stored value is one flight's
    return-to-go, a query near it but not at it is read by the local model of
    its neighbours, and Q(s, .) has no step at the edge of a visited ball.
    The sparsification of added pairs keeps ``sparsify_distance``.

    Constructor: LWRQ's keywords with ``selector="neighbour"``, plus
    ``select_radius`` and ``trust_region`` (:class:`NeighbourParams`).
    """

    selectors = ("neighbour",)

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        *,
        selector: str = "neighbour",
        select_radius: float = 0.0,
        trust_region: float = 0.0,
        **lwrq: Any,
    ) -> None:
        super().__init__(state_dim, action_dim, selector=selector, **lwrq)
        self.lwr.spread_tol = spread_tolerance(self.lwr.dim)
        self.lwr.visited_distance = 0.0
        p = NeighbourParams(select_radius, trust_region)
        #: candidates lie within this state distance (Eq. 3.1) beyond the nearest one
        self.select_radius = float(p.select_radius)
        #: half-width of the Q search about the chosen action, fraction of each action's range
        self.trust_region = float(p.trust_region)

    def params(self) -> dict[str, Any]:
        """LWRQ's parameters and the two of :class:`NeighbourParams` (the file header)."""
        return {
            **super().params(),
            "select_radius": self.select_radius,
            "trust_region": self.trust_region,
        }

    def best_action(self, state: Any) -> tuple[NDArray[np.float64], float]:
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        if s.shape != (self.state_dim,) or not np.isfinite(s).all():
            raise ValueError(f"state must be {self.state_dim} finite numbers, got {state!r}")
        if len(self) == 0:
            raise ValueError("the dataset is empty: no best action")
        action, value = self.lwr.nearest_state_action(
            s, self.select_radius, self.action_low, self.action_high
        )
        if self.trust_region <= 0:
            return action, value
        return self._trust_region_search(s, action)

    def _trust_region_search(
        self, s: FloatArray, a0: FloatArray
    ) -> tuple[NDArray[np.float64], float]:
        """argmax of the LWR's Q(s, a) (Eq. 3.31) over the lattice of
        :attr:`trust_region` about ``a0`` (``a0`` itself included), within the limits."""
        span = self.action_high - self.action_low
        steps = np.stack(
            np.meshgrid(*[TRUST_STEPS] * self.action_dim, indexing="ij"), axis=-1
        ).reshape(-1, self.action_dim)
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


def unit_class(selector: str) -> type[LWRQ]:
    """The class implementing ``selector``: AirshipUnit for ``neighbour``, else LWRQ."""
    return AirshipUnit if selector in AirshipUnit.selectors else LWRQ


def make_unit(name: str, params: UnitParams, limits: Limits) -> LWRQ:
    """An empty unit (``longitudinal`` or ``lateral``) of the class of ``params.selector``."""
    return unit_class(params.selector)(**params.unit_arguments(name, limits))


def load_unit(path: Any, name: str, params: UnitParams, limits: Limits, version: int) -> LWRQ:
    """The unit of a learner file written at format ``version``; ValueError when its
    parameters are not those of ``params`` and ``limits``.

    Version 2 wrote a ``neighbour`` unit as a plain LWRQ file (selector
    ``quadratic``, no NeighbourParams): its dataset is read into a unit built
    by :func:`make_unit`.
    """
    unit = make_unit(name, params, limits)
    legacy = version < 3 and isinstance(unit, AirshipUnit)
    stored = LWRQ.load(path) if legacy else type(unit).load(path)
    expected = unit.params()
    if legacy:
        expected = {**LWRQ.params(unit), "selector": "quadratic"}
    if stored.params() != expected:
        raise ValueError(
            f"{path}: the unit's parameters are not the learner's ({stored.params()} != {expected})"
        )
    if not legacy:
        return stored
    unit.lwr.append(stored.lwr.features, stored.lwr.labels)
    return unit
