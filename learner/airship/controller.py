"""Flying with a learner: decisions every period, hold/apply timing, the sticks, the log.

The learner acts through the pilot's stick path (Ch. 5.3.2): its command
(T_M N, μ rad, T_T N) becomes RC pulse widths with the inverse tables of
``sim.command_to_sticks``, rounded to whole µs as an RC frame carries them, and
those become the applied command with the tables of ``sim.sticks_to_command``
(their compiled form, ``sim.thrusters.to_sticks`` and ``command_from_us``). The
studio's live flight, missions and practice flights all fly through
:meth:`AirshipController.sticks`, so the same learner flies the same flight everywhere.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from operator import attrgetter
from typing import TYPE_CHECKING, Any

import numpy as np

from learner.airship.features import (
    UNITS,
    FloatArray,
    lateral_state,
    longitudinal_state,
    unit_rewards,
)
from learner.airship.units import AirshipUnit
from sim.flight_data import ERROR_FIELDS, STATE_FIELDS

if TYPE_CHECKING:
    from learner.airship.learner import AirshipLearner

Sticks = tuple[int, int, int]
#: steps of a decision period as the controller keeps them: times (k,) s, ``sim.AirshipState``
#: rows (k, 16) and ``sim.TaskError`` rows (k, 8); arrays, or lists that steps asked one at a
#: time (:meth:`AirshipController.sticks`) are appended to
Block = tuple[Any, Any, Any]


_state_fields = attrgetter(*STATE_FIELDS)
_error_fields = attrgetter(*ERROR_FIELDS)


def state_row(state: Any) -> FloatArray:
    """An ``sim.AirshipState`` as its (16,) row (field order of ``STATE_FIELDS``)."""
    return np.array(_state_fields(state), dtype=np.float64)


def error_row(error: Any) -> FloatArray:
    """A ``sim.TaskError`` as its (8,) row (field order of ``ERROR_FIELDS``)."""
    return np.array(_error_fields(error), dtype=np.float64)


@dataclass(frozen=True)
class Exploration:
    """A held exploratory offset: from ``start_s`` to ``end_s`` (s of flight time) every
    decision's action is the greedy one plus ``offsets[unit]`` (action units, one per
    action of the unit), clipped to the actuator limits."""

    start_s: float
    end_s: float
    offsets: dict[str, tuple[float, ...]]

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.end_s

    def mirrored(self) -> Exploration:
        """The same window with the opposite offsets."""
        flipped = {name: tuple(-v for v in offset) for name, offset in self.offsets.items()}
        return Exploration(self.start_s, self.end_s, flipped)


@dataclass
class FlightLog:
    """Per unit, the flown decisions: states (K, S), applied actions (K, A) and the
    rewards R (K,) of their periods (the integral of the unit reward rate, Eq. 2.1)."""

    s: dict[str, list[FloatArray]] = field(default_factory=lambda: {n: [] for n in UNITS})
    a: dict[str, list[FloatArray]] = field(default_factory=lambda: {n: [] for n in UNITS})
    R: dict[str, list[float]] = field(default_factory=lambda: {n: [] for n in UNITS})

    def arrays(self, unit: str) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(s, a, R) of ``unit`` over the decisions whose period has ended."""
        k = len(self.R[unit])
        width_s, width_a = len(UNITS[unit][0]), len(UNITS[unit][1])
        s = np.array(self.s[unit][:k]).reshape(k, width_s)
        a = np.array(self.a[unit][:k]).reshape(k, width_a)
        return s, a, np.array(self.R[unit], dtype=np.float64)


