"""What shapes an airship learner: each unit's parameters and the learner's timing.

Every rule on a unit's LWRQ parameters is :class:`learner.lwrq_params.LWRQParams`'s
(checked when a request is read and again, by the same code, when a unit is
built); the neighbour selector's own two are :class:`NeighbourParams`'s.
Actuator limits are the simulator's (``sim.AirshipParams``): T_M in [0, max
main thrust], μ in [μ_min, μ_max], T_T in [min, max] tail thrust.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from learner.airship.features import UNITS
from learner.lwrq import SELECTORS
from learner.lwrq_params import LWRQParams, ParamError, in_range

Limits = dict[str, tuple[float, float]]

#: the selectors of an airship unit: ``neighbour`` (:class:`learner.airship.AirshipUnit`)
#: and the LWRQ's own
UNIT_SELECTORS = ("neighbour", *SELECTORS)
#: how a learner's values are learned (:class:`AirshipLearnerParams` ``values``)
VALUE_TARGETS = ("return-to-go", "q-learning")


def actuator_limits(sim_params: Any = None) -> Limits:
    """(low, high) of T_M (N), μ (rad) and T_T (N) from ``sim.AirshipParams`` tables."""
    from sim import AirshipParams

    p = sim_params or AirshipParams()
    return {
        "T_M": (0.0, float(max(p.main_table_N))),
        "mu": (float(p.mu_min), float(p.mu_max)),
        "T_T": (float(min(p.tail_table_N)), float(max(p.tail_table_N))),
    }


@dataclass(frozen=True)
class NeighbourParams:
    """The ``neighbour`` selector's parameters (:class:`learner.airship.AirshipUnit`).

    Attributes:
        select_radius: stored entries within this state distance (Eq. 3.1)
            beyond the nearest one compete by their stored values; 0 takes
            the nearest state's action (ties: the higher value). In [0, 100].
        trust_region: half-width of the Q(s, a) search (Eq. 3.31) about the
            chosen action, as a fraction of each action's range, in [0, 0.5];
            0 stops at the chosen action.
    """

    select_radius: float = 0.0
    trust_region: float = 0.0

    def __post_init__(self) -> None:
        in_range("select_radius", float(self.select_radius), 0.0, 100.0)
        in_range("trust_region", float(self.trust_region), 0.0, 0.5)


@dataclass(frozen=True)
class UnitParams:
    """Parameters of one unit: its LWRQ's (Sec. 3.3-3.4; the meaning of each is
    :class:`learner.lwrq.LWRQ`'s) and, for the ``neighbour`` selector, :class:`NeighbourParams`.

    Attributes:
        state_weights: diagonal of M for the states (Eq. 3.2), 1/unit², one per state.
        action_weights: diagonal of M for the actions (Eq. 3.2), 1/unit², one per action.
        h, k, k_select, alpha, sparsify_distance, capacity: as in LWRQ.
        gamma: discount per decision, of the returns-to-go
            (:mod:`learner.airship.values`) and of Eq. (3.33); 0.995 per 0.2 s
            decision is a horizon of 1 / (1 - γ) = 200 decisions, 40 s.
        selector: one of :data:`UNIT_SELECTORS`: ``neighbour`` (the best stored
            neighbour action, the first step of Sec. 3.2.2), ``quadratic``
            (Sec. 3.2.1) or ``nelder-mead`` (Sec. 3.2.2).
        select_radius, trust_region: as in :class:`NeighbourParams`.
    """

    state_weights: tuple[float, ...]
    action_weights: tuple[float, ...]
    h: float = 0.3
    k: int = 20
    k_select: int = 10
    alpha: float = 0.45
    gamma: float = 0.995
    sparsify_distance: float = 0.02
    capacity: int = 50_000
    selector: str = "neighbour"
    select_radius: float = 0.0
    trust_region: float = 0.0

    def lwrq(self, name: str, limits: Limits) -> LWRQParams:
        """The LWRQ arguments of unit ``name`` (its sizes from :data:`UNITS`) within ``limits``."""
        states, actions = UNITS[name]
        return LWRQParams(
            state_dim=len(states),
            action_dim=len(actions),
            state_weights=self.state_weights,
            action_weights=self.action_weights,
            h=self.h,
            k=self.k,
            k_select=self.k_select,
            alpha=self.alpha,
            gamma=self.gamma,
            action_low=tuple(limits[a][0] for a in actions),
            action_high=tuple(limits[a][1] for a in actions),
            sparsify_distance=self.sparsify_distance,
            capacity=self.capacity,
            selector=self.selector,
        )

    def neighbour(self) -> NeighbourParams:
        return NeighbourParams(self.select_radius, self.trust_region)

    def unit_arguments(self, name: str, limits: Limits) -> dict[str, Any]:
        """The keyword arguments of the unit's class (LWRQ's, plus NeighbourParams')."""
        kwargs = self.lwrq(name, limits).as_dict()
        if self.selector == "neighbour":
            kwargs.update(asdict(self.neighbour()))
        return kwargs

    def check(self, name: str, limits: Limits | None = None) -> None:
        """ValueError ``<name>.<field> ...`` naming the first field out of its domain."""
        try:
            if self.selector not in UNIT_SELECTORS:
                raise ParamError(
                    "selector", f"selector = {self.selector!r} is not one of {UNIT_SELECTORS}"
                )
            self.lwrq(name, limits or actuator_limits())
            self.neighbour()
        except ParamError as exc:
            raise ValueError(f"{name}.{exc}") from None


