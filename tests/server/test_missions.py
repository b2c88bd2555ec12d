"""Missions fly a block of held sticks at a time: the same flight, learning and recording
as the session stepped once per physics step (the flight loop's way, the reference)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from server.learning.missions import HOLD_TOL, fly_mission
from server.learning.training import check_request, load_learner, train
from server.live.flight import FlightSession
from server.live.inputs.learner import LearnerSource
from server.recording.reader import read_recording
from server.recording.writer import SessionRecorder
from sim import AirshipParams, make_task
from tests.server.test_training import BUNDLED, SMALL


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    folder = tmp_path_factory.mktemp("learners")
    summary = train(BUNDLED, folder, check_request(BUNDLED, [SMALL[0]], {"replay_sweeps": 1}))
    return folder, summary["learner_id"]


def _step_by_step(learner: Any, task: Any, folder: Path, seconds: float) -> dict[str, Any]:
    """The mission as the per-step loop flies it: one ``FlightSession.step`` per 10 ms."""
    params = AirshipParams()
    controller = learner.controller(True)
    meta = {"task": task.spec, "pilot": "reference", "source": "learner"}
    recorder = SessionRecorder.start(folder, "reference", meta, wall_clock_chunks=False)
    session = FlightSession(task, LearnerSource(controller, params), recorder, params)
    held = 0
    for _ in range(round(seconds / session.dt)):
        e = session.step().error
        inside = (
            session.run.reached
            and abs(e.dx) <= HOLD_TOL[0]
            and abs(e.dz) <= HOLD_TOL[1]
            and abs(e.dpsi) <= HOLD_TOL[2]
        )
        held = held + 1 if inside else 0
    summary = recorder.finish()
    return {
        "return": summary["return"],
        "path": summary["path"],
        "decisions": controller.decisions,
        "time_to_reach_s": session.run.time_reached_s,
        "held_s": held * session.dt,
        "final": session.last.error if session.last is not None else None,
    }


def _messages(path: str | Path) -> list[tuple[str, int, dict[str, Any]]]:
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        return [
            (c.topic, m.log_time, json.loads(m.data))
            for _, c, m in reader.iter_messages(log_time_order=False)
        ]


def _numbers(obj: Any, key: str = "") -> list[Any]:
    """The keys and leaves (numbers, strings, bools) of a decoded message in order, but a
    timestamp's seconds and nanoseconds (from each recording's own wall-clock start)."""
    if isinstance(obj, dict):
        return [x for k in obj for x in [k, *_numbers(obj[k], k)]]
    if isinstance(obj, list):
        return [x for v in obj for x in _numbers(v)]
    return [] if key in ("sec", "nsec") else [obj]


def _learner(folder: Path, learner_id: str, hold_s: float | None) -> Any:
    learner = load_learner(folder, learner_id)
    if hold_s is not None:  # two blocks a decision: the action, then the rest sticks
        learner.params = dataclasses.replace(learner.params, hold_s=hold_s)
    return learner


@pytest.mark.parametrize(
    ("task_id", "seconds", "hold_s"),
    [("waypoint-psi-45", 20.0, None), ("waypoint-z-3.5", 8.0, 0.15)],
)
def test_block_mission_is_the_step_by_step_mission(
    trained: tuple[Path, str], tmp_path: Path, task_id: str, seconds: float, hold_s: float | None
) -> None:
    folder, learner_id = trained
    task = make_task(task_id)
    reference = _step_by_step(_learner(folder, learner_id, hold_s), task, tmp_path, seconds)
    result = fly_mission(
        _learner(folder, learner_id, hold_s), task, tmp_path, learner_id, duration_s=seconds
    )
    # the same decisions, flight and learning: a decision every 0.2 s, the same return
    assert result["decisions"] == reference["decisions"] == round(seconds / 0.2)
    assert result["return"] == pytest.approx(reference["return"], rel=1e-9)
    assert result["time_to_reach_s"] == pytest.approx(reference["time_to_reach_s"], abs=1e-9)
    assert result["held_s"] == pytest.approx(reference["held_s"], abs=1e-9)
    final = reference["final"]
    assert result["final_error"]["dx"] == pytest.approx(final.dx, abs=1e-9)
    assert result["final_error"]["dpsi_deg"] == pytest.approx(math.degrees(final.dpsi), abs=1e-7)
    # the same recording: every message, its log_time (from the session's start, which
    # is each recording's own wall clock), its numbers (to their rounding)
    mine = _messages(Path(tmp_path) / f"{result['recording_id']}.mcap")
    theirs = _messages(reference["path"])
    assert [(t, ns - mine[0][1]) for t, ns, _ in mine] == [
        (t, ns - theirs[0][1]) for t, ns, _ in theirs
    ]
    for (topic, _, a), (_, _, b) in zip(mine, theirs, strict=True):
        leaves_a, leaves_b = _numbers(a), _numbers(b)
        assert len(leaves_a) == len(leaves_b), topic
        for x, y in zip(leaves_a, leaves_b, strict=True):
            if isinstance(x, float):
                assert x == pytest.approx(y, abs=1.01e-4), topic  # a rounding tie at most
            else:
                assert x == y, topic
    rec = read_recording(Path(tmp_path) / f"{result['recording_id']}.mcap")
    assert rec.undiscounted_return == result["return"]
    assert np.all(np.diff(rec.t) > 0) and rec.t[-1] == pytest.approx(seconds)
