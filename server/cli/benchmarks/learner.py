"""Bench rows of the learner area.

Dataset: 6 states + 2 actions (8-D: Ch. 6.1's
longitudinal unit; ``learner.airship`` adds a seventh state, the turn), in
scaled units (feature weights 1, Eq. 3.2). States lie near a 2-D surface in
the 6-D state space (as demonstrations and the exploration around them do),
with N(0, 0.05) noise; actions are uniform in [-1, 1]^2 (exploration);
values are a smooth Q, linear in the state and concave in the action. h = 0.5,
k = 20, k_select = 10. Query states are drawn like the data.

- ``LWR predict`` (one query, Fig. 3.6) and ``action selection``
  (:meth:`learner.LWRQ.best_action`, Nelder-Mead selector, the compiled
  kernel of :mod:`learner.kernel`), median and p99 at 10^3, 10^4, 10^5
  entries. Baseline, in the same run: the dissertation's neighbour search
  (all distances, fully sorted, Sec. 3.3.2) with the same fit and the same
  selection algorithm in numpy (the plateau probes' nearest entries by one
  pass over all distances); ratio = baseline / value. At 10^5 the
  selection baseline is timed on a few states only.
- ``action selection fixed-cost floor`` (at 10^4): what a selection costs
  however few actions it evaluates: the one kernel call of a selection
  finding the neighbour pool, bucketing the pool on its action grid and
  evaluating only the seeds and the first simplex (no Nelder-Mead iteration,
  no plateau probe); baseline the selection median.
- ``action selection cold start``: the first selection in a fresh process
  (import, the kernels loaded from numba's cache or compiled, a 10^4
  learner built outside the timing); baseline the warm selection median.
- ``action selection growth``: the 10^5 and 10^3 selections timed
  alternately on the same states (a load change between the size rows would
  otherwise show up as growth).
- ``selection quality``: share of states whose chosen action's Q is within
  1 % of Q's range below the best of a 41 x 41 grid of actions (same Q); the
  baseline is scipy's Nelder-Mead (fminsearch's method) from Eq. (3.20)'s
  start; ratio = value / baseline. Also on uniform 8-D data (no structure),
  and on 200 more states of each (drawn apart from the 60; no baseline): the
  60 states' share alone has a standard error of about 2 %.
- ``LWR regression share, waypoint-x+7.0``: the default airship learner
  trained on the bundled demonstrations flies waypoint-x+7.0 (headless, no
  recording); at each decision state Q is asked at the flown action +-5 %
  of each action's range (within the limits): the share answered by
  regression (Fig. 3.6), per unit; the note has every outcome. Baseline:
  the same queries with the dissertation's plain Eq. (3.31) (no column
  dropped, ``spread_tol`` 0); ratio = value / baseline.
- ``add one entry``: one labelled entry added to 10^5 (amortised over many
  adds, sparsification check included) against one KD-tree rebuild of the
  same dataset; ratio = baseline / value.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from server.cli.benchmarks import BenchRow

SIZES = (1_000, 10_000, 100_000)
FloatArray = NDArray[np.float64]


def _states(rng: np.random.Generator, n: int) -> FloatArray:
    t = rng.uniform(-1, 1, (n, 2))
    s = np.column_stack(
        [
            t[:, 0],
            t[:, 1],
            np.sin(2 * t[:, 0]),
            np.cos(1.5 * t[:, 1]) - 0.5,
            t[:, 0] * t[:, 1],
            0.5 * (t[:, 0] ** 2 - t[:, 1]),
        ]
    )
    return s + rng.normal(0, 0.05, s.shape)


def _q(s: FloatArray, a: FloatArray) -> FloatArray:
    return s @ np.array([1, -0.5, 0.3, 0.2, -0.4, 0.1]) - ((a - 0.5 * s[:, :2]) ** 2).sum(1)


def _learner(n: int, seed: int = 0, uniform: bool = False) -> Any:
    from learner import LWRQ

    rng = np.random.default_rng(seed)
    learner = LWRQ(
        6,
        2,
        state_weights=np.ones(6),
        action_weights=np.ones(2),
        h=0.5,
        alpha=0.2,
        gamma=0.9,
        action_low=-1.0,
        action_high=1.0,
        sparsify_distance=1e-6,
        capacity=10**6,
    )
    s = rng.uniform(-1, 1, (n, 6)) if uniform else _states(rng, n)
    a = rng.uniform(-1, 1, (n, 2))
    learner.add(s, a, _q(s, a))
    return learner


def _sort_q_of(learner: Any, s: FloatArray) -> Callable[..., FloatArray]:
    """Q(s, .) by the dissertation's search: every distance, sorted; with a
    floor (the plateau probes, see :class:`learner.lwr.StateQ`) the nearest
    entries come from one pass over the distances."""
    from learner.lwr import neighbours_by_sort, plateau_candidates, sq_dist

    lwr = learner.lwr
    z_all = lwr.scale(lwr.features)
    first = lwr.slots[0]

    def q_of(
        actions: FloatArray, floor: float | None = None, budget: int | None = None
    ) -> FloatArray:
        zq = lwr.scale(np.column_stack([np.broadcast_to(s, (len(actions), 6)), actions]))
        value = np.full(len(actions), -np.inf)
        todo = np.arange(len(actions))
        if floor is not None:
            near = np.argmin(sq_dist(zq, z_all), axis=1) + first
            todo = plateau_candidates(lwr.value_at(near), floor, budget)
        if todo.size:
            idx = neighbours_by_sort(z_all, zq[todo], lwr.k) + first
            value[todo] = lwr.predict_detailed(zq[todo], idx).value
        return value

    return q_of


def _times(fn: Callable[[int], object], count: int) -> FloatArray:
    out = np.empty(count)
    for i in range(count):
        t0 = time.perf_counter()
        fn(i)
        out[i] = time.perf_counter() - t0
    return out


Goal = Callable[[float, float], bool]


def _latency_rows(
    name: str, ours: FloatArray, base: FloatArray, n: int, goals: dict[str, tuple[str, Goal]]
) -> list[BenchRow]:
    """Median and p99 rows; ``goals[stat]`` = (text, test(value ms, ratio))."""
    rows = []
    for stat, q in (("median", 50), ("p99", 99)):
        v, b = float(np.percentile(ours, q)) * 1e3, float(np.percentile(base, q)) * 1e3
        goal, test = goals.get(stat, ("", None))
        rows.append(
            BenchRow(
                area="learner",
                name=f"{name} {stat} @ {n:.0e}",
                value=v,
                unit="ms",
                baseline="sort",
                baseline_value=b,
                goal=goal,
                met=None if test is None else test(v, b / v),
                note=f"{len(ours)} queries, baseline {len(base)}; ratio = baseline / value",
            )
        )
    return rows


def _quality(
    learner: Any, states: FloatArray, baseline: bool = True
) -> tuple[float, float, float | None]:
    """(share within 1 % of range, p90 gap, scipy baseline share or None)."""
    from scipy.optimize import minimize

    g = np.linspace(-1, 1, 41)
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    gaps, base_gaps = [], []
    for s in states:
        q_grid = learner.predict(np.broadcast_to(s, (len(grid), 6)), grid)
        best, span = q_grid.max(), max(np.ptp(q_grid), 1e-12)
        _, value = learner.best_action(s)
        gaps.append((best - value) / span)
        if not baseline:
            continue
        q_of = learner.q_of_state(s)
        zs = learner.lwr.scale(np.concatenate([s, [0.0, 0.0]]))[:6]
        slots = learner.lwr.state_neighbours(zs[None, :], learner.k_select)[0]
        starts = learner.lwr.features_at(slots)[:, 6:]
        x0 = starts[int(np.argmax(q_of(starts)))]

        def f(a: FloatArray, q_of: Callable[[FloatArray], FloatArray] = q_of) -> float:
            return -float(q_of(a[None, :])[0])

        res = minimize(f, x0, method="Nelder-Mead", bounds=[(-1, 1), (-1, 1)])
        base_gaps.append((best + f(np.clip(res.x, -1, 1))) / span)
    gaps_a = np.array(gaps)
    return (
        float(np.mean(gaps_a <= 0.01)),
        float(np.quantile(gaps_a, 0.9)),
        float(np.mean(np.array(base_gaps) <= 0.01)) if baseline else None,
    )


def _size_rows(n: int, rng: np.random.Generator, quick: bool) -> list[BenchRow]:
    """Predict and selection latency at n entries."""
    from learner.lwr import neighbours_by_sort

    n_pred, n_sel = (30, 15) if quick else (200, 60)
    learner = _learner(n)
    lwr = learner.lwr
    sq, aq = _states(rng, n_pred), rng.uniform(-1, 1, (n_pred, 2))
    learner.predict(sq[:1], aq[:1])  # warm-up
    ours = _times(lambda i: learner.predict(sq[i], aq[i]), n_pred)
    z_all = lwr.scale(lwr.features)

    def sort_predict(i: int) -> None:
        zq = lwr.scale(np.concatenate([sq[i], aq[i]])[None, :])
        lwr.predict_detailed(zq, neighbours_by_sort(z_all, zq, lwr.k) + lwr.slots[0])

    base = _times(sort_predict, n_pred if n < 100_000 else max(5, n_pred // 10))
    goals: dict[str, tuple[str, Goal]] = {}
    if n == 10_000:
        goals = {"median": ("<= 30 us median", lambda v, r: v <= 0.030)}
    out = _latency_rows("LWR predict", ours, base, n, goals)

    states = _states(rng, n_sel)
    learner.best_action(states[0])  # warm-up
    cpu0 = time.process_time()
    ours = _times(lambda i: learner.best_action(states[i]), n_sel)
    cpu = (time.process_time() - cpu0) / n_sel

    def sort_select(i: int) -> None:
        _, q_s = learner._q_of_state(states[i])
        learner._select(_sort_q_of(learner, states[i]), q_s)

    base = _times(sort_select, n_sel if n < 100_000 else (2 if quick else 4))
    goals = {}
    if n == 10_000:
        goals = {
            "median": ("<= 0.5 ms and >= 250x sort", lambda v, r: v <= 0.5 and r >= 250),
            "p99": ("<= 1 ms", lambda v, r: v <= 1.0),
        }
    if n == 100_000:
        goals = {"median": (">= 1000x sort", lambda v, r: r >= 1000)}
    out += _latency_rows("action selection", ours, base, n, goals)
    if n == 10_000:
        out.append(_floor_row(learner, states, float(np.median(ours))))
        out.append(_cold_start_row(float(np.median(ours))))
        out.append(
            BenchRow(
                area="learner",
                name=f"action selection CPU mean @ {n:.0e}",
                value=cpu * 1e3,
                unit="ms",
                baseline="wall mean",
                baseline_value=float(np.mean(ours)) * 1e3,
                note="process CPU time per selection; ratio = wall / CPU (machine contention)",
            )
        )
    return out


def _floor_row(learner: Any, states: FloatArray, median_s: float) -> BenchRow:
    """The fixed cost in a selection: one kernel call
    (:func:`learner.kernel.select_state`, by ``LWRQ.compiled_selection``) that finds
    the neighbour pool, builds its action grid and evaluates the seeds and the first
    simplex only (no Nelder-Mead iteration, no plateau probe, no compass search); none
    of it shrinks with fewer candidate actions."""
    call_t = []
    for s in states:
        t0 = time.perf_counter()
        learner.compiled_selection(s, seeds_only=True)
        call_t.append(time.perf_counter() - t0)
    t_call = float(np.median(call_t))
    return BenchRow(
        area="learner",
        name="action selection fixed-cost floor @ 1e+04",
        value=t_call * 1e3,
        unit="ms",
        baseline="selection median",
        baseline_value=median_s * 1e3,
        note="neighbour pool, its action grid and the seeds in one kernel call (median); "
        "ratio = selection / floor",
    )


_COLD = """
import time
import numpy as np
from server.cli.benchmarks.learner import _learner, _states
learner = _learner(10_000)
s = _states(np.random.default_rng(9), 1)[0]
t0 = time.perf_counter()
learner.best_action(s)
print(time.perf_counter() - t0)
"""


def _cold_start_row(median_s: float) -> BenchRow:
    """The first selection in a fresh interpreter (the kernels' cache as it
    is: warm after any earlier run on this machine)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[3])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _COLD], capture_output=True, text=True, env=env, check=True
    )
    wall = time.perf_counter() - t0
    first = float(done.stdout.strip().splitlines()[-1])
    return BenchRow(
        area="learner",
        name="action selection cold start @ 1e+04",
        value=first * 1e3,
        unit="ms",
        baseline="warm selection median",
        baseline_value=median_s * 1e3,
        note=f"first best_action in a fresh process, kernels from numba's cache "
        f"(process with import and a 1e4 learner: {wall:.1f} s); ratio = warm / cold",
    )


