"""`bench` rows of the Gymnasium environments (learner.envs): steps per second.

An environment step holds the sticks for the learner's 0.2 s decision period
(20 physics steps of 0.01 s) and returns the observation, the reward and its
terms. Measured on ``waypoint-x+7.0`` with a seeded random stick sequence,
best of a few whole episodes, against two baselines in the same run: the bare
simulator stepping the same sticks (``Airship.step`` 20 times a decision:
physics only, no task, no reward, no observation), and the step-by-step
headless flight the environment's return is tested against
(``learner.airship.practice.fly_sticks``: the task and the reward at every
physics step). The rates are given in wall time (the goal's) and in the
process's CPU time (what a shared machine's load does not take away), with the
load average of the run in the note.
"""

from __future__ import annotations

import os
import time

import numpy as np

from learner.airship.practice import fly_sticks
from learner.envs import AirshipEnv
from server.cli.benchmarks import BenchRow
from sim import Airship, AirshipParams, make_task, sticks_to_command

GOAL_STEPS_PER_S = 5000.0
TASK = "waypoint-x+7.0"


def _sticks(n: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(1000.0, 2000.0, (n, 3))


def _env_rate(actions: np.ndarray, repeats: int) -> tuple[float, float]:
    """(wall, CPU) steps per second, each the best of ``repeats`` episodes."""
    env = AirshipEnv(TASK)
    wall, cpu = float("inf"), float("inf")
    for _ in range(repeats):
        env.reset(seed=0)
        start, start_cpu = time.perf_counter(), time.process_time()
        for a in actions:
            env.step(a)
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return len(actions) / wall, len(actions) / max(cpu, 1e-9)


def _bare_rate(actions: np.ndarray, repeats: int) -> tuple[float, float]:
    """(wall, CPU) decisions per second of the bare simulator, best of ``repeats``."""
    p = AirshipParams()
    cmds = [sticks_to_command(a[0], a[1], a[2], p) for a in actions]
    wall, cpu = float("inf"), float("inf")
    for _ in range(repeats):
        ship = Airship(p)
        step = ship.step
        start, start_cpu = time.perf_counter(), time.process_time()
        for c in cmds:
            for _ in range(20):
                step(c)
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return len(actions) / wall, len(actions) / max(cpu, 1e-9)


def _flight_rate(actions: np.ndarray) -> float:
    def sticks(t: float, state: object, error: object) -> tuple[float, float, float]:
        return held[min(int(t / 0.2 + 1e-9), len(held) - 1)]

    held = [tuple(a) for a in actions]
    start = time.perf_counter()
    fly_sticks(make_task(TASK), sticks)
    return len(actions) / (time.perf_counter() - start)


def rows(quick: bool) -> list[BenchRow]:
    """Environment steps per second at 0.2 s, vs the bare simulator and the per-step flight."""
    n = round(make_task(TASK).duration_s / 0.2)
    actions = _sticks(n)
    repeats = 2 if quick else 5
    _env_rate(actions[:5], 1)  # compile and warm up
    env_rate, env_cpu = _env_rate(actions, repeats)
    bare_rate, bare_cpu = _bare_rate(actions, repeats)
    flight_rate = _flight_rate(actions)
    load = os.getloadavg()[0]
    what = (
        f"{TASK}, {n} steps of 0.2 s (one episode), seeded random sticks, best of "
        f"{repeats}, load average {load:.1f}"
    )
    return [
        BenchRow(
            "gym",
            "env steps/s at 0.2 s (AirshipEnv.step)",
            env_rate,
            "steps/s",
            baseline="bare Airship.step x20",
            baseline_value=bare_rate,
            higher_is_better=True,
            goal=f">= {GOAL_STEPS_PER_S:g} steps/s",
            met=env_rate >= GOAL_STEPS_PER_S,
            note=f"{what}; the bare simulator: physics only, no task or reward",
        ),
        BenchRow(
            "gym",
            "env steps/s at 0.2 s in CPU time (AirshipEnv.step)",
            env_cpu,
            "steps/s",
            baseline="bare Airship.step x20, CPU time",
            baseline_value=bare_cpu,
            higher_is_better=True,
            goal=f">= {GOAL_STEPS_PER_S:g} steps/s",
            met=env_cpu >= GOAL_STEPS_PER_S,
            note=f"{what}; steps per second of the process's CPU time",
        ),
        BenchRow(
            "gym",
            "env step vs the step-by-step flight (fly_sticks)",
            env_rate,
            "steps/s",
            baseline="fly_sticks",
            baseline_value=flight_rate,
            higher_is_better=True,
            goal="> fly_sticks",
            met=env_rate > flight_rate,
            note=f"{what}; fly_sticks: task and reward at every 0.01 s step",
        ),
    ]