def _default_longitudinal() -> UnitParams:
    # Hand-picked on the bundled demonstrations (as the dissertation picked h and k, "from
    # trial and error", Sec. 3.3.2): speeds scaled by their anticipated max 0.3 m/s (Sec. 3.1);
    # position errors, pitch rate and pitch by 1 m, 1 rad/s, 1 rad, so that a 1 m error
    # weighs as much as 0.3 m/s and the small pitch motion hardly separates states;
    # the turn state by 0.3 (1 - cos 45 deg: the -45 and -90 deg turns' starts lie 2.4 apart);
    # actions by their ranges (T_M 0.8 N, mu pi rad).
    # k 50 (Sec. 3.3.2: 20 for 6 + 2 features): up to 10 coefficients here, 5 neighbours each,
    # so that the unit's spread tolerance (AirshipUnit) drops a column for its data, not for
    # the sampling noise of a small neighbourhood (README, "Reproducing the dissertation": the
    # regression share)
    return UnitParams(
        state_weights=(1 / 0.3**2, 1 / 0.3**2, 1.0, 1.0, 1.0, 1.0, 1 / 0.3**2),
        action_weights=(1 / 0.8**2, 1 / math.pi**2),
        k=50,
    )


def _default_lateral() -> UnitParams:
    # dpsi by 0.5 rad, r by 0.2 rad/s (the fastest demonstrated turn, Fig. 6.12); T_T 0.22 N.
    # select_radius 0.01 (0.005 rad of heading, 0.002 rad/s of yaw rate): the turn's pairs
    # that close to the nearest one compete by their returns-to-go (README, "measured")
    return UnitParams(
        state_weights=(1 / 0.5**2, 1 / 0.2**2), action_weights=(1 / 0.22**2,), select_radius=0.01
    )


@dataclass(frozen=True)
class AirshipLearnerParams:
    """Everything that shapes an airship learner; ``from_dict`` validates a request body.

    Attributes:
        decision_period_s: time between two decisions (and two learning updates), s.
        hold_s: how long a decided action is applied within its period, s (≤ period).
        values: how the stored action-values are learned from the demonstrations:
            ``return-to-go`` (each transition's discounted return-to-go,
            :func:`learner.airship.values.return_to_go`) or ``q-learning``
            (the dissertation's action replay of Eq. 3.33 until the values settle).
        replay_sweeps: most passes of action replay over the demonstrations.
        replay_tol: replay stops when the largest value change of a pass is
            below this fraction of the value range ("until the values settle").
        auto: choose h and feature weights from the data
            (:func:`learner.airship.tuning.choose_weights`, ``choose_h``).
        demo_tolerance: demonstrations of one task from one start state are
            weighed by their start values V_0 (:meth:`AirshipLearner.train`): one
            whose V_0 is below the best one's by more than this fraction of the
            best |V_0| is left out of training. In (0, 100]; the default 0.03 is
            about twice the spread of the synthetic pilot's own flights over
            seeds (README, "measured").
        axis_distance: a longitudinal state farther than this (d_s, Eq. 3.1) from
            every stored state, with a surge under way, is flown surge first
            (:meth:`learner.airship.AirshipLearner.longitudinal_query`); in
            [0, 100], 0: never. The default 0.5 lies above the farthest state
            of the three demonstrated waypoints' flights and below
            mission-3d's descent start (README, "measured").
        longitudinal, lateral: the two units' :class:`UnitParams`.
    """

    decision_period_s: float = 0.2  # s; README "measured": why 0.2 s and not 0.3 or 0.1 s
    hold_s: float = 0.2
    values: str = "return-to-go"
    replay_sweeps: int = 20
    replay_tol: float = 0.01
    auto: bool = False
    demo_tolerance: float = 0.03
    axis_distance: float = 0.5
    longitudinal: UnitParams = field(default_factory=_default_longitudinal)
    lateral: UnitParams = field(default_factory=_default_lateral)

    def __post_init__(self) -> None:
        if not 0.01 <= self.decision_period_s <= 5.0:
            raise ValueError(
                f"decision_period_s = {self.decision_period_s} s is out of range 0.01-5 s"
            )
        if not 0 < self.hold_s <= self.decision_period_s + 1e-12:
            raise ValueError(f"hold_s = {self.hold_s} s must be in (0, decision_period_s]")
        if self.values not in VALUE_TARGETS:
            raise ValueError(f"values = {self.values!r} is not one of {VALUE_TARGETS}")
        if not 1 <= self.replay_sweeps <= 1000:
            raise ValueError(f"replay_sweeps = {self.replay_sweeps} is out of range 1-1000")
        if not 0 < self.replay_tol < 1:
            raise ValueError(f"replay_tol = {self.replay_tol} is out of range (0, 1)")
        if not 0 < self.demo_tolerance <= 100:
            raise ValueError(f"demo_tolerance = {self.demo_tolerance} is out of range (0, 100]")
        if not 0 <= self.axis_distance <= 100:
            raise ValueError(f"axis_distance = {self.axis_distance} is out of range [0, 100]")
        for name in UNITS:
            getattr(self, name).check(name)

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
        for unit in UNITS:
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