class AirshipController:
    """Flies with an :class:`AirshipLearner`: decisions every period, hold/apply
    timing, and (if ``learn``) the Q-update of Eq. (3.33) after each period —
    the mission-execution stage of Ch. 6.3 ("learning continues parallel to
    the execution of the mission"; :meth:`AirshipUnit.mission_update`).

    :meth:`sticks` is called at every physics step with the current state and
    task error; it returns the (main, tilt, tail) pulse widths to apply. Or, a
    block at a time: :meth:`sticks` at the block's first step, :meth:`held_steps`
    says for how many steps those sticks hold, and :meth:`add_rows` takes the
    block's later steps (what :meth:`sticks` would have been called with).
    ``exploration`` adds a held offset to the greedy actions (practice flights).
    ``log`` holds every decision's state, applied action and period reward.
    """

    def __init__(
        self,
        learner: AirshipLearner,
        learn: bool = True,
        exploration: Exploration | None = None,
        sim_params: Any = None,
    ) -> None:
        from sim import AirshipParams

        self.learner = learner
        self.learn = learn
        self.exploration = exploration
        self.sim_params = sim_params if sim_params is not None else AirshipParams()
        self.decisions = 0
        self.decision_s: list[float] = []  # wall time of each decision, s (latency)
        self.log = FlightLog()
        self._t_decision: float | None = None
        self._apply: Sticks = (0, 0, 0)  # sticks during the hold window
        self._rest: Sticks = (0, 0, 0)  # sticks for the rest of the period
        #: the period's steps, in their order: its decision's step first
        self._blocks: list[Block] = []

    def sticks(self, t: float, state: Any, error: Any) -> Sticks:
        """The pulse widths (µs) at sim time ``t`` (s) for a ``sim.AirshipState`` and a
        ``sim.TaskError``."""
        p = self.learner.params
        st, er = _state_fields(state), _error_fields(error)
        if self._t_decision is None or t >= self._t_decision + p.decision_period_s - 1e-9:
            self._decide(t, st, er)
        else:
            last = self._blocks[-1]
            if isinstance(last[0], list):  # steps asked one at a time: into one block
                last[0].append(t)
                last[1].append(st)
                last[2].append(er)
            else:
                self._blocks.append(([t], [st], [er]))
        assert self._t_decision is not None
        return self._apply if t < self._t_decision + p.hold_s - 1e-9 else self._rest

    def held_steps(self, steps: int, dt: float) -> int:
        """How many physics steps of ``dt`` s, from the one that starts after ``steps``
        steps (at t = steps·dt, where :meth:`sticks` was just asked), the sticks it gave
        hold: up to the end of the hold window, or of the decision period: the fewest
        n ≥ 1 with (steps + n)·dt ≥ change − 1e-9 s, n = ⌈(change − 1e-9)/dt⌉ − steps."""
        p = self.learner.params
        assert self._t_decision is not None, "held_steps before sticks"
        hold_end = self._t_decision + p.hold_s
        if steps * dt < hold_end - 1e-9:
            change = hold_end
        else:
            change = self._t_decision + p.decision_period_s
        return max(1, math.ceil((change - 1e-9) / dt) - steps)

    def add_rows(self, t: FloatArray, states: FloatArray, errors: FloatArray) -> None:
        """Steps flown with the held sticks, as :meth:`sticks` would have been called with
        them (within the current period): times (k,) s, ``sim.AirshipState`` rows (k, 16)
        and ``sim.TaskError`` rows (k, 8)."""
        if len(t):
            self._blocks.append((t, states, errors))

    def _decide(self, t: float, state: tuple[float, ...], error: tuple[float, ...]) -> None:
        from sim.thrusters import command_from_us, stick_tables, to_sticks

        wall = time.perf_counter()
        st, er = np.array(state), np.array(error)
        s_now = {"longitudinal": longitudinal_state(st, er), "lateral": lateral_state(st, er)}
        if self._t_decision is not None:
            self._close_period(t, s_now)
        actions = dict(zip(UNITS, self.learner.decide(st, er), strict=True))
        if self.exploration is not None and self.exploration.active(t):
            for name, offset in self.exploration.offsets.items():
                unit = self.learner.units[name]
                actions[name] = np.clip(
                    actions[name] + np.asarray(offset, float), unit.action_low, unit.action_high
                )
        (T_M, mu), (T_T,) = actions["longitudinal"], actions["lateral"]
        # the stick path, compiled: whole µs of the inverse tables, and what they command
        tables = stick_tables(self.sim_params)
        apply = to_sticks(float(T_M), float(mu), float(T_T), *tables)
        self._apply = (int(apply[0]), int(apply[1]), int(apply[2]))
        rest = to_sticks(0.0, float(mu), 0.0, *tables)
        self._rest = (int(rest[0]), int(rest[1]), int(rest[2]))
        thrust_main, tilt, thrust_tail = command_from_us(*apply, *tables)
        flown = {
            "longitudinal": np.array([thrust_main, tilt]),
            "lateral": np.array([thrust_tail]),
        }
        for name in UNITS:
            self.log.s[name].append(s_now[name])
            self.log.a[name].append(flown[name])
        self._blocks = [([t], [state], [error])]
        self._t_decision = t
        self.decisions += 1
        self.decision_s.append(time.perf_counter() - wall)

    def _close_period(self, t_end: float, s_next: dict[str, FloatArray]) -> None:
        """The rewards of the period that ends at ``t_end`` (rectangle rule, Eq. 2.1) into
        the log, and the mission-stage update if ``learn``."""
        times, states, errors = zip(*self._blocks, strict=True)
        dt = np.diff(np.concatenate([*times, [t_end]]))
        st, er = np.concatenate(states), np.concatenate(errors)
        r_lon, r_lat = unit_rewards(st, er)
        R = {"longitudinal": float(r_lon @ dt), "lateral": float(r_lat @ dt)}
        for name in UNITS:
            self.log.R[name].append(R[name])
            if self.learn:
                unit = self.learner.units[name]
                update = unit.mission_update if isinstance(unit, AirshipUnit) else unit.update
                update(self.log.s[name][-1], self.log.a[name][-1], R[name], s_next[name])

    def finish(self, t_end: float, state: Any, error: Any) -> FlightLog:
        """Close the last period at ``t_end`` (s; the state and error there) and return the
        log: every decision with its period's reward."""
        if self._t_decision is not None and len(self.log.R["lateral"]) < self.decisions:
            st, er = state_row(state), error_row(error)
            s_end = {"longitudinal": longitudinal_state(st, er), "lateral": lateral_state(st, er)}
            self._close_period(t_end, s_end)
        return self.log