def _growth(quick: bool) -> float:
    """Median selection time at 10^5 over that at 10^3, the two learners timed
    alternately on the same states, so machine load falls on both alike."""
    small, big = _learner(1_000), _learner(100_000)
    states = _states(np.random.default_rng(5), 15 if quick else 60)
    small.best_action(states[0])  # warm-up
    big.best_action(states[0])
    pairs = np.empty((len(states), 2))
    for i, s in enumerate(states):
        for j, learner in enumerate((small, big)):
            t0 = time.perf_counter()
            learner.best_action(s)
            pairs[i, j] = time.perf_counter() - t0
    return float(np.median(pairs[:, 1]) / np.median(pairs[:, 0]))


def regression_shares(learner: Any = None) -> dict[str, dict[str, Any]]:
    """Per unit of ``learner`` (default: the default airship learner trained on the
    bundled demonstrations): the Fig. 3.6 outcomes of Q at the flown action +-5 % of
    each action's range (within the limits) at the decision states of a
    waypoint-x+7.0 mission, with the default spread tolerance and with none
    (the dissertation's plain Eq. 3.31): {unit: {"ours": counts, "plain": counts}}."""
    from learner.airship import AirshipLearner, lateral_state, longitudinal_state
    from learner.lwr import count_outcomes
    from server.cli.reproduce_ch6 import _demos
    from server.learning.missions import fly_mission
    from sim import make_task

    if learner is None:
        learner = AirshipLearner()
        learner.train(_demos())
    flown: dict[str, list[tuple[FloatArray, FloatArray]]] = {"longitudinal": [], "lateral": []}
    decide = learner.decide

    def recording_decide(state: FloatArray, error: FloatArray) -> tuple[FloatArray, FloatArray]:
        a_lon, a_lat = decide(state, error)
        flown["longitudinal"].append((longitudinal_state(state, error), a_lon))
        flown["lateral"].append((lateral_state(state, error), a_lat))
        return a_lon, a_lat

    learner.decide = recording_decide  # type: ignore[method-assign]
    fly_mission(learner, make_task("waypoint-x+7.0"), None, "bench")
    out: dict[str, dict[str, Any]] = {}
    for name, unit in learner.units.items():
        s = np.array([row[0] for row in flown[name]])
        a = np.array([row[1] for row in flown[name]])
        span = unit.action_high - unit.action_low
        qs, qa = [], []
        for j in range(unit.action_dim):
            for sign in (-1.0, 1.0):
                shifted = a.copy()
                shifted[:, j] = np.clip(
                    a[:, j] + sign * 0.05 * span[j], unit.action_low[j], unit.action_high[j]
                )
                moved = shifted[:, j] != a[:, j]  # a query clipped back onto a is none
                qs.append(s[moved])
                qa.append(shifted[moved])
        states, actions = np.concatenate(qs), np.concatenate(qa)
        ours = count_outcomes(unit.explain(states, actions).source)
        tol, unit.lwr.spread_tol = unit.lwr.spread_tol, 0.0
        plain = count_outcomes(unit.explain(states, actions).source)
        unit.lwr.spread_tol = tol
        out[name] = {"ours": ours, "plain": plain, "queries": len(states)}
    return out


