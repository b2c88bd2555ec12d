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

Beside them, per task, the reference: ``controller``, the tuned feedback
controller's flight of the same task (``sim.controller.fly`` with the task
family's shipped gains; deterministic, so flown once per task and cached), an
entry like the others (``flown`` ``controller``, no recording). Every row and
the controller carry ``gap_fraction`` = (R − R_pilot) / (R_controller −
R_pilot): 0 flies as well as the pilot, 1 as well as the controller (``None``
without a pilot or a controller, or when the two returns are equal). The
controller flights run in a spawned process at low priority (``os.nice``), so
they do not take the flight loop's CPU or GIL.

A recording's ``reached`` and ``time_to_reach_s`` come from its recorded task
error, the box test of ``sim`` (``TaskError.inside``) on the final box: a
waypoint's only box, a mission's last leg (``legs_to_go`` = 0), a speed
command's box once it has stopped (``sim.tasks.SPEED_OFF_S``); cached by file
size and mtime.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from server.recording import store

_lock = threading.Lock()
#: held while a recording is read, so requests at once read each file once
_reading = threading.Lock()
#: path → ((size, mtime_ns), outcome)
_outcomes: dict[Path, tuple[tuple[int, int], dict[str, Any]]] = {}
#: held while controller flights are flown, so requests at once fly each task once
_flying = threading.Lock()
#: canonical task spec (JSON) → the controller's entry
_controller: dict[str, dict[str, Any]] = {}
#: niceness the controller's process adds to its own
_CONTROLLER_NICE = 10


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


def _fly_controller(specs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """In the spawned process: the controller's flight of each spec, as an entry."""
    from sim import make_task
    from sim.controller import fly

    with contextlib.suppress(OSError):
        os.nice(_CONTROLLER_NICE)
    out = []
    for spec in specs:
        summary = fly(make_task(spec)).summary()
        out.append(
            {
                "return": float(summary["return"]),
                "reached": bool(summary["reached"]),
                "time_to_reach_s": summary["time_to_reach_s"],
                "recording_id": None,
                "flown": "controller",
                "who": "controller",
                "learner_id": None,
            }
        )
    return out


def controller_entries(specs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The controller's entry for each task spec (module docstring); the flights not yet
    cached are flown together in one spawned process."""
    keys = [json.dumps(spec, sort_keys=True) for spec in specs]
    with _flying:
        missing = sorted({k for k in keys if k not in _controller})
        if missing:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(
                max_workers=1,
                mp_context=ctx,
                initializer=store.exit_with_parent,  # no orphan if the studio is killed
                initargs=(os.getpid(),),
            ) as pool:
                flown = pool.submit(_fly_controller, [json.loads(k) for k in missing]).result()
            _controller.update(zip(missing, flown, strict=True))
        return [dict(_controller[k]) for k in keys]


def _gap_fraction(value: float, pilot: float | None, controller: float | None) -> float | None:
    """(R − R_pilot) / (R_controller − R_pilot), or None (module docstring)."""
    if pilot is None or controller is None or controller == pilot:
        return None
    return (value - pilot) / (controller - pilot)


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
    """``[{"task", "controller": entry, "rows": [{"who", "learner_id", ...entry}]}]``,
    tasks by id, the pilot first and the learners by return, best first; every entry
    with its ``gap_fraction`` (module docstring)."""
    from server.learning.training import list_learners
    from server.recording.reader import RecordingError
    from sim import make_task

    listing = store.list_recordings(recordings_dir)
    learners = list_learners(learners_dir)
    flown: dict[str, dict[str, list[dict[str, Any]]]] = {}  # task → learner → entries
    specs: dict[str, dict[str, Any]] = {}  # task → its spec (the controller flies it)

    def add(task: str, learner_id: str, entry: dict[str, Any], spec: Any) -> None:
        flown.setdefault(task, {}).setdefault(learner_id, []).append(entry)
        if task not in specs:
            with contextlib.suppress(ValueError, TypeError):
                specs[task] = dict(make_task(spec).spec)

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
                add(task_key(r["task"]), r["learner_id"], entry, r["task"])
    for lr in learners:
        for practice in lr.get("practice") or []:
            task = task_key(practice["task"])
            if practice.get("final"):
                add(task, lr["id"], _flight(practice["final"], "practice"), practice["task"])
            parent = lr.get("parent_id")
            if isinstance(parent, str) and parent in known and practice.get("imitation"):
                add(
                    task,
                    parent,
                    _flight(practice["imitation"], "before practice"),
                    practice["task"],
                )
    out = []
    references = dict(zip(specs, controller_entries(list(specs.values())), strict=True))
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
        reference = references.get(task)
        pilot_return = None if pilot is None else pilot["return"]
        ref_return = None if reference is None else reference["return"]
        for entry in [*rows, *([reference] if reference else [])]:
            entry["gap_fraction"] = _gap_fraction(entry["return"], pilot_return, ref_return)
        out.append({"task": task, "controller": reference, "rows": rows})
    return out
