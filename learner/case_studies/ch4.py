"""Ch. 4: the UGV learns waypoint missions from the GNC expert's demonstrations.

Single action (Sec. 4.1.1): states (Δx, V) — the x-offset of the active
waypoint (m) and the forward speed (m/s) — action a = the mean duty cycle
applied to both tracks; reward Eq. (4.4), r = −(Δx² + 0.2 V²). The expert's
forward demonstrations (Fig. 4.3: (1,0) → (5,0) and (1,0) → (2.5,0)) are
learned once with α = 0.45, then mirrored for backward motion — every entry
(Δx, V, a) is added as (−Δx, −V, −a) with the same action value (the
dissertation mirrors Δx and a; our V is signed, so it is mirrored too) —
and sparsified at the weighted distance 0.001 (Fig. 4.4).

Multiple actions (Sec. 4.2): states (Δx_B, Δy_B, ΔV) — the waypoint offset in
the body frame (Eq. 4.5, as a proper rotation) and the speed error against
the guidance speed command V_c(Δx_B, Δy_B) of :class:`GNCExpert` — actions
(a_L, a_R); reward Eq. (4.6), r = −(Δx_B² + Δy_B² + ΔV²); 36 expert
demonstrations to 12 waypoints on circles of 0.4, 1 and 2 m (Fig. 4.16),
action replay (Fig. 4.15: 25 passes).

In both cases the learner then replaces the expert's Guidance–Controller with
greedy action selection (no exploration) on the dataset the demonstrations
produced — one dataset for every task, nothing tuned per task — and a
decision every 0.1 s. Learning is off during the tasks, so every task starts
from the same dataset.

Distances (Eqs. 3.1–3.2): the state weights are the reward's (as Sec. 4.1.1
says for sparsification); the action weight is 0.01 per duty² — see
:data:`ACTION_WEIGHT` for why it must be small.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from learner import LWRQ, ReplayReport, Transition, replay
from learner.case_studies.gnc import Controller, GNCExpert, WaypointRun, drive
from learner.case_studies.result import CaseResult, Figure, LinePanel, MapPanel, Series
from learner.lwr import OUTSIDE_HULL, REGRESSION, SINGULAR, TOO_FEW, VISITED
from sim.ugv import UGVState, body_frame_error

ALPHA = 0.45  # Secs. 4.1.1 and 4.2
#: not given in Ch. 4; the value of Sec. 3.5
GAMMA = 0.9
#: kernel bandwidth in weighted-distance units (Eq. 3.32); not given in Ch. 4
H = 0.3
SPARSIFY = 0.001  # Sec. 4.1.1
#: weight of a duty cycle (1 = 100 %) in Eq. (3.2). The demonstrations hold one
#: action per state, so the action values vary along the trajectories, not
#: across actions; with a large action weight, moving the candidate action
#: reaches entries of states nearer the goal and greedy selection "buys" their
#: better values — the vehicle stalls short of the first waypoint (0.1 and
#: 1.0 both stall at 0.42 m of 1 m). At 0.01 the neighbours are chosen by
#: state and the selection stays among the demonstrated actions.
ACTION_WEIGHT = 0.01
REACH_M = 0.1  # m: a waypoint counts as reached within this distance
CONTROL_PERIOD_S = 0.1

EXPERT = GNCExpert()

SINGLE_DEMOS = (((1.0, 0.0), (5.0, 0.0)), ((1.0, 0.0), (2.5, 0.0)))  # Fig. 4.3
SINGLE_TASKS = {  # Figs. 4.5–4.8
    "5 m forward": ((1.0, 0.0), (5.0, 0.0)),
    "3 m forward, back to 0": ((3.0, 0.0), (0.0, 0.0)),
    "8 m forward, back to 4 m": ((8.0, 0.0), (4.0, 0.0)),
}
CIRCLE_RADII_M = (0.4, 1.0, 2.0)  # Fig. 4.16
MULTI_TASKS = {  # Figs. 4.18–4.19, and one sequence outside the demonstrated square
    "triangle": ((1.0, 0.0), (1.0, 1.0), (0.0, 0.0)),
    "square": ((1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)),
    "outside (undemonstrated)": ((3.0, -2.0), (-1.0, -3.0), (-2.0, 2.0)),
}
REPLAY_PASSES = 25  # Fig. 4.15
REPLAY_TOL = 1e-4  # action values "settled": no change above this over a pass


# ------------------------------------------------------------------ features
def single_state(dx: ArrayLike, V: ArrayLike) -> NDArray[np.float64]:
    """(Δx, V) of Sec. 4.1.1, shape (..., 2)."""
    return np.stack([np.asarray(dx, dtype=float), np.asarray(V, dtype=float)], axis=-1)


def single_reward(s_next: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eq. (4.4): r = −(Δx² + 0.2 V²) of the state reached."""
    return -(s_next[..., 0] ** 2 + 0.2 * s_next[..., 1] ** 2)


