"""The ``baselines`` case of `airship-studio reproduce`: the learner against standard methods.

Every policy flies the same Gymnasium environments (``learner.envs``: the
project's simulator, tasks and reward) on :data:`TASKS`; every number is a
whole-task return (Eq. 2.1 over the task's full duration), against the
synthetic pilot that demonstrated the task flying the same whole task with the
same seed (``sim.fly``, as ``ch6-practice``). Each policy is one entry of
:data:`BASELINES`: a function ``(context, task id) -> Curve``, the greedy
whole-task return after a number of simulator steps (0.2 s decisions) of
training; a policy that needs none (behaviour cloning, the imitation learner, a
hand-tuned controller) has one point at 0 steps.

- ``bc``: k-NN behaviour cloning from the bundled demonstrations
  (:class:`learner.baselines.BehaviourCloning`);
- ``sac``, ``sac-demos``: SAC (stable-baselines3, ``pip install '.[baselines]'``)
  from scratch and with the demonstrations in its replay buffer, evaluated
  greedily at :data:`EVAL_AT` steps up to the task's budget (:data:`SAC_STEPS`);
- ``learner``, ``learner-practice``: the project's learner trained on the bundled
  demonstrations, and after :data:`PRACTICE_FLIGHTS` practice flights
  (:func:`learner.airship.practice.practise`; its steps are those of every flight
  it flew, each at most the task's duration);
- ``controller``: the tuned feedback controller (``sim.controller``, the task
  family's shipped gains), the control engineer's reference line.

Without the extra installed the SAC entries are
``null``, with a note. ``AIRSHIP_STUDIO_BASELINES`` (``name,name,...``) runs only some policies and
``AIRSHIP_STUDIO_SAC_STEPS`` (``task:steps,...``, 0 = not run) sets SAC's budget,
for a machine that cannot afford all of it.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from learner.airship import AirshipLearner, Demonstration
from learner.baselines import (
    BehaviourCloning,
    LearnerPolicy,
    Steps,
    StickPathPolicy,
    demonstration_steps,
    run_episode,
)
from learner.case_studies import CaseResult, Figure, LinePanel, Series
from learner.envs import AirshipEnv
from sim.controller import FeedbackController, family, family_gains

#: the tasks (the demonstrated waypoints of ch6-demonstrated and the 3D mission)
TASKS = ("waypoint-x+7.0", "waypoint-z-1.0", "waypoint-psi-45", "mission-3d")
#: SAC's training steps per task
SAC_STEPS = {
    "waypoint-x+7.0": 10_000,
    "waypoint-z-1.0": 100_000,
    "waypoint-psi-45": 10_000,
    "mission-3d": 10_000,
}
#: the step counts after which SAC's greedy policy is evaluated
EVAL_AT = (1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000)
#: the learner's practice flights per task
PRACTICE_FLIGHTS = 10


@dataclass
class Curve:
    """Greedy whole-task return ``returns[i]`` after ``steps[i]`` simulator steps of
    training (0.2 s each); ``wall_s`` the run's wall time; ``extra`` JSON-able details."""

    steps: list[int]
    returns: list[float]
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Context:
    """What the policies share: the demonstrations, their environment steps, the seed,
    ``quick`` and the trained learner (trained once, on first use)."""

    demos: list[Demonstration]
    seed: int
    quick: bool

    @cached_property
    def steps(self) -> Steps:
        return demonstration_steps(self.demos)

    @cached_property
    def learner(self) -> AirshipLearner:
        trained = AirshipLearner()
        trained.train(self.demos)
        return trained

    def task(self, task_id: str) -> Any:
        """The task (``quick``: its first 20 s)."""
        from dataclasses import replace

        from sim import make_task

        task = make_task(task_id)
        return replace(task, duration_s=20.0) if self.quick else task


def fixed_policy(make: Callable[[Context, Any], Any]) -> Callable[[Context, str], Curve]:
    """A baseline for a policy that needs no simulator steps: ``make(context, task)`` → a
    policy (``learner.baselines.Policy``), flown once."""

    def baseline(ctx: Context, task_id: str) -> Curve:
        wall = time.perf_counter()
        task = ctx.task(task_id)
        episode = run_episode(AirshipEnv(task), make(ctx, task), seed=ctx.seed)
        return Curve(
            [0],
            [episode.return_],
            time.perf_counter() - wall,
            {"reached": episode.reached, "left_hangar": episode.terminated},
        )

    return baseline


