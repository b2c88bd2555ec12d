"""Bench rows of the training area.

- ``train bundled set``: wall time of :func:`server.learning.training.train` on every
  bundled pilot demonstration (``recordings/demo-*``; ``--quick``: four of
  them), default parameters (returns-to-go values), reading the recordings
  included. Goal ≤ 5 s. Baseline, same run and data: the same training with
  ``q-learning`` values (action replay until the values settle, Ch. 4.2);
  ratio = baseline / value. ``--quick``: at most two replay sweeps.
- ``decision latency``: one decision of the learner (both units' action
  selection, Sec. 3.2, plus the mission-stage Q-update) during a mission
  (waypoint x = 7 m), median and p99. Baseline: the quadratic selector's
  ``best_action`` at the same states; ratio = baseline / value. Goal ≤ 10 ms
  (half an RC frame; the decision period is 200 ms).
- ``mission speed``: sim seconds per wall second of that mission (physics,
  learner, MCAP recording; the mission flies each decision's held sticks as one
  block, ``FlightSession.advance``); baseline the synthetic pilot flying the
  same task through the same session and recorder (a step at a time,
  ``FlightSession.step``: its sticks change every 20 ms); ratio = value / baseline.
- ``practice``: wall time of :func:`learner.airship.practice.practise`, 30
  practice flights of waypoint x = 7 m (``--quick``: 2) by the trained
  learner, greedy and candidate flights included. Goal ≤ 120 s. Baseline:
  the synthetic pilot flying the same number of whole tasks (``sim.fly``);
  ratio = baseline / value. And the practice loop's real-time factor (sim
  seconds flown per wall second), against the pilot's.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from server.cli.benchmarks import BenchRow

RECORDINGS = Path(__file__).resolve().parents[3] / "recordings"


def _train_s(ids: list[str], folder: Path, params: dict[str, Any]) -> tuple[float, str]:
    from server.learning.training import check_request, train

    request = check_request(RECORDINGS, ids, params)
    t0 = time.perf_counter()
    summary = train(RECORDINGS, folder, request)
    return time.perf_counter() - t0, summary["learner_id"]


def rows(quick: bool) -> list[BenchRow]:
    from server.learning.training import load_learner
    from server.recording import store

    ids = [i for i in store.recording_ids(RECORDINGS) if i.startswith("demo-")]
    if quick:
        ids = [i for i in ids if "waypoint" in i][:4]
    out: list[BenchRow] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        value, learner_id = _train_s(ids, folder, {})
        replay: dict[str, Any] = {"values": "q-learning", **({"replay_sweeps": 2} if quick else {})}
        baseline, _ = _train_s(ids, folder, replay)
        out.append(
            BenchRow(
                "training",
                f"train bundled set ({len(ids)} demos)",
                value,
                "s",
                "q-learning replay",
                baseline,
                "<= 5 s",
                value <= 5.0,
                "ratio = baseline / value",
            )
        )
        learner = load_learner(folder, learner_id)
        result, states = _mission(learner, folder)
        lat = result["decision_latency_ms"]
        quad_ms = _quadratic_latency_ms(learner, states)
        out.append(
            BenchRow(
                "training",
                "decision latency median",
                lat["median"],
                "ms",
                "quadratic best_action",
                quad_ms[0],
                "<= 10 ms",
                lat["median"] <= 10.0,
                "ratio = baseline / value",
            )
        )
        out.append(
            BenchRow(
                "training",
                "decision latency p99",
                lat["p99"],
                "ms",
                "quadratic best_action",
                quad_ms[1],
                "<= 10 ms",
                lat["p99"] <= 10.0,
                "ratio = baseline / value",
            )
        )
        pilot_rt = _pilot_speed(folder)
        rt = result["realtime_factor"]
        out.append(
            BenchRow(
                "training",
                "mission speed (x+7 m, recorded)",
                rt,
                "x real time",
                "synthetic pilot",
                pilot_rt,
                ">= 300x",
                rt >= 300.0,
                "ratio = value / baseline",
                higher_is_better=True,
            )
        )
        out.extend(_practice_rows(learner, 2 if quick else 30))
    return out


def _practice_rows(learner: object, flights: int) -> list[BenchRow]:
    from learner.airship.practice import PracticeParams, practise
    from sim import fly, make_task

    task = make_task("waypoint-x+7.0")
    _, result = practise(learner, task, PracticeParams(flights=flights))  # type: ignore[arg-type]
    t0 = time.perf_counter()
    for seed in range(flights):
        fly(task, seed=seed)
    pilot_s = time.perf_counter() - t0
    pilot_rt = flights * task.duration_s / pilot_s
    return [
        BenchRow(
            "training",
            f"practice, {flights} flights (x+7 m)",
            result.wall_s,
            "s",
            f"{flights} pilot flights",
            pilot_s,
            "<= 120 s" if flights == 30 else "",
            result.wall_s <= 120.0 if flights == 30 else None,
            "ratio = baseline / value",
        ),
        BenchRow(
            "training",
            "practice loop speed",
            result.realtime_factor,
            "x real time",
            "synthetic pilot (sim.fly)",
            pilot_rt,
            "",
            None,
            "ratio = value / baseline",
            higher_is_better=True,
        ),
    ]


def _mission(learner: object, folder: Path) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Fly x = 7 m; also collect the decision states for the baseline."""
    from learner.airship import AirshipLearner, longitudinal_state
    from server.learning.missions import fly_mission
    from sim import make_task

    assert isinstance(learner, AirshipLearner)
    states: list[np.ndarray] = []
    decide = learner.decide

    def recording_decide(state: np.ndarray, error: np.ndarray):  # type: ignore[no-untyped-def]
        states.append(longitudinal_state(state, error))
        return decide(state, error)

    learner.decide = recording_decide  # type: ignore[method-assign]
    try:
        result = fly_mission(learner, make_task("waypoint-x+7.0"), folder, "bench")
    finally:
        learner.decide = decide  # type: ignore[method-assign]
    return result, states


def _quadratic_latency_ms(learner: object, states: list[np.ndarray]) -> tuple[float, float]:
    from learner.airship import AirshipLearner, make_unit

    assert isinstance(learner, AirshipLearner)
    src = learner.longitudinal
    unit = make_unit(
        "longitudinal", replace(learner.params.longitudinal, selector="quadratic"), learner.limits
    )
    unit.add(src.states, src.actions, src.values)
    times = []
    for s in states[::3]:
        t0 = time.perf_counter()
        unit.best_action(s)
        times.append(time.perf_counter() - t0)
    t = np.sort(np.array(times)) * 1e3
    return float(np.median(t)), float(t[int(0.99 * (len(t) - 1))])


def _pilot_speed(folder: Path) -> float:
    from server.live.flight import FlightSession
    from server.live.inputs.synthetic import SyntheticSource
    from server.recording.writer import SessionRecorder
    from sim import AirshipParams, make_task

    task, params = make_task("waypoint-x+7.0"), AirshipParams()
    recorder = SessionRecorder.start(
        folder,
        "bench-pilot",
        {"task": task.spec, "pilot": "synthetic", "source": "pilot"},
        wall_clock_chunks=False,
    )
    session = FlightSession(task, SyntheticSource(task, seed=0, params=params), recorder, params)
    steps = round(task.duration_s / session.dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        session.step()
    recorder.finish()
    return steps * session.dt / (time.perf_counter() - t0)
