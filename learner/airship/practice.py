"""The practice stage: flights in the simulator that make the learner better than its pilot.

The exploration stage of Ch. 3 (Sec. 3.5.3) made to work on the airship. Each
practice flight is the greedy flight of the current learner with one held
exploratory offset (:class:`learner.airship.controller.Exploration`): for a
window of ``window_s`` seconds every action is the greedy one plus a fixed
offset of up to ``offset`` of each action's range. Where to explore: the
window covers a decision drawn with probability proportional to its cost
−(R_lon + R_lat) in the current greedy flight, where the flight loses return,
and the offset is given to one unit, drawn in proportion to its share of that
decision's cost.

A practice flight that beats the current greedy return is a candidate: its
decisions join a copy of the learner, valued by their returns-to-go
(:meth:`AirshipLearner.add_transitions`; where they visit stored pairs, the
values are updated), and the candidate's greedy flight is flown. The
acceptance test keeps the candidate only if that greedy flight's whole-task
return is higher than the current one, so the greedy learning curve never
goes down. A kept offset is tried again at once on the new greedy flight
(a pattern move: a success hints that more of the same pays); a drawn offset
that fails is tried mirrored, the same window with the opposite offset (for a
small offset, one of the two directions improves the return unless the
greedy flight is already at a local optimum there).

Why the candidate flies the practice flight's better course: the simulator
is deterministic, the greedy flight and the practice flight agree up to the
window, and the ``neighbour`` selector takes the stored action of the nearest
state, which along the practice flight is the practice flight's own pair (its
pairs supersede the stored ones at exactly their states,
:meth:`AirshipLearner.add_transitions`: where the window opens, the greedy
flight's own pair sits at the same state with the old action), so the
candidate's greedy flight repeats it, but where another pair lies within
``select_radius`` of it and is valued higher.

Returns are whole-task returns (Eq. 2.1, ``sim.reward``), as the studio
reports them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from learner.airship.controller import Exploration, FlightLog
from learner.airship.features import UNITS
from learner.airship.learner import AirshipLearner

#: called after the imitation flight and after each practice flight: (fraction done,
#: message, the result so far)
Progress = Callable[[float, str, "PracticeResult"], None]
UNITS_ORDER = tuple(UNITS)


@dataclass(frozen=True)
class Flight:
    """One headless flight of a learner on a task (no recording).

    Attributes:
        return_: whole-task return Σ r dt (Eq. 2.1, ``sim.reward``).
        reached: the task's box test at the end; ``time_reached_s`` the first time
            inside the final box (s, or None).
        final_error: {dx, dy, dz m, dpsi_deg} at the end.
        left_hangar_s: when the airship left the hangar (s), or None.
        duration_s: flown time, s; ``log`` every decision (:class:`FlightLog`).
    """

    return_: float
    reached: bool
    time_reached_s: float | None
    final_error: dict[str, float]
    left_hangar_s: float | None
    duration_s: float
    log: FlightLog = field(repr=False)

    def decision_costs(self) -> np.ndarray:
        """−(R_lon + R_lat) of every decision (≥ 0): where the flight loses return."""
        return -np.sum([np.asarray(self.log.R[name]) for name in UNITS], axis=0)

    def summary(self) -> dict[str, Any]:
        return {
            "return": self.return_,
            "reached": self.reached,
            "time_to_reach_s": self.time_reached_s,
            "final_error": self.final_error,
            "left_hangar_s": self.left_hangar_s,
            "duration_s": self.duration_s,
        }


#: a stick source: (t s, ``sim.AirshipState``, ``sim.TaskError``) → (main, tilt, tail) µs
StickSource = Callable[[float, Any, Any], tuple[float, float, float]]


def fly_sticks(
    task: Any, sticks: StickSource, sim_params: Any = None, dt: float = 0.01
) -> tuple[float, Any, Any]:
    """The one headless flight of a ``sim.Task``: from the start pose, ``sticks`` is asked
    for the pulse widths at every physics step (before it), which fly through
    ``sim.sticks_to_command``, until the task's time is up or the airship leaves the
    hangar. Physics as the studio's (RK4, ``dt``). Returns (whole-task return
    Σ r dt, Eq. 2.1 with ``sim.reward``; the ``TaskRun``; the last ``AirshipState``)."""
    from sim import Airship, AirshipParams, reward, sticks_to_command

    p = sim_params if sim_params is not None else AirshipParams()
    ship = Airship(p, dt=dt)
    state = ship.reset()
    run = task.start(state)
    run.update(state)
    total = 0.0
    held: tuple[float, float, float] | None = None
    cmd = None
    for _ in range(round(task.duration_s / dt)):
        now = sticks(state.t, state, run.error(state))
        if now is not held:
            held, cmd = now, sticks_to_command(*now, p)
        assert cmd is not None
        state = ship.step(cmd)
        run.update(state)
        total += reward(run.error(state), state, run.legs_to_go) * dt
        if run.finished:
            break
    return total, run, state


def fly(
    learner: AirshipLearner,
    task: Any,
    exploration: Exploration | None = None,
    sim_params: Any = None,
    dt: float = 0.01,
) -> Flight:
    """Fly ``task`` (a ``sim.Task``) with ``learner``, greedily (no learning as it flies)
    or with ``exploration``, through the controller's stick path (:func:`fly_sticks`)."""
    controller = learner.controller(learn=False, exploration=exploration, sim_params=sim_params)
    total, run, state = fly_sticks(task, controller.sticks, sim_params, dt)
    err = run.error(state)
    log = controller.finish(state.t, state, err)
    return Flight(
        total,
        bool(run.reached),
        run.time_reached_s,
        {"dx": err.dx, "dy": err.dy, "dz": err.dz, "dpsi_deg": math.degrees(err.dpsi)},
        run.left_hangar_s,
        state.t - run.t0,
        log,
    )