def _sac(with_demos: bool) -> Callable[[Context, str], Curve]:
    def baseline(ctx: Context, task_id: str) -> Curve:
        from learner.baselines.sac import train_sac

        budget = 300 if ctx.quick else sac_steps()[task_id]
        name = "sac-demos" if with_demos else "sac"
        wall = time.perf_counter()

        def progress(steps: int, return_: float) -> None:  # a long run's progress, on stderr
            print(
                f"{task_id} {name}: greedy return {return_:.1f} after {steps} steps "
                f"({time.perf_counter() - wall:.0f} s)",
                file=sys.stderr,
                flush=True,
            )

        result = train_sac(
            ctx.task(task_id),
            budget,
            EVAL_AT if not ctx.quick else (150, 300),
            seed=ctx.seed,
            demos=ctx.steps if with_demos else None,
            progress=progress,
        )
        return Curve(result.steps, result.returns, result.wall_s)

    return baseline


def _practice(ctx: Context, task_id: str) -> Curve:
    from learner.airship.practice import PracticeParams, practise

    wall = time.perf_counter()
    task = ctx.task(task_id)
    flights = 2 if ctx.quick else PRACTICE_FLIGHTS
    _, result = practise(ctx.learner, task, PracticeParams(flights=flights, seed=ctx.seed))
    per_flight = round(task.duration_s / AirshipEnv(task).decision_period_s)
    flown, steps = 1, []  # the imitation flight, then each practice flight and its trial
    before = [result.imitation_return, *result.curve[:-1]]
    for practice, greedy in zip(result.practice_returns, before, strict=True):
        flown += 2 if practice > greedy else 1
        steps.append(flown * per_flight)
    return Curve(
        [per_flight, *steps],
        [result.imitation_return, *result.curve],
        time.perf_counter() - wall,
        {"final": result.final, "flights": flights},
    )


#: policy name → its baseline; add a policy by adding one entry
BASELINES: dict[str, Callable[[Context, str], Curve]] = {
    "bc": fixed_policy(lambda ctx, task: BehaviourCloning(ctx.steps)),
    "sac": _sac(with_demos=False),
    "sac-demos": _sac(with_demos=True),
    "learner": fixed_policy(lambda ctx, task: LearnerPolicy(ctx.learner)),
    "learner-practice": _practice,
    "controller": fixed_policy(
        lambda ctx, task: StickPathPolicy(
            lambda: FeedbackController(family_gains(family(task)), task=task)
        )
    ),
}
#: how each policy is drawn: matplotlib format
STYLES = {
    "bc": "g-s",
    "sac": "m-o",
    "sac-demos": "c-o",
    "learner": "b-^",
    "learner-practice": "b-.",
    "controller": "k--",
}


def chosen() -> list[str]:
    """The policies to run (Without the extra installed the SAC entries are
    ``null``, with a note. ``AIRSHIP_STUDIO_BASELINES``, default all); ValueError naming an
        unknown one."""
    text = os.environ.get("AIRSHIP_STUDIO_BASELINES", "")
    names = [n.strip() for n in text.split(",") if n.strip()] or list(BASELINES)
    unknown = [n for n in names if n not in BASELINES]
    if unknown:
        raise ValueError(f"AIRSHIP_STUDIO_BASELINES: unknown {unknown}; known {list(BASELINES)}")
    return names


def sac_steps() -> dict[str, int]:
    """SAC's budget per task: :data:`SAC_STEPS` overridden by ``AIRSHIP_STUDIO_SAC_STEPS``."""
    plan = dict(SAC_STEPS)
    for item in os.environ.get("AIRSHIP_STUDIO_SAC_STEPS", "").split(","):
        if item.strip():
            task_id, _, steps = item.strip().rpartition(":")
            if task_id not in plan or not steps.isdigit():
                raise ValueError(
                    f"AIRSHIP_STUDIO_SAC_STEPS: {item!r} is not task:steps "
                    f"with a task of {list(plan)}"
                )
            plan[task_id] = int(steps)
    return plan


def sac_installed() -> bool:
    """Whether the optional extra (torch, stable-baselines3) is installed."""
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("torch", "stable_baselines3"))


def _pilot_return(task: Any, task_id: str, seed: int) -> float:
    from server.cli.reproduce_practice import pilot_seed
    from sim import fly

    return fly(task, seed=pilot_seed(task_id, seed) if task_id != "mission-3d" else seed).return_