def multi_state(
    dx_N: NDArray[np.float64],
    dy_N: NDArray[np.float64],
    theta: NDArray[np.float64],
    V: NDArray[np.float64],
) -> NDArray[np.float64]:
    """(Δx_B, Δy_B, ΔV) of Sec. 4.2: Eq. (4.5) and V − V_c(Δx_B, Δy_B), shape (..., 3)."""
    b = body_frame_error(dx_N, dy_N, theta)
    dV = np.asarray(V, dtype=float) - EXPERT.speed_command(b[..., 0], b[..., 1])
    return np.concatenate([b, dV[..., None]], axis=-1)


def multi_reward(s_next: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eq. (4.6): r = −(Δx_B² + Δy_B² + ΔV²) of the state reached."""
    return -np.sum(s_next**2, axis=-1)


@dataclass(frozen=True)
class Setup:
    """One learning set-up of Ch. 4: how a run becomes transitions and a state a duty pair."""

    state_weights: tuple[float, ...]
    action_dim: int
    states: Callable[[WaypointRun], tuple[NDArray[np.float64], NDArray[np.float64]]]
    reward: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    state_now: Callable[[UGVState, tuple[float, float]], NDArray[np.float64]]
    duty_of: Callable[[NDArray[np.float64]], tuple[float, float]]
    action_of: Callable[[WaypointRun], NDArray[np.float64]]

    def new_learner(self) -> LWRQ:
        return LWRQ(
            len(self.state_weights),
            self.action_dim,
            state_weights=self.state_weights,
            action_weights=ACTION_WEIGHT,
            h=H,
            alpha=ALPHA,
            gamma=GAMMA,
            action_low=-1.0,
            action_high=1.0,
            sparsify_distance=SPARSIFY,
            capacity=200_000,
            selector="quadratic",
        )

    def transitions(self, run: WaypointRun) -> list[Transition]:
        s, s_next = self.states(run)
        a, r = self.action_of(run), self.reward(s_next)
        return [Transition(s[i], a[i], float(r[i]), s_next[i]) for i in range(len(r))]

    def controller(self, learner: LWRQ) -> Controller:
        """The learner as the Guidance–Controller: greedy action (Sec. 3.2)."""

        def act(state: UGVState, waypoint: tuple[float, float]) -> tuple[float, float]:
            action, _ = learner.best_action(self.state_now(state, waypoint))
            return self.duty_of(action)

        return act


def _single_states(run: WaypointRun) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    off = run.offsets()
    return single_state(off[:, 0, 0], run.V[:-1]), single_state(off[:, 1, 0], run.V[1:])


def _multi_states(run: WaypointRun) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    off = run.offsets()
    before = multi_state(off[:, 0, 0], off[:, 0, 1], run.theta[:-1], run.V[:-1])
    after = multi_state(off[:, 1, 0], off[:, 1, 1], run.theta[1:], run.V[1:])
    return before, after


SINGLE = Setup(
    state_weights=(1.0, 0.2),  # Eq. (4.4)
    action_dim=1,
    states=_single_states,
    reward=single_reward,
    state_now=lambda st, wp: single_state(np.array(wp[0] - st.x), np.array(st.V)),
    duty_of=lambda a: (float(a[0]), float(a[0])),
    action_of=lambda run: run.duty.mean(axis=1, keepdims=True),
)
MULTI = Setup(
    state_weights=(1.0, 1.0, 1.0),  # Eq. (4.6)
    action_dim=2,
    states=_multi_states,
    reward=multi_reward,
    state_now=lambda st, wp: multi_state(
        np.array(wp[0] - st.x), np.array(wp[1] - st.y), np.array(st.theta), np.array(st.V)
    ),
    duty_of=lambda a: (float(a[0]), float(a[1])),
    action_of=lambda run: run.duty,
)


# ------------------------------------------------------------------ stages
def circle_waypoints(radii: Sequence[float] = CIRCLE_RADII_M) -> list[tuple[float, float]]:
    """12 waypoints evenly spaced on each circle around the start (Fig. 4.16)."""
    return [
        (r * math.cos(k * math.pi / 6), r * math.sin(k * math.pi / 6))
        for r in radii
        for k in range(12)
    ]


def demonstrate(
    waypoint_lists: Sequence[Sequence[tuple[float, float]]],
) -> list[WaypointRun]:
    """The expert's demonstrations (stage 1, first part)."""
    return [drive(EXPERT, wps, settle_s=1.0, period_s=CONTROL_PERIOD_S) for wps in waypoint_lists]


def learn_single(demos: Sequence[WaypointRun]) -> tuple[LWRQ, int]:
    """Sec. 4.1.1: one learning pass over the demonstrations, then the mirrored entries.

    Returns the learner and the raw dataset size (every demonstrated and
    mirrored transition, before sparsification)."""
    learner = SINGLE.new_learner()
    transitions = [SINGLE.transitions(run) for run in demos]
    replay(learner, transitions, lambda ts: np.zeros(len(ts)), tol=0.0, max_passes=1)
    states, actions, values = learner.states.copy(), learner.actions.copy(), learner.values.copy()
    learner.add(-states, -actions, values)
    return learner, 2 * sum(len(ts) for ts in transitions)


def learn_multi(demos: Sequence[WaypointRun], passes: int) -> tuple[LWRQ, ReplayReport, int]:
    """Sec. 4.2: the demonstrations learned with action replay (Fig. 4.15)."""
    learner = MULTI.new_learner()
    transitions = [MULTI.transitions(run) for run in demos]

    def value_of(ts: Sequence[Transition]) -> NDArray[np.float64]:
        return learner.predict(np.array([t.s for t in ts]), np.array([t.a for t in ts]))

    report = replay(learner, transitions, value_of, tol=REPLAY_TOL, max_passes=passes)
    return learner, report, sum(len(ts) for ts in transitions)


def fly(setup: Setup, learner: LWRQ, waypoints: Sequence[tuple[float, float]]) -> WaypointRun:
    """Stage 3 without learning: the learner flies the waypoints."""
    return drive(setup.controller(learner), waypoints, period_s=CONTROL_PERIOD_S, timeout_s=90.0)


def branch_shares(learner: LWRQ, seed: int, n: int = 2000) -> dict[str, float]:
    """Which Fig. 3.6 branch answers Q(s, a) at stored states with uniformly random actions
    (shares of ``n`` seeded draws): how much of the approximation is regression."""
    rng = np.random.default_rng(seed)
    rows = rng.integers(len(learner), size=n)
    actions = rng.uniform(-1.0, 1.0, size=(n, learner.action_dim))
    source = learner.explain(learner.states[rows], actions).source
    names = {
        REGRESSION: "regression",
        VISITED: "visited",
        TOO_FEW: "too_few",
        OUTSIDE_HULL: "outside_hull",
        SINGULAR: "singular",
    }
    return {name: round(float(np.mean(source == code)), 3) for code, name in names.items()}


def run_numbers(run: WaypointRun) -> dict:
    """Per-waypoint closest approach and reached flag, final error, duration, return."""
    return {
        "closest_m": [round(float(c), 4) for c in run.closest_m],
        "reached_within_0.1m": [bool(r) for r in run.reached],
        "final_error_m": round(run.final_error_m, 4),
        "max_closest_m": round(float(np.max(run.closest_m)), 4),
        "duration_s": round(float(run.t[-1]), 2),
    }


# ------------------------------------------------------------------ figures
def _xy_panel(title: str, runs: dict[str, WaypointRun]) -> LinePanel:
    series = [Series.of(name, r.x, r.y) for name, r in runs.items()]
    wps = next(iter(runs.values())).waypoints
    series.append(Series.of("waypoints", wps[:, 0], wps[:, 1], "k*"))
    return LinePanel(title, "x (m, north)", "y (m, east)", tuple(series), equal_aspect=True)


def _history_panels(runs: dict[str, WaypointRun], title: str) -> tuple[LinePanel, ...]:
    xs = tuple(Series.of(n, r.t, r.x) for n, r in runs.items())
    vs = tuple(Series.of(n, r.t, r.V) for n, r in runs.items())
    ds = tuple(
        Series.of(f"{n} {side}", r.t[:-1], r.duty[:, j] * 100, style)
        for n, r in runs.items()
        for j, (side, style) in enumerate((("left", "-"), ("right", "--")))
    )
    return (
        LinePanel(f"{title}: x", "t (s)", "x (m)", xs),
        LinePanel(f"{title}: speed", "t (s)", "V (m/s)", vs),
        LinePanel(f"{title}: duty", "t (s)", "duty (%)", ds),
    )


def _single_policy_map(learner: LWRQ) -> MapPanel:
    dx = np.linspace(-5.0, 5.0, 41)
    V = np.linspace(-0.35, 0.35, 15)
    best = np.array([[learner.best_action(single_state(x, v))[0][0] for x in dx] for v in V])
    return MapPanel(
        "greedy action a(Δx, V)",
        "Δx (m)",
        "V (m/s)",
        dx,
        V,
        best * 100,
        colorbar="mean duty (%)",
    )


def _single_value_map(learner: LWRQ) -> MapPanel:
    dx = np.linspace(-5.0, 5.0, 41)
    a = np.linspace(-1.0, 1.0, 21)
    V = 0.0
    grid = np.array([[learner.predict(single_state(x, V), [[u]])[0] for x in dx] for u in a])
    return MapPanel("action value Q(Δx, V = 0, a)", "Δx (m)", "a (% duty)", dx, a * 100, grid)


def _multi_policy_maps(learner: LWRQ) -> tuple[MapPanel, MapPanel]:
    """Greedy (a_L, a_R) over the body-frame offset at ΔV = 0."""
    g = np.linspace(-2.0, 2.0, 21)
    best = np.array(
        [[learner.best_action(np.array([x, y, 0.0]))[0] for x in g] for y in g]
    )  # (y, x, 2)

    def panel(j: int, side: str) -> MapPanel:
        title = f"greedy {side} duty at ΔV = 0"
        z = best[:, :, j] * 100
        return MapPanel(title, "Δx_B (m)", "Δy_B (m)", g, g, z, colorbar="duty (%)")

    return panel(0, "left"), panel(1, "right")


# ------------------------------------------------------------------ cases
def ch4_single_action(quick: bool, seed: int) -> CaseResult:
    """Sec. 4.1.1, Figs. 4.3–4.8 (``seed`` only draws the branch-share sample)."""
    t0 = time.perf_counter()
    demos = demonstrate(SINGLE_DEMOS)
    learner, raw = learn_single(demos)
    numbers: dict = {"dataset_raw": raw, "dataset_sparsified": len(learner), "tasks": {}}
    figures = [
        Figure(
            "demonstrations",
            "Expert demonstrations, 5 m and 2.5 m forward (Fig. 4.3)",
            _history_panels({f"to {d.waypoints[-1, 0]:g} m": d for d in demos}, "expert")[:2],
        )
    ]
    s_all = np.concatenate([SINGLE.states(d)[0] for d in demos])
    a_all = np.concatenate([SINGLE.action_of(d)[:, 0] for d in demos])
    figures.append(
        Figure(
            "dataset",
            "Raw (with mirror) and sparsified dataset in (Δx, V, a) (Fig. 4.4)",
            (
                LinePanel(
                    "Δx–V",
                    "Δx (m)",
                    "V (m/s)",
                    (
                        Series.of(
                            "raw",
                            np.r_[s_all[:, 0], -s_all[:, 0]],
                            np.r_[s_all[:, 1], -s_all[:, 1]],
                            "r.",
                        ),
                        Series.of("sparsified", learner.states[:, 0], learner.states[:, 1], "g."),
                    ),
                ),
                LinePanel(
                    "Δx–a",
                    "Δx (m)",
                    "a (% duty)",
                    (
                        Series.of(
                            "raw",
                            np.r_[s_all[:, 0], -s_all[:, 0]],
                            np.r_[a_all, -a_all] * 100,
                            "r.",
                        ),
                        Series.of(
                            "sparsified", learner.states[:, 0], learner.actions[:, 0] * 100, "g."
                        ),
                    ),
                ),
            ),
        )
    )
    for name, wps in SINGLE_TASKS.items():
        run = fly(SINGLE, learner, wps)
        numbers["tasks"][name] = run_numbers(run)
        runs = {"learner": run}
        if name == "5 m forward":
            expert = drive(EXPERT, wps, period_s=CONTROL_PERIOD_S)
            numbers["tasks"][name]["expert_duration_s"] = round(float(expert.t[-1]), 2)
            runs = {"expert": expert, "learner": run}
        figures.append(
            Figure(
                f"task-{_slug(name)}",
                f"Learner: {name} (Figs. 4.5–4.8)",
                _history_panels(runs, name),
            )
        )
    if not quick:
        figures.append(
            Figure(
                "maps",
                "Greedy policy and action values of the demonstration dataset",
                (_single_policy_map(learner), _single_value_map(learner)),
            )
        )
    numbers["all_waypoints_reached"] = all(
        all(t["reached_within_0.1m"]) for t in numbers["tasks"].values()
    )
    numbers["run_time_s"] = round(time.perf_counter() - t0, 2)
    numbers["fig_3_6_branch_shares"] = branch_shares(learner, seed)
    five = numbers["tasks"]["5 m forward"]
    notes = [
        f"One dataset for all three tasks; state weights (1, 0.2) from Eq. (4.4), action weight "
        f"{ACTION_WEIGHT}, h = {H}, γ = {GAMMA} (γ and h are not given in Ch. 4).",
        f"5 m task: learner {five['duration_s']} s, expert {five['expert_duration_s']} s "
        "(the dissertation's learner arrives later than its expert, Fig. 4.5).",
        "The expert's approach speed has a floor of 0.1 m/s (duty ≈ 46 %). Without it the "
        "last centimetres are demonstrated at duties just above the 30 % deadband; with "
        "h = 0.1 or 0.5 the learner then picked duties inside the deadband and stopped 0.18 m "
        "short of the first waypoint (with h = 0.3 it also reaches every waypoint without it).",
        "Fig. 3.6 branches for random actions at stored states: "
        f"{numbers['fig_3_6_branch_shares']} — the demonstrations lie on curves in "
        "state–action space, so most queries fall back to the nearest entry and the learner "
        "acts close to a nearest-neighbour imitation of the expert.",
    ]
    return CaseResult("ch4-single-action", numbers, notes, figures)


def ch4_multi_action(quick: bool, seed: int) -> CaseResult:
    """Sec. 4.2.1, Figs. 4.15–4.19 (``seed`` only draws the branch-share sample)."""
    t0 = time.perf_counter()
    demos = demonstrate([[wp] for wp in circle_waypoints()])
    learner, report, raw = learn_multi(demos, passes=2 if quick else REPLAY_PASSES)
    numbers: dict = {
        "dataset_raw": raw,
        "dataset_sparsified": len(learner),
        "replay_passes": report.passes,
        "replay_settled": report.settled,
        "replay_first_change_max": round(
            float(np.max(np.abs(report.history[1] - report.history[0]))), 6
        )
        if report.passes > 1
        else None,
        "replay_last_change_max": round(
            float(np.max(np.abs(report.history[-1] - report.history[-2]))), 6
        )
        if report.passes > 1
        else None,
        "tasks": {},
    }
    figures = [
        Figure(
            "demonstrations",
            "Expert demonstrations to 12 waypoints on circles of 0.4, 1 and 2 m (Figs. 4.16–4.17)",
            (
                LinePanel(
                    "trajectories",
                    "x (m)",
                    "y (m)",
                    tuple(Series.of("", d.x, d.y, "-") for d in demos),
                    equal_aspect=True,
                ),
                LinePanel(
                    "sparsified dataset (body frame)",
                    "Δx_B (m)",
                    "Δy_B (m)",
                    (Series.of("entries", learner.states[:, 0], learner.states[:, 1], "g."),),
                    equal_aspect=True,
                ),
            ),
        ),
    ]
    picks = np.linspace(0, report.history.shape[1] - 1, 10).round().astype(int)
    passes = np.arange(1, report.passes + 1)
    figures.append(
        Figure(
            "action-replay",
            "Action values of 10 demonstrated pairs over the replay passes (Fig. 4.15)",
            (
                LinePanel(
                    "",
                    "pass",
                    "Q(s, a)",
                    tuple(
                        Series.of(f"pair {i}", passes, report.history[:, i], "-o") for i in picks
                    ),
                ),
            ),
        )
    )
    for name, wps in MULTI_TASKS.items():
        run = fly(MULTI, learner, wps)
        numbers["tasks"][name] = run_numbers(run)
        figures.append(
            Figure(
                f"task-{_slug(name)}",
                f"Learner: {name} (Figs. 4.18–4.19)",
                (
                    _xy_panel("trajectory", {"learner": run}),
                    *_history_panels({"learner": run}, name)[1:],
                ),
            )
        )
    if not quick:
        figures.append(
            Figure(
                "policy-maps",
                "Greedy duties of the replayed demonstration dataset",
                _multi_policy_maps(learner),
            )
        )
    numbers["demonstrated_shapes_reached"] = all(
        all(numbers["tasks"][n]["reached_within_0.1m"]) for n in ("triangle", "square")
    )
    numbers["run_time_s"] = round(time.perf_counter() - t0, 2)
    numbers["fig_3_6_branch_shares"] = branch_shares(learner, seed)
    outside = numbers["tasks"]["outside (undemonstrated)"]
    settle = {n: t["final_error_m"] for n, t in numbers["tasks"].items()}
    notes = [
        f"State weights (1, 1, 1) from Eq. (4.6), action weights {ACTION_WEIGHT}, h = {H}, "
        f"γ = {GAMMA}; two-action quadratic selection (Sec. 3.2.1). h = 0.1 made action "
        "replay diverge (values growing without bound over the passes); h = 0.3 settles.",
        "Undemonstrated sequence (3, −2) → (−1, −3) → (−2, 2) lies outside the square with "
        "legs of 3.6, 4.1 and 5.1 m, longer than the 2 m demonstration radius: closest "
        f"approaches {outside['closest_m']} m (reached: {outside['reached_within_0.1m']}). "
        "Beyond 2 m the body-frame state has no neighbours at its distance, so the nearest "
        "entries (the 2 m circle at the same bearing) answer, and their turn-then-cruise "
        "actions stay right until the vehicle enters the demonstrated disc.",
        "After the last waypoint the learner does not hold still as the expert does (stop "
        f"radius): distance to it 3 s later {settle} m.",
        f"Fig. 3.6 branches for random actions at stored states: "
        f"{numbers['fig_3_6_branch_shares']} (see the single-action note).",
    ]
    return CaseResult("ch4-multi-action", numbers, notes, figures)


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name.lower()).strip("-").replace("--", "-")
