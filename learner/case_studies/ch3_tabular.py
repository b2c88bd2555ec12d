"""Secs. 3.5.1–3.5.2: Q-learning on the 17 × 21 table, discrete and continuous UGV.

The three stages (Sec. 3.1) with :class:`learner.QTable` (α = 0.2, γ = 0.9,
r = −|s|, Eq. 3.37): the two suboptimal ±40 % demonstrations of Fig. 3.10
(s = −3 → 0 and s = +4 → 0), ε-greedy exploration (ε = 0.4) with snapshots of
the table after 50, 500 and 5000 moves, and greedy missions from the
demonstrated targets scored by the undiscounted return (Eq. 2.1).

Exploration episodes are ``EPISODE_MOVES`` long and start from a state drawn
uniformly from −8 … 8 (the dissertation does not say where its exploration
starts; starting only from the demonstrated states leaves ±5 … ±7 rarely seen).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from learner import QTable
from learner.case_studies.ch3_worlds import (
    DUTIES,
    N_STATES,
    S_MAX,
    DiscreteWorld,
    UGVWorld,
    World,
    delta_s,
    demo_duty,
    reward,
    state_index,
)
from learner.case_studies.result import CaseResult, Figure, LinePanel, MapPanel, Series
from sim.ugv import UGV

ALPHA, GAMMA, EPSILON = 0.2, 0.9, 0.4  # Sec. 3.5.1
DEMO_STARTS = (-3.0, 4.0)  # Fig. 3.10: s6 → s9 and s13 → s9 (δ units)
EPISODE_MOVES = 10  # moves per demonstration, exploration episode and mission
EXPLORATION_MOVES = (50, 500, 5000)  # Figs. 3.12–3.14

Policy = Callable[[float], float]  # state (δ units) → duty


class KnownTable:
    """A :class:`learner.QTable` plus which pairs were visited.

    Greedy means "the current known best action" (Sec. 3.5.1): the best
    among the actions tried in that state — an untried action's 0 would
    otherwise beat every tried one, as all rewards are ≤ 0. A state with no
    tried action gets 0 % duty.
    """

    def __init__(self) -> None:
        self.table = QTable(N_STATES, len(DUTIES), alpha=ALPHA, gamma=GAMMA)
        self.visited = np.zeros((N_STATES, len(DUTIES)), dtype=bool)

    @property
    def q(self) -> NDArray[np.float64]:
        return self.table.q

    def update(self, s: float, duty: float, s_next: float) -> None:
        i, j = state_index(s), state_index(s_next)
        a = int(np.argmin(np.abs(DUTIES - duty)))
        self.table.update(i, a, reward(j - S_MAX), j)
        self.visited[i, a] = True

    def best_duty(self, s: float) -> float:
        i = state_index(s)
        if not self.visited[i].any():
            return 0.0
        return float(DUTIES[int(np.argmax(np.where(self.visited[i], self.q[i], -np.inf)))])

    def copy(self) -> KnownTable:
        out = KnownTable()
        out.table.q[:] = self.q
        out.visited[:] = self.visited
        return out


def learn_episode(world: World, known: KnownTable, s0: float, choose: Policy) -> NDArray:
    """One episode of EPISODE_MOVES with Q-learning updates (Eq. 2.7); the states visited."""
    s = world.reset(s0)
    states = [s]
    for _ in range(EPISODE_MOVES):
        duty = choose(s)
        s_next = world.step(duty)
        known.update(s, duty, s_next)
        s = s_next
        states.append(s)
    return np.asarray(states)


@dataclass(frozen=True)
class Mission:
    """A frozen-policy run: states (δ units) and its undiscounted return (Eq. 2.1)."""

    states: NDArray[np.float64]
    ret: float


def mission(world: World, policy: Policy, s0: float, moves: int = EPISODE_MOVES) -> Mission:
    """Fly ``policy`` from ``s0`` without learning; return Σ r over the moves."""
    s = world.reset(s0)
    states, ret = [s], 0.0
    for _ in range(moves):
        s = world.step(policy(s))
        ret += reward(s)
        states.append(s)
    return Mission(np.asarray(states), ret)


def train(
    world: World, seed: int, snapshots: Sequence[int] = EXPLORATION_MOVES
) -> tuple[dict[int, KnownTable], list[NDArray[np.float64]]]:
    """Stage 1 (demonstrations) and stage 2 (ε-greedy exploration) → tables at 0 and each
    snapshot (exploration moves)."""
    known = KnownTable()
    demos = [learn_episode(world, known, s0, demo_duty) for s0 in DEMO_STARTS]
    tables = {0: known.copy()}
    rng = np.random.default_rng(seed)

    def explore(s: float) -> float:
        if rng.random() < EPSILON:
            return float(DUTIES[rng.integers(len(DUTIES))])
        return known.best_duty(s)

    done = 0
    for target in sorted(snapshots):
        while done < target:
            learn_episode(world, known, float(rng.integers(-S_MAX, S_MAX + 1)), explore)
            done += EPISODE_MOVES
        tables[target] = known.copy()
    return tables, demos


def linear_policy_states(table: KnownTable) -> list[int]:
    """States s ∈ −7 … 7 whose greedy action moves exactly onto the target (T(a) = s)."""
    pol = table.best_duty
    return [s for s in range(-7, 8) if delta_s(pol(float(s))) == s]


def policy_map(table: KnownTable, title: str) -> MapPanel:
    """Action values over state × action with the greedy policy on top (Figs. 3.11–3.14)."""
    states = np.arange(-S_MAX, S_MAX + 1, dtype=float)
    best = np.array([table.best_duty(s) for s in states]) * 100
    values = np.where(table.visited, table.q, np.nan).T  # blank: never tried
    return MapPanel(
        title,
        "state s (δ)",
        "action (% duty)",
        states,
        DUTIES * 100,
        values,
        (Series.of("greedy policy", states, best, "k.-"),),
    )


def _missions_panel(
    world: World, tables: dict[int, KnownTable], s0: float
) -> tuple[LinePanel, dict]:
    runs = {"demonstration": mission(world, demo_duty, s0)}
    for moves, table in tables.items():
        runs[f"{moves} exploration moves"] = mission(world, table.best_duty, s0)
    series = tuple(
        Series.of(f"{name} (return {m.ret:.1f})", np.arange(len(m.states)), m.states, "-o")
        for name, m in runs.items()
    )
    panel = LinePanel(f"missions from s = {s0:+g}", "move", "state s (δ)", series)
    return panel, {name: round(m.ret, 4) for name, m in runs.items()}


def _stage_numbers(world: World, tables: dict[int, KnownTable]) -> tuple[dict, list[Figure]]:
    numbers: dict = {"returns": {}, "linear_policy_states": {}}
    panels = []
    for s0 in DEMO_STARTS:
        panel, rets = _missions_panel(world, tables, s0)
        panels.append(panel)
        numbers["returns"][f"s0={s0:+g}"] = rets
    for moves, table in tables.items():
        numbers["linear_policy_states"][str(moves)] = len(linear_policy_states(table))
    numbers["beats_demo"] = {
        str(m): all(
            rets[f"{m} exploration moves"] > rets["demonstration"]
            for rets in numbers["returns"].values()
        )
        for m in tables
    }
    maps = Figure(
        f"{world.name}-policy-maps",
        "Action value and greedy policy after the demonstrations and exploration",
        tuple(policy_map(t, f"after {m} exploration moves") for m, t in tables.items()),
    )
    missions = Figure(
        f"{world.name}-missions", "Missions to the demonstrated targets", tuple(panels)
    )
    return numbers, [maps, missions]


def seed_sweep(world: World, seeds: Sequence[int]) -> dict:
    """Over several exploration seeds: share of seeds whose greedy missions from both
    demonstrated targets beat the demonstration, and the linear-policy state counts."""
    demo = [mission(world, demo_duty, s0).ret for s0 in DEMO_STARTS]
    beats = {m: 0 for m in EXPLORATION_MOVES}
    linear: dict[int, list[int]] = {m: [] for m in EXPLORATION_MOVES}
    for seed in seeds:
        tables, _ = train(world, seed)
        for m in EXPLORATION_MOVES:
            rets = [mission(world, tables[m].best_duty, s0).ret for s0 in DEMO_STARTS]
            beats[m] += all(r > d for r, d in zip(rets, demo, strict=True))
            linear[m].append(len(linear_policy_states(tables[m])))
    return {
        "seeds": len(seeds),
        "share_beating_demo": {str(m): beats[m] / len(seeds) for m in EXPLORATION_MOVES},
        "linear_policy_states_min": {str(m): min(v) for m, v in linear.items()},
        "linear_policy_states_median": {str(m): float(np.median(v)) for m, v in linear.items()},
    }


def demo_figure(name: str, demos: list[NDArray[np.float64]]) -> Figure:
    series = tuple(
        Series.of(f"demonstration from s = {d[0]:+.0f}", np.arange(len(d)), d, "-o") for d in demos
    )
    panel = LinePanel("", "move", "s (δ)", series)
    return Figure(name, "Pilot demonstrations (Fig. 3.10)", (panel,))


def pulse_response(duty: float, duration_s: float = 0.6) -> tuple[NDArray, NDArray, NDArray]:
    """Figs. 3.8–3.9: a 0.1 s pulse of equal duty on the UGV; t (s), x (m), V (m/s)."""
    ugv = UGV()
    rows = [(0.0, 0.0, 0.0)]
    while ugv.state.t < duration_s - 1e-9:
        state = ugv.step(duty, duty) if ugv.state.t < 0.1 - 1e-9 else ugv.step(0.0, 0.0)
        rows.append((state.t, state.x, state.V))
    t, x, V = np.asarray(rows).T
    return t, x, V


def table_3_1() -> tuple[dict, Figure]:
    """Table 3.1 (settled Δx per duty) and the 0.3 s settling of Figs. 3.8–3.9."""
    table, settle = {}, {}
    for duty in DUTIES[DUTIES >= 0]:
        t, x, V = pulse_response(float(duty), 1.0)
        table[f"{duty * 100:.0f}%"] = round(float(x[-1]), 6)
        if V.max() > 0:
            moving = np.flatnonzero(V > 0.02 * V.max())
            settle[f"{duty * 100:.0f}%"] = round(float(t[moving[-1] + 1]), 3)
    panels = []
    for duty in (0.4, 1.0):
        t, x, V = pulse_response(duty)
        panels.append(
            LinePanel(
                f"{duty:.0%} for 0.1 s",
                "t (s)",
                "x (m) / V (m/s)",
                (
                    Series.of("x", t, x),
                    Series.of("V", t, V, "--"),
                ),
            )
        )
    numbers = {"settled_dx_m": table, "settled_below_2pct_of_peak_at_s": settle}
    return numbers, Figure(
        "ugv-pulses", "UGV response to 0.1 s pulses (Figs. 3.8–3.9)", tuple(panels)
    )


def ch3_discrete(quick: bool, seed: int) -> CaseResult:
    """Sec. 3.5.1, Figs. 3.8–3.15: Table 3.1 on the UGV, then discrete states and actions."""
    t0 = time.perf_counter()
    world = DiscreteWorld()
    table_numbers, pulses = table_3_1()
    tables, demos = train(world, seed)
    numbers, figures = _stage_numbers(world, tables)
    numbers["seed_sweep"] = seed_sweep(world, range(seed, seed + (5 if quick else 50)))
    numbers["table_3_1"] = table_numbers
    numbers["run_time_s"] = round(time.perf_counter() - t0, 3)
    result = CaseResult(
        "ch3-discrete", numbers, figures=[pulses, demo_figure("discrete-demos", demos)]
    )
    result.figures.extend(figures)
    result.notes.append(
        "The printed demonstration policy (40 % for s < 0) drives away from the target under "
        "Eq. (3.36); we use 40 % towards the target."
    )
    result.notes.append(
        "Exploration episodes are 10 moves from a uniformly drawn state (not stated in the "
        "dissertation); missions are 10 moves, frozen greedy policy; greedy = best among the "
        "actions tried in that state (the 'current known best action')."
    )
    sweep = numbers["seed_sweep"]["share_beating_demo"]
    result.notes.append(
        "Differs from Fig. 3.15: the dissertation shows every explored policy beating the "
        f"demonstration; over {numbers['seed_sweep']['seeds']} seeds the share that does is "
        f"{sweep['50']:.0%} (50 moves), {sweep['500']:.0%} (500), {sweep['5000']:.0%} (5000). "
        "After 50 moves most pairs are untried and the tried ones carry single α = 0.2 updates, "
        "so the known-best action is often a deadband action that stalls the vehicle."
    )
    return result


#: commanded targets of the Fig. 3.16 tracking run (δ units, 10 moves each)
TRACKING_TARGETS = (4.0, -3.0, 7.0, -6.0, 0.0)


def track_targets(world: UGVWorld, policy: Policy) -> tuple[NDArray, NDArray, NDArray]:
    """Fig. 3.16: one run through :data:`TRACKING_TARGETS`; returns t, position, target (δ)."""
    world.reset(0.0)
    pos, tgt = [0.0], [TRACKING_TARGETS[0]]
    for target in TRACKING_TARGETS:
        for _ in range(EPISODE_MOVES):
            x = -world.s  # position in δ (target of the world at 0)
            world.step(policy(target - x))
            pos.append(-world.s)
            tgt.append(target)
    t = np.arange(len(pos)) * world.period_s
    return t, np.asarray(pos), np.asarray(tgt)


def ch3_continuous_state(quick: bool, seed: int) -> CaseResult:
    """Sec. 3.5.2, Figs. 3.16–3.18: continuous UGV, discretised state, discrete actions.

    A decision every 0.3 s, the duty applied for the first 0.1 s (the speed
    settles, so the position alone is the state).
    """
    t0 = time.perf_counter()
    discrete_tables, _ = train(DiscreteWorld(), seed)
    world = UGVWorld(period_s=0.3, pulse_s=0.1)
    t, pos, tgt = track_targets(world, discrete_tables[max(EXPLORATION_MOVES)].best_duty)
    ends = [
        float(abs(pos[(i + 1) * EPISODE_MOVES] - target))
        for i, target in enumerate(TRACKING_TARGETS)
    ]
    tracking = Figure(
        "continuous-state-tracking",
        "Discrete-case policy (5000 moves) on the continuous UGV (Fig. 3.16)",
        (
            LinePanel(
                "",
                "t (s)",
                "position (δ)",
                (
                    Series.of("UGV", t, pos),
                    Series.of("target", t, tgt, "--"),
                ),
            ),
        ),
    )
    tables, demos = train(world, seed, EXPLORATION_MOVES[:2] if quick else EXPLORATION_MOVES)
    numbers, figures = _stage_numbers(world, tables)
    same = [
        s
        for s in range(-7, 8)
        if tables[max(tables)].best_duty(s) == discrete_tables[max(tables)].best_duty(s)
    ]
    numbers["tracking_final_error_delta"] = [round(e, 4) for e in ends]
    numbers["policy_same_as_discrete_states"] = len(same)
    discrete, _ = _stage_numbers(DiscreteWorld(), {m: discrete_tables[m] for m in tables})
    gaps: dict[str, float] = {}
    for m in tables:
        name = f"{m} exploration moves"
        gaps[str(m)] = max(
            abs(numbers["returns"][k][name] - discrete["returns"][k][name])
            for k in numbers["returns"]
        )
    numbers["return_gap_to_discrete"] = {m: round(g, 4) for m, g in gaps.items()}
    numbers["run_time_s"] = round(time.perf_counter() - t0, 3)
    result = CaseResult("ch3-continuous-state", numbers, figures=[tracking])
    last = str(max(tables))
    result.notes.append(
        "The dissertation reports the same returns as the discrete case (Fig. 3.18). Ours: the "
        f"converged ({last}-move) returns differ by {gaps[last]:.3g} (the residual speed the 0.2 s "
        "pause leaves, ≈ 2 % of the peak, drifts ≈ 0.05 δ per move); earlier snapshots differ "
        f"more (gaps {numbers['return_gap_to_discrete']}) because that drift, summed over an "
        "episode, sometimes rounds to another discrete state and the exploration history forks."
    )
    result.figures.append(demo_figure("continuous-state-demos", demos))
    result.figures.extend(figures)
    return result