@dataclass(frozen=True)
class PracticeParams:
    """How a learner practises a task.

    Attributes:
        flights: practice flights, 1-200.
        seed: seed of the exploration draws.
        offset: the largest exploratory offset, fraction of each action's range, (0, 0.5].
        window_s: (shortest, longest) exploration window, s, within (0, 60].
    """

    flights: int = 30
    seed: int = 0
    offset: float = 0.15
    window_s: tuple[float, float] = (2.0, 12.0)

    def __post_init__(self) -> None:
        if isinstance(self.flights, bool) or not 1 <= self.flights <= 200:
            raise ValueError(f"flights = {self.flights!r} is out of range 1-200")
        if isinstance(self.seed, bool) or not 0 <= self.seed < 2**32:
            raise ValueError(f"seed = {self.seed!r} is out of range 0-2^32")
        if not 0.0 < self.offset <= 0.5:
            raise ValueError(f"offset = {self.offset!r} is out of range (0, 0.5]")
        lo, hi = self.window_s
        if not 0.0 < lo <= hi <= 60.0:
            raise ValueError(f"window_s = {self.window_s!r} must satisfy 0 < min <= max <= 60 s")


@dataclass
class PracticeResult:
    """What practice did: the greedy return before practice (the imitation return; that
    flight's summary ``imitation``) and after each flight (``curve``, never down), each
    practice flight's return and whether its candidate was kept, the final greedy
    flight, wall time and real-time factor."""

    task: str
    params: dict[str, Any]
    imitation_return: float
    imitation: dict[str, Any] = field(default_factory=dict)
    curve: list[float] = field(default_factory=list)
    practice_returns: list[float] = field(default_factory=list)
    accepted: list[bool] = field(default_factory=list)
    final: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    realtime_factor: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def draw_exploration(
    rng: np.random.Generator,
    greedy: Flight,
    learner: AirshipLearner,
    params: PracticeParams,
    duration_s: float,
) -> Exploration:
    """A window about a decision drawn ∝ its cost in ``greedy``; the unit to explore drawn
    ∝ its share of that decision's cost (one unit at a time: a change is credited to
    it), an offset per action of that unit uniform in ±``offset`` of its range."""
    period = learner.params.decision_period_s
    cost = np.maximum(greedy.decision_costs(), 0.0)
    k = int(rng.choice(cost.size, p=cost / cost.sum())) if cost.sum() > 0 else 0
    width = float(rng.uniform(*params.window_s))
    start = min(max(k * period - float(rng.uniform(0.0, width)), 0.0), max(duration_s - width, 0.0))
    unit_cost = np.array([max(-greedy.log.R[name][k], 0.0) for name in UNITS])
    name = UNITS_ORDER[
        int(rng.choice(len(UNITS), p=unit_cost / unit_cost.sum())) if unit_cost.sum() > 0 else 0
    ]
    unit = learner.units[name]
    span = unit.action_high - unit.action_low
    offset = tuple(float(v) for v in rng.uniform(-1.0, 1.0, span.size) * params.offset * span)
    return Exploration(start, start + width, {name: offset})


def practise(
    learner: AirshipLearner,
    task: Any,
    params: PracticeParams | None = None,
    progress: Progress | None = None,
    sim_params: Any = None,
) -> tuple[AirshipLearner, PracticeResult]:
    """Practise ``task`` (module docstring); returns the practised learner (a new one;
    ``learner`` is left as it was) and the :class:`PracticeResult`."""
    params = params or PracticeParams()
    rng = np.random.default_rng(params.seed)
    wall = time.perf_counter()
    current = learner.copy()
    greedy = fly(current, task, sim_params=sim_params)
    flown_s = greedy.duration_s
    result = PracticeResult(
        task=task.id,
        params=asdict(params),
        imitation_return=greedy.return_,
        imitation=greedy.summary(),
    )
    if progress is not None:
        progress(0.0, f"imitation flight: {greedy.return_:.1f}", result)
    upcoming: Exploration | None = None
    for n in range(params.flights):
        exploration = upcoming or draw_exploration(rng, greedy, current, params, task.duration_s)
        practice = fly(current, task, exploration, sim_params)
        flown_s += practice.duration_s
        # a drawn offset that fails is mirrored next (the same window, the opposite offset)
        upcoming = exploration.mirrored() if exploration is not upcoming else None
        kept = False
        if practice.return_ > greedy.return_:
            candidate = current.copy()
            for name in UNITS:
                candidate.add_transitions(name, *practice.log.arrays(name), sparsify=False)
            trial = fly(candidate, task, sim_params=sim_params)
            flown_s += trial.duration_s
            if trial.return_ > greedy.return_:
                current, greedy, upcoming, kept = candidate, trial, exploration, True
        result.practice_returns.append(practice.return_)
        result.accepted.append(kept)
        result.curve.append(greedy.return_)
        if progress is not None:
            progress(
                (n + 1) / params.flights,
                f"flight {n + 1}/{params.flights}: practice {practice.return_:.1f}, "
                f"greedy {greedy.return_:.1f}{' (kept)' if kept else ''}",
                result,
            )
    result.final = greedy.summary()
    result.wall_s = time.perf_counter() - wall
    result.realtime_factor = flown_s / max(result.wall_s, 1e-9)
    current.info.setdefault("practice", []).append(result.as_dict())
    current.info["dataset_sizes"] = current.dataset_sizes()
    return current, result
