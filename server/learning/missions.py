"""`airship-studio mission` and ``POST /api/missions``: a learner flies a task (Ch. 6.3).

Headless and faster than real time: a :class:`server.live.flight.FlightSession`
flown by a :class:`server.live.inputs.learner.LearnerSource` (the learner acts
through the same stick path as a pilot), learning as it flies (the mission-
execution stage, Ch. 6.3), recorded as an MCAP with session ``source``
``learner`` and ``learner_id``.

Result (DESIGN.md §5): ``recording_id``, ``return`` (undiscounted, Eq. 2.1,
recomputed from the recording like every listed return), ``reached`` (the
task's box test at the end), ``time_to_reach_s`` (first time inside the final
box, ``None`` if never), ``final_error`` {dx, dy, dz m, dpsi_deg}; and
``held_s``: how long, at the end, the airship stayed in the final box
(``reached``) and within the hold tolerances :data:`HOLD_TOL` (|Δx| ≤ 0.3 m,
|Δz| ≤ 0.2 m, |Δψ| ≤ 3°); ``left_hangar_s`` (when the airship left the
hangar geofence, ``sim.hangar``, which ends the flight; else ``None``) and a
``message`` saying so; ``lwr_outcomes``: per unit, the Fig. 3.6 outcomes of the
LWR Q evaluations made during the mission.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from server.learning.jobs import JobRequestError
from server.recording import store

if TYPE_CHECKING:
    from sim import Task

Progress = Callable[[float, str], None]
#: |Δx| m, |Δz| m, |Δψ| rad of "reached and held"
HOLD_TOL = (0.3, 0.2, math.radians(3.0))


def check_request(
    learners_dir: Path, learner_id: str, task_ref: Any, duration_s: float | None = None
) -> Any:
    """Validate a mission request; returns the ``sim.Task``. Raises JobRequestError."""
    from server.learning.training import learner_path
    from sim import make_task

    try:
        path = learner_path(learners_dir, learner_id)
    except ValueError as exc:
        raise JobRequestError(str(exc)) from None
    if not (path / "learner.json").is_file():
        raise JobRequestError(f"unknown learner {learner_id!r}", 404)
    try:
        task = make_task(task_ref)
    except (ValueError, TypeError) as exc:
        status = 404 if isinstance(task_ref, str) else 422
        raise JobRequestError(str(exc), status) from None
    if duration_s is not None and not 1.0 <= duration_s <= 3600.0:
        raise JobRequestError(f"duration_s = {duration_s} s is out of range 1-3600 s")
    return task


def fly_mission(
    learner: Any,
    task: Task,
    recordings_dir: Path | None,
    learner_id: str,
    learn: bool = True,
    duration_s: float | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Fly ``learner`` (an AirshipLearner) on ``task`` for ``duration_s`` (default the
    task's); record into ``recordings_dir`` unless it is ``None``. Returns the result."""
    from server.learning.training import outcome_counts
    from server.live.flight import FlightSession
    from server.live.inputs.learner import LearnerSource
    from server.recording.writer import SessionRecorder
    from sim import AirshipParams

    params = AirshipParams()
    controller = learner.controller(learn)
    before = outcome_counts(learner)
    recorder = None
    recording_id = None
    if recordings_dir is not None:
        recording_id = store.new_id(f"mission-{task.id}")
        meta = {
            "task": task.spec,
            "task_id": task.id,
            "pilot": f"learner {learner_id}",
            "source": "learner",
            "input": "learner",
            "learner_id": learner_id,
            "sim_params": asdict(params),
        }
        # chunks by sim time (0.5 s: a killed mission loses at most that), fsync at most
        # once a wall-clock second as in a live flight (every chunk: the disk's pace)
        recorder = SessionRecorder.start(recordings_dir, recording_id, meta,
                                         wall_clock_chunks=False)  # fmt: skip
    source = LearnerSource(controller, params)
    session = FlightSession(task, source, recorder, params)
    steps = round((duration_s or task.duration_s) / session.dt)
    task_steps = round(task.duration_s / session.dt)
    held_steps = 0
    reported = -1
    wall = time.perf_counter()
    while session.steps < steps and session.run.left_hangar_s is None:
        if progress is not None and session.steps // 500 > reported:
            reported = session.steps // 500
            progress(session.steps / steps, f"t = {session.state.t:.0f} s")
        if session.run.finished:  # flying on past the task's time: a step at a time
            session.step()
            held_steps = held_steps + 1 if _holding(session.run, session.last) else 0
            continue
        # a block: the sticks of the decision held to their next change, the task's end
        pilot = source.read(session.state.t, session.state, session.target)
        n = source.held_steps(session.steps, session.dt)
        block = session.advance(pilot, min(n, steps - session.steps, task_steps - session.steps))
        source.flown(block)
        if not _holding(session.run, session.last):
            held_steps = 0  # not at the block's end: no streak to count
        else:
            inside = _held_rows(block)
            if inside.all():
                held_steps += len(inside)
            else:
                held_steps = len(inside) - 1 - int(np.flatnonzero(~inside)[-1])
    wall = time.perf_counter() - wall
    summary = recorder.finish() if recorder is not None else {}
    if summary.get("error"):
        raise OSError(f"the mission recording failed: {summary['error']}")
    final = session.last.error if session.last is not None else None
    decisions = sorted(controller.decision_s)
    result = {
        "recording_id": recording_id,
        "learner_id": learner_id,
        "task": task.id,
        "return": float(summary.get("return", session.total_return)),
        "reached": bool(session.run.reached),
        "time_to_reach_s": session.run.time_reached_s,
        "final_error": {
            "dx": final.dx,
            "dy": final.dy,
            "dz": final.dz,
            "dpsi_deg": math.degrees(final.dpsi),
        }
        if final is not None
        else None,
        "held_s": held_steps * session.dt,
        "left_hangar_s": session.run.left_hangar_s,
        "message": (
            f"left the hangar at t = {session.run.left_hangar_s:.1f} s"
            if session.run.left_hangar_s is not None
            else "flown to the end"
        ),
        "duration_s": session.steps * session.dt,
        "realtime_factor": session.steps * session.dt / max(wall, 1e-9),
        "decision_latency_ms": {
            "median": 1e3 * decisions[len(decisions) // 2],
            "p99": 1e3 * decisions[int(0.99 * (len(decisions) - 1))],
        }
        if decisions
        else None,
        "decisions": controller.decisions,
        "dataset_sizes": learner.dataset_sizes(),
        "lwr_outcomes": {
            name: {k: n - before[name][k] for k, n in counts.items()}
            for name, counts in outcome_counts(learner).items()
        },
    }
    if progress is not None:
        progress(1.0, "done")
    return result


def _holding(run: Any, sample: Any) -> bool:
    """Reached, and within :data:`HOLD_TOL` at the step of ``sample``."""
    e = sample.error
    return bool(
        run.reached
        and abs(e.dx) <= HOLD_TOL[0]
        and abs(e.dz) <= HOLD_TOL[1]
        and abs(e.dpsi) <= HOLD_TOL[2]
    )


def _held_rows(block: Any) -> np.ndarray:
    """:func:`_holding` at each step of a ``sim.flight_step.Block``: inside the final box
    (the task's, ``block.reached``) and within HOLD_TOL."""
    e = block.errors
    hold = (np.abs(e[:, 0]) <= HOLD_TOL[0]) & (np.abs(e[:, 2]) <= HOLD_TOL[1])
    return np.asarray(block.reached & hold & (np.abs(e[:, 3]) <= HOLD_TOL[2]))


def run_mission(
    learners_dir: Path,
    recordings_dir: Path | None,
    learner_id: str,
    task_ref: Any,
    learn: bool = True,
    duration_s: float | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Check the request, load the learner and fly (the function the route and the CLI call)."""
    from server.learning.training import load_learner

    task = check_request(learners_dir, learner_id, task_ref, duration_s)
    learner = load_learner(learners_dir, learner_id)
    return fly_mission(learner, task, recordings_dir, learner_id, learn, duration_s, progress)


def mission_job(
    ctx: Any,
    learners_dir: str,
    recordings_dir: str,
    learner_id: str,
    task: Task,
    learn: bool = True,
    duration_s: float | None = None,
) -> dict[str, Any]:
    """Job-runner entry (``server.learning.jobs``)."""
    return run_mission(
        Path(learners_dir), Path(recordings_dir), learner_id, task, learn, duration_s, ctx.progress
    )


# ---- CLI -------------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    from server.settings import add_folder_arguments

    parser.add_argument("learner", help="learner id (see `airship-studio train`)")
    parser.add_argument("task", help="task id (e.g. waypoint-x+7.0) or a JSON task spec")
    add_folder_arguments(parser, "where the mission recording goes")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="flight time, s (default: the task's episode length)",
    )
    parser.add_argument(
        "--no-learning",
        action="store_true",
        help="fly greedily without the mission-stage Q-updates",
    )


def task_argument(text: str) -> Any:
    """A command line's task: a catalogue id, or a JSON spec when it starts with ``{``;
    ValueError when the JSON does not parse."""
    if not text.lstrip().startswith("{"):
        return text
    try:
        return json.loads(text)
    except ValueError as exc:
        raise ValueError(f"task is not valid JSON: {exc}") from None


def cli_task(args: argparse.Namespace, command: str, check: Callable[[Any], object]) -> Any:
    """The task of a learner command's arguments, ``check``-ed (it raises JobRequestError),
    with ``args.learners_dir`` defaulted beside the recordings; ``None`` once it printed why
    the request cannot run."""
    from server.settings import Settings

    if args.learners_dir is None:
        args.learners_dir = Settings(recordings_dir=args.recordings_dir).learners_dir
    try:
        task_ref = task_argument(args.task)
        check(task_ref)
    except (ValueError, JobRequestError) as exc:
        print(f"airship-studio {command}: {exc}", file=sys.stderr)
        return None
    return task_ref


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    task_ref = cli_task(
        args,
        "mission",
        lambda task: check_request(args.learners_dir, args.learner, task, args.duration),
    )
    if task_ref is None:
        return 2
    with tqdm(total=1.0, bar_format="{l_bar}{bar}| {elapsed} {postfix}") as bar:

        def progress(f: float, msg: str) -> None:
            bar.n = round(max(bar.n, f), 4)
            bar.set_postfix_str(msg)

        result = run_mission(
            args.learners_dir,
            args.recordings_dir,
            args.learner,
            task_ref,
            not args.no_learning,
            args.duration,
            progress,
        )
    print(json.dumps(result, indent=1))
    return 0