def task_figure(task_id: str, numbers: dict[str, Any], span: float) -> Figure:
    """The figure of one task from its ``summary.json`` rows (``numbers``: the pilot's
    return and a row or ``null`` per policy): each policy's return against its steps
    (a policy without training steps a level line over ``[1, span]`` steps), the pilot's
    return a line; log x, symlog y only when the returns span decades."""
    series = []
    for name in (n for n in BASELINES if numbers.get(n)):
        row = numbers[name]
        if len(row["steps"]) == 1:  # no training steps: a level line across the plot
            series.append(
                Series.of(
                    f"{name} (no simulator steps)",
                    [1.0, span],
                    np.full(2, row["returns"][0]),
                    STYLES.get(name, "-")[0] + "--",
                )
            )
        else:
            x = np.maximum(np.asarray(row["steps"], float), 1.0)
            series.append(Series.of(name, x, row["returns"], STYLES.get(name, "-o")))
    pilot = numbers["pilot_return"]
    series.append(Series.of("pilot", [1.0, span], np.full(2, pilot), "k-"))
    values = np.abs(np.concatenate([line.y for line in series]))
    decades = values.max() > 10.0 * max(values.min(), 1e-9)  # symlog only over decades
    return Figure(
        f"returns-{task_id}",
        f"{task_id}: whole-task return against simulator steps of training (0.2 s each)",
        (
            LinePanel(
                "whole-task return",
                "simulator steps (0.2 s)",
                "whole-task return",
                tuple(series),
                log_x=True,
                symlog_y=bool(decades),
            ),
        ),
    )


def baselines(quick: bool, seed: int) -> CaseResult:
    """The case of the module docstring (``quick``: 20 s of one task, short runs)."""
    from server.cli.reproduce_ch6 import _demos

    res = CaseResult("baselines")
    names = chosen()
    plan = sac_steps()
    ctx = Context(_demos(), seed, quick)
    for task_id in TASKS[:1] if quick else TASKS:
        task = ctx.task(task_id)
        pilot = _pilot_return(task, task_id, seed)
        numbers: dict[str, Any] = {"pilot_return": pilot}
        for name in names:
            if name.startswith("sac") and (
                not sac_installed() or (not quick and plan[task_id] <= 0)
            ):
                numbers[name] = None
                continue
            curve = BASELINES[name](ctx, task_id)
            numbers[name] = {
                "steps": curve.steps,
                "returns": curve.returns,
                "final_return": curve.returns[-1],
                "best_return": max(curve.returns),
                "wall_s": curve.wall_s,
                **curve.extra,
            }
            res.notes.append(
                f"{task_id} {name}: final {curve.returns[-1]:.1f}, best "
                f"{max(curve.returns):.1f} after {curve.steps[-1]} steps "
                f"({curve.wall_s:.0f} s; pilot {pilot:.1f})"
            )
        res.numbers[task_id] = numbers
        res.figures.append(task_figure(task_id, numbers, max(max(plan.values()), 10_000)))
    if not sac_installed():
        res.notes.append("sac, sac-demos: not run (pip install '.[baselines]')")
    res.numbers["seed"] = seed
    res.numbers["sac_steps"] = plan
    res.numbers["practice_flights"] = 2 if quick else PRACTICE_FLIGHTS
    return res


def merged_rows(summaries: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per task, the rows of several runs' ``summary.json`` (each the whole file): a
    policy's row from the last summary where it is not ``null``; ValueError if the
    summaries disagree on a task's pilot return (different seeds or trees)."""
    tasks: dict[str, dict[str, Any]] = {}
    for summary in summaries:
        numbers = summary["cases"]["baselines"]["numbers"]
        for task_id in (t for t in TASKS if t in numbers):
            rows = tasks.setdefault(task_id, {"pilot_return": numbers[task_id]["pilot_return"]})
            if abs(rows["pilot_return"] - numbers[task_id]["pilot_return"]) > 1e-6:
                raise ValueError(f"{task_id}: the summaries' pilot returns differ")
            rows.update({n: r for n, r in numbers[task_id].items() if n in BASELINES and r})
    return tasks


def main(argv: list[str] | None = None) -> None:
    """``python -m server.cli.reproduce_baselines --out DIR SUMMARY.json ...``: one figure
    per task, ``baselines-<task>.png``, from the rows of several runs (:func:`merged_rows`;
    e.g. each SAC run's and one run of the other policies)."""
    import argparse
    import json
    from pathlib import Path

    from server.cli.reproduce import draw

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("summaries", nargs="+", type=Path, help="summary.json files, in order")
    parser.add_argument("--out", type=Path, required=True, help="folder of the figures")
    args = parser.parse_args(argv)
    tasks = merged_rows([json.loads(p.read_text()) for p in args.summaries])
    steps = [
        s
        for rows in tasks.values()
        for r in rows.values()
        if isinstance(r, dict)
        for s in r["steps"]
    ]
    span = float(max([10_000, *steps]))
    args.out.mkdir(parents=True, exist_ok=True)
    for task_id, rows in tasks.items():
        draw(task_figure(task_id, rows, span), args.out / f"baselines-{task_id}.png")


if __name__ == "__main__":
    main()
