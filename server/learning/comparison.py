"""``GET /api/learners/comparison``: each learner × task beside the pilot (DESIGN.md §5).

For every task a learner has flown, a row per flyer: the pilot (the best pilot
recording of that task) and each learner (its best headless mission recording
of the task, else the final greedy flight of its practice on it, else, for the
learner a practice started from, the greedy flight before practice). Each
entry: ``return`` (Eq. 2.1), ``reached`` (in the task's final box at the end),
``time_to_reach_s`` (first time in the final box, s; ``None`` if never),
``recording_id`` (``None`` for a practice flight, which is not recorded) and
``flown`` (``pilot``, ``mission``, ``practice`` or ``before practice``).
"best" is the highest return.

A recording's ``reached`` and ``time_to_reach_s`` come from its recorded task
error, the box test of ``sim`` (``TaskError.inside``) on the final box: a
waypoint's only box, a mission's last leg (``legs_to_go`` = 0), a speed
command's box once it has stopped (``sim.tasks.SPEED_OFF_S``); cached by file
size and mtime.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

from server.recording import store

_lock = threading.Lock()
#: held while a recording is read, so requests at once read each file once
_reading = threading.Lock()
#: path → ((size, mtime_ns), outcome)
_outcomes: dict[Path, tuple[tuple[int, int], dict[str, Any]]] = {}


def task_key(task: dict[str, Any] | str) -> str:
    """The catalogue id of a task spec (or id) when it is one, else its ``sim`` id."""
    from sim import CATALOGUE, make_task

    if isinstance(task, str):
        return task
    canon = json.dumps(task, sort_keys=True)
    for known in CATALOGUE.values():
        if json.dumps(dict(known.spec), sort_keys=True) == canon:
            return str(known.id)
    return str(make_task(task).id)


def recording_outcome(folder: Path, recording_id: str) -> dict[str, Any]:
    """``{"return", "reached", "time_to_reach_s"}`` of one recording (module docstring)."""
    from server.recording.reader import read_recording

    path = store.recording_path(folder, recording_id)
    st = path.stat()
    key = (st.st_size, st.st_mtime_ns)
    with _lock:
        hit = _outcomes.get(path)
    if hit is not None and hit[0] == key:
        return dict(hit[1])
    with _reading:
        with _lock:
            hit = _outcomes.get(path)
        if hit is not None and hit[0] == key:  # read by a request this one waited for
            return dict(hit[1])
        outcome = _outcome(read_recording(path))
        with _lock:
            _outcomes[path] = (key, outcome)
    return dict(outcome)


def _outcome(rec: Any) -> dict[str, Any]:
    from sim.flight_data import TaskError
    from sim.tasks import SPEED_OFF_S

    kind = rec.task["kind"]
    time_to_reach = None
    inside = False
    for i, t in enumerate(rec.t):
        final = (
            t >= SPEED_OFF_S if kind == "speed" else kind != "mission" or rec.legs_to_go[i] == 0.0
        )
        inside = final and TaskError(*(float(v) for v in rec.error[i])).inside()
        if inside and time_to_reach is None:
            time_to_reach = float(t)
    return {
        "return": float(rec.undiscounted_return),
        "reached": bool(inside),
        "time_to_reach_s": time_to_reach,
    }


#: a learner's entry: its best mission, else its practice, else the flight before practice
_PREFERRED = ("mission", "practice", "before practice")


def _best(entries: list[dict[str, Any]]) -> dict[str, Any] | None:
    return max(entries, key=lambda e: e["return"]) if entries else None


def _flight(flight: dict[str, Any], flown: str) -> dict[str, Any]:
    return {
        "return": float(flight["return"]),
        "reached": bool(flight.get("reached", False)),
        "time_to_reach_s": flight.get("time_to_reach_s"),
        "recording_id": None,
        "flown": flown,
    }


def comparison(recordings_dir: Path, learners_dir: Path) -> list[dict[str, Any]]:
    """``[{"task", "rows": [{"who", "learner_id", ...entry}]}]``, tasks by id, the pilot
    first and the learners by return, best first (module docstring)."""
    from server.learning.training import list_learners
    from server.recording.reader import RecordingError

    listing = store.list_recordings(recordings_dir)
    learners = list_learners(learners_dir)
    flown: dict[str, dict[str, list[dict[str, Any]]]] = {}  # task → learner → entries

    def add(task: str, learner_id: str, entry: dict[str, Any]) -> None:
        flown.setdefault(task, {}).setdefault(learner_id, []).append(entry)

    def outcome(rid: str, kind: str) -> dict[str, Any] | None:
        try:
            return {**recording_outcome(recordings_dir, rid), "recording_id": rid, "flown": kind}
        except (FileNotFoundError, RecordingError):
            return None

    known = {lr["id"] for lr in learners}
    for r in listing:
        if r["source"] == "learner" and r.get("learner_id") in known:
            entry = outcome(r["id"], "mission")
            if entry is not None:
                add(task_key(r["task"]), r["learner_id"], entry)
    for lr in learners:
        for practice in lr.get("practice") or []:
            task = task_key(practice["task"])
            if practice.get("final"):
                add(task, lr["id"], _flight(practice["final"], "practice"))
            parent = lr.get("parent_id")
            if isinstance(parent, str) and parent in known and practice.get("imitation"):
                add(task, parent, _flight(practice["imitation"], "before practice"))
    out = []
    for task in sorted(flown):
        pilots = [
            e
            for e in (
                outcome(r["id"], "pilot")
                for r in listing
                if r["source"] == "pilot" and task_key(r["task"]) == task
            )
            if e
        ]
        rows = []
        pilot = _best(pilots)
        if pilot is not None:
            rows.append({"who": "pilot", "learner_id": None, **pilot})
        ranked = []
        for learner_id, entries in flown[task].items():
            best = next(
                b
                for b in (_best([e for e in entries if e["flown"] == kind]) for kind in _PREFERRED)
                if b is not None
            )
            if best is not None:
                ranked.append({"who": "learner", "learner_id": learner_id, **best})
        rows += sorted(ranked, key=lambda e: -e["return"])
        out.append({"task": task, "rows": rows})
    return out