def _share_rows() -> list[BenchRow]:
    rows = []
    for name, res in regression_shares().items():
        n = res["queries"]
        share, plain = (100 * res[key]["regression"] / n for key in ("ours", "plain"))
        counts = ", ".join(f"{k} {v}" for k, v in res["ours"].items() if v)
        rows.append(
            BenchRow(
                area="learner",
                name=f"LWR regression share, waypoint-x+7.0 {name}",
                value=share,
                unit="%",
                baseline="plain Eq. 3.31",
                baseline_value=plain,
                higher_is_better=True,
                goal=">= 80 %",
                met=share >= 80,
                note=f"{n} queries at the flown action +-5 % of range: {counts}",
            )
        )
    return rows


def rows(quick: bool) -> list[BenchRow]:
    rng = np.random.default_rng(1)
    out: list[BenchRow] = []
    for n in SIZES:
        out += _size_rows(n, rng, quick)
    growth = _growth(quick)
    out.append(
        BenchRow(
            area="learner",
            name="action selection growth 1e3 -> 1e5",
            value=growth,
            unit="x",
            goal="< 1.5x",
            met=growth < 1.5,
            note="median at 1e5 / median at 1e3, timed alternately on the same states",
        )
    )
    n_q, n_more = (20, 20) if quick else (60, 200)
    for label, uniform in (("", False), (", uniform 8-D", True)):
        learner = _learner(10_000, seed=2, uniform=uniform)
        for seed, count, more, baseline in (
            (3, n_q, "", True),
            (11, n_more, f", {n_more} more states", False),
        ):
            q_rng = np.random.default_rng(seed)
            states = q_rng.uniform(-0.9, 0.9, (count, 6)) if uniform else _states(q_rng, count)
            share, p90, base_share = _quality(learner, states, baseline)
            out.append(
                BenchRow(
                    area="learner",
                    name=f"selection quality @ 1e4{label}{more}",
                    value=100 * share,
                    unit="% within 1%",
                    baseline="scipy NM" if baseline else "",
                    baseline_value=None if base_share is None else 100 * base_share,
                    higher_is_better=True,
                    goal=">= 95 %",
                    met=share >= 0.95,
                    note=f"{count} states; p90 gap {100 * p90:.2f} % of Q's range (41x41 grid)",
                )
            )
    learner = _learner(100_000, seed=4)
    n_add = 300 if quick else 2000
    s_new, a_new = _states(rng, n_add), rng.uniform(-1, 1, (n_add, 2))
    v_new = _q(s_new, a_new)
    t0 = time.perf_counter()
    for i in range(n_add):
        learner.add(s_new[i], a_new[i], v_new[i : i + 1])
    add_s = (time.perf_counter() - t0) / n_add
    rebuild = _times(lambda i: learner.lwr.rebuild(), 1 if quick else 3)
    out.append(
        BenchRow(
            area="learner",
            name="add one entry @ 1e5",
            value=add_s * 1e3,
            unit="ms",
            baseline="KD-tree rebuild",
            baseline_value=float(np.median(rebuild)) * 1e3,
            note=f"amortised over {n_add} single adds (buffer + periodic rebuild)",
        )
    )
    return out + _share_rows()
