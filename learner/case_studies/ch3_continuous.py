"""Sec. 3.5.3: continuous states and actions with :class:`learner.LWRQ` (Figs. 3.19–3.41).

The world of Sec. 3.5 (:mod:`learner.case_studies.ch3_worlds`) with the state
s (δ units) and the duty cycle left continuous; r = −|s| (Eq. 3.37 on the
continuous state), α = 0.2, γ = 0.9, ε = 0.4 with uniformly random duties.
Three timing variants (decision period / duty held): 0.1 s / 0.1 s
(Sec. 3.5.3.1), 0.3 s / 0.3 s (3.5.3.2), 0.3 s / first 0.1 s (3.5.3.3), each
with two kernel bandwidths.

Distances (Eqs. 3.1–3.2): state weight 1 per δ², action weight 1 per duty²
(100 % duty counts as 1 δ): a heavier action weight lets the nearest entries
of other states win the selection, the effect described at
:data:`learner.case_studies.ch4.ACTION_WEIGHT` (README, "measured"). The dissertation's
h = 5 × 10⁻⁶ belongs to its own (unstated) scaling; ours are
:data:`BANDWIDTHS` in these weighted units.
Episodes (demonstrations, exploration, missions) last :data:`EPISODE_S`
whatever the decision period, so the 0.1 s variant gets three times the moves.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from learner import LWRQ, Episode, demonstrate, explore, mission, replay
from learner.case_studies.ch3_tabular import DEMO_STARTS, EXPLORATION_MOVES
from learner.case_studies.ch3_worlds import S_MAX, UGVWorld, delta_s, demo_duty, reward
from learner.case_studies.result import CaseResult, Figure, LinePanel, MapPanel, Series

ALPHA, GAMMA, EPSILON = 0.2, 0.9, 0.4  # Sec. 3.5.1, kept in Sec. 3.5.3
STATE_WEIGHT, ACTION_WEIGHT = 1.0, 1.0  # 1 δ ≡ 100 % duty
BANDWIDTHS = {"h=0.5": 0.5, "h=5": 5.0}  # a narrow and a wide kernel (Figs. 3.40–3.41)
EPISODE_S = 3.0  # s per demonstration, exploration episode and mission
#: (name, decision period s, duty held s): Secs. 3.5.3.1, 3.5.3.2, 3.5.3.3
VARIANTS = (("hold-0.1s", 0.1, 0.1), ("hold-0.3s", 0.3, 0.3), ("pulse-0.1s-every-0.3s", 0.3, 0.1))
DEMONSTRATED_TARGET = 4.0  # δ, Figs. 3.24, 3.31, 3.38
UNDEMONSTRATED_TARGET = 7.0  # δ, beyond both demonstrations (Figs. 3.25, 3.32, 3.39)


def new_learner(h: float) -> LWRQ:
    return LWRQ(
        1,
        1,
        state_weights=STATE_WEIGHT,
        action_weights=ACTION_WEIGHT,
        h=h,
        alpha=ALPHA,
        gamma=GAMMA,
        action_low=-1.0,
        action_high=1.0,
        sparsify_distance=0.01,
        capacity=50_000,
        selector="quadratic",
    )


def env_of(world: UGVWorld) -> Callable[[NDArray[np.float64]], tuple[float, NDArray[np.float64]]]:
    """The stage runners' env_step: duty (1,) → (r, s (1,))."""

    def env_step(action: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        s = world.step(float(np.clip(np.asarray(action).reshape(-1)[0], -1.0, 1.0)))
        return reward(s), np.array([s])

    return env_step


def value_map(learner: LWRQ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Q over s ∈ [−8, 8] δ × duty, and the greedy duty per state (Figs. 3.20–3.23)."""
    s = np.linspace(-S_MAX, S_MAX, 33)
    duty = np.linspace(-1.0, 1.0, 21)
    ss, dd = np.meshgrid(s, duty)
    q = learner.predict(ss.reshape(-1, 1), dd.reshape(-1, 1)).reshape(ss.shape)
    best = np.array([learner.best_action([x])[0][0] for x in s])
    return s, duty, q, best


@dataclass
class VariantRun:
    """One timing variant × bandwidth: its numbers, value maps per snapshot, the missions
    (keyed by policy name and start state) and the demonstrations."""

    numbers: dict
    maps: list[tuple[int, tuple[NDArray, NDArray, NDArray, NDArray]]]
    missions: dict[tuple[str, float], Episode]
    demos: list[Episode]


def run_variant(
    period_s: float, pulse_s: float, h: float, seed: int, snapshots: Sequence[int]
) -> VariantRun:
    """Stages 1–3 for one timing variant and bandwidth."""
    world = UGVWorld(period_s=period_s, pulse_s=pulse_s)
    env = env_of(world)
    moves = round(EPISODE_S / period_s)
    learner = new_learner(h)
    demos = []
    for s0 in DEMO_STARTS:
        world.reset(s0)
        demos.append(demonstrate(env, np.array([s0]), moves, lambda s: [demo_duty(float(s[0]))]))
    replay(
        learner, [d.transitions for d in demos], lambda ts: np.zeros(len(ts)), tol=0.0, max_passes=1
    )
    rng = np.random.default_rng(seed)
    out: dict = {"dataset": {}, "returns": {}, "final_error_delta": {}}
    maps: list = []
    missions: dict[tuple[str, float], Episode] = {}
    for target in (DEMONSTRATED_TARGET, UNDEMONSTRATED_TARGET):
        world.reset(target)
        missions[("demonstration", target)] = demonstrate(
            env, np.array([target]), moves, lambda s: [demo_duty(float(s[0]))]
        )
    done = 0
    for n in (0, *sorted(snapshots)):
        while done < n:
            s0 = float(rng.uniform(-S_MAX, S_MAX))
            world.reset(s0)
            explore(learner, env, np.array([s0]), moves, epsilon=EPSILON, rng=rng)
            done += moves
        out["dataset"][str(n)] = len(learner)
        maps.append((n, value_map(learner)))
        for target in (DEMONSTRATED_TARGET, UNDEMONSTRATED_TARGET):
            world.reset(target)
            missions[(f"{n} exploration moves", target)] = mission(
                learner, env, np.array([target]), moves, learn=False
            )
    for (name, target), ep in missions.items():
        key = f"s0={target:+g}"
        out["returns"].setdefault(key, {})[name] = round(ep.ret, 3)
        out["final_error_delta"].setdefault(key, {})[name] = round(
            abs(float(ep.transitions[-1].s_next[0])), 3
        )
    return VariantRun(out, maps, missions, demos)


def ch3_continuous_action(quick: bool, seed: int) -> CaseResult:
    """Sec. 3.5.3 (Figs. 3.19–3.41): the three timing variants × two bandwidths."""
    t0 = time.perf_counter()
    snapshots = (50,) if quick else EXPLORATION_MOVES
    result = CaseResult("ch3-continuous-action")
    discrete_policy = np.array([delta_s(d) for d in np.linspace(-1, 1, 21)])
    for vname, period, pulse in VARIANTS:
        for hname, h in BANDWIDTHS.items():
            if quick and hname != next(iter(BANDWIDTHS)):
                continue
            name = f"{vname}-{hname}"
            run = run_variant(period, pulse, h, seed, snapshots)
            out, maps, missions, demos = run.numbers, run.maps, run.missions, run.demos
            result.numbers[name] = out
            panels: list = []
            for n, (s, duty, q, best) in maps:
                panels.append(
                    MapPanel(
                        f"after {n} exploration moves",
                        "s (δ)",
                        "duty (%)",
                        s,
                        duty * 100,
                        q,
                        (
                            Series.of("greedy", s, best * 100, "w.-"),
                            Series.of(
                                "discrete policy (Fig. 3.14)",
                                discrete_policy,
                                np.linspace(-100, 100, 21),
                                "r--",
                            ),
                        ),
                    )
                )
            result.figures.append(
                Figure(f"{name}-maps", f"Action value and policy, {vname}, {hname}", tuple(panels))
            )
            lines = []
            for target in (DEMONSTRATED_TARGET, UNDEMONSTRATED_TARGET):
                series = []
                for (mname, tg), ep in missions.items():
                    if tg != target:
                        continue
                    states = [tg] + [float(t.s_next[0]) for t in ep.transitions]
                    tt = np.arange(len(states)) * period
                    series.append(Series.of(f"{mname} ({ep.ret:.1f})", tt, states))
                lines.append(
                    LinePanel(f"target s0 = {target:+g} δ", "t (s)", "s (δ)", tuple(series))
                )
            demo_series = tuple(
                Series.of(
                    f"demo from {d.transitions[0].s[0]:+g}",
                    np.arange(len(d.transitions) + 1) * period,
                    [d.transitions[0].s[0]] + [t.s_next[0] for t in d.transitions],
                )
                for d in demos
            )
            lines.append(LinePanel("demonstrations", "t (s)", "s (δ)", demo_series))
            result.figures.append(
                Figure(f"{name}-missions", f"Missions, {vname}, {hname}", tuple(lines))
            )
    result.numbers["run_time_s"] = round(time.perf_counter() - t0, 2)
    result.notes.extend(_notes(result.numbers))
    return result


def _notes(numbers: dict) -> list[str]:
    notes = []
    for name, out in numbers.items():
        if not isinstance(out, dict):
            continue
        demo = out["returns"][f"s0={DEMONSTRATED_TARGET:+g}"]
        und = out["returns"][f"s0={UNDEMONSTRATED_TARGET:+g}"]
        best_d = max((k for k in demo if k != "demonstration"), key=lambda k: demo[k])
        best_u = max((k for k in und if k != "demonstration"), key=lambda k: und[k])
        notes.append(
            f"{name}: demonstrated target: pilot {demo['demonstration']}, best policy "
            f"'{best_d}' {demo[best_d]}; undemonstrated target: pilot {und['demonstration']}, "
            f"best '{best_u}' {und[best_u]}."
        )
    pulse = [numbers.get(f"pulse-0.1s-every-0.3s-{h}", {}) for h in BANDWIDTHS]
    last = f"{max(EXPLORATION_MOVES)} exploration moves"
    if all(last in p.get("returns", {}).get("s0=+4", {}) for p in pulse):
        narrow, wide = (p["returns"] for p in pulse)
        d, u = narrow["s0=+4"], narrow["s0=+7"]
        beats = d[last] > d["demonstration"] and u[last] > u["demonstration"]
        wide_d = wide["s0=+4"][last]
        notes.append(
            "Against Sec. 3.5.3: as there, holding the duty (0.1 s or 0.3 s) leaves the speed as a "
            "hidden state and the explored policies do not converge (returns go up and down with "
            "the number of moves). With the 0.1 s pulse every 0.3 s, after "
            f"{last} with the narrow kernel: {d[last]} (pilot {d['demonstration']}) on the "
            f"demonstrated target, {u[last]} (pilot {u['demonstration']}) on the undemonstrated "
            f"one — {'both better than' if beats else 'not both better than'} the pilot "
            "(Figs. 3.38–3.39: better). The wide kernel gives "
            f"{wide_d} on the demonstrated target, "
            f"{'worse' if wide_d < d[last] else 'not worse'} than the narrow one (Fig. 3.40: "
            "worse). These returns move by a few units when the learner's selection code "
            "changes (between learner commits the narrow-vs-wide order on the demonstrated "
            "target flipped); the held-versus-pulsed contrast did not. Unlike "
            "Figs. 3.24 and 3.31, our demonstration-only policy flies exactly like the pilot: "
            "the two demonstrations leave fewer than k = 20 entries, so every query falls back "
            "to the nearest entry (Fig. 3.6), whose action is the pilot's."
        )
    return notes
