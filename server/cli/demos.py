"""`airship-studio demos`: the bundled demonstration set (Ch. 6.1).

Flies the 24 demonstration tasks of the Ch. 6 catalogue — the 12 speed
commands of Ch. 6.1.1 and the 12 waypoints of Ch. 6.1.2 (``mission-3d`` is a
learner mission, not a demonstration) — with ``sim.SyntheticPilot`` through
:class:`server.live.flight.FlightSession`, headless and faster than real time,
into ``recordings/demo-<task>.mcap``. A demonstration ends ``DEMO_HOLD_S``
(10 s) after the box is first reached — the pilot has shown the approach and
the hold — or at the task's duration; this keeps the bundled set a few MB.

Deterministic from ``--seed``: the pilot of task i gets seed ``seed + i``,
the session start (``log_time`` origin, ``started_at``) is
``DEMO_EPOCH_NS + seed`` s, and chunks are closed by sim time only, so the
same seed writes the same files bit for bit.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from server.recording.store import recording_path, slug

#: 2016-05-01T00:00:00Z (the dissertation's year), epoch ns: the demos' session start
DEMO_EPOCH_NS = 1_462_060_800 * 1_000_000_000
#: demos are headless: chunks of 30 s of sim time compress better than 0.5 s ones
DEMO_CHUNK_S = 30.0
#: a demonstration ends this long after the box is first reached (or at the task's duration)
DEMO_HOLD_S = 10.0


def demo_tasks() -> list[str]:
    """The catalogue ids of the 24 demonstrations, in catalogue order."""
    from sim import CATALOGUE

    return [tid for tid, task in CATALOGUE.items() if task.spec["kind"] != "mission"]


def demo_id(task_id: str) -> str:
    """``demo-<task id>`` in the id alphabet: ``+`` → ``p``, ``.`` → ``_``
    (``speed-u+0.10`` → ``demo-speed-up0_10``, ``waypoint-psi-45`` → ``demo-waypoint-psi-45``)."""
    return f"demo-{slug(task_id.replace('+', 'p'))}"


def fly_demo(task_id: str, folder: Path, seed: int, index: int = 0) -> dict[str, Any]:
    """Fly one demonstration into ``folder``; the recorder's summary and
    ``time_reached_s`` (when the box, a mission's last one, was first reached; None: never).

    An existing recording of the same id is replaced.
    """
    from server.live.flight import FlightSession
    from server.live.inputs.synthetic import SyntheticSource
    from server.recording.writer import SessionRecorder
    from sim import AirshipParams, make_task

    task = make_task(task_id)
    params = AirshipParams()
    pilot_seed = seed + index
    rid = demo_id(task.id)
    recording_path(folder, rid).unlink(missing_ok=True)
    meta = {
        "task": task.spec, "task_id": task.id, "pilot": f"synthetic (seed {pilot_seed})",
        "source": "pilot", "input": "synthetic", "sim_params": asdict(params),
        "seed": str(pilot_seed),
    }  # fmt: skip
    recorder = SessionRecorder.start(
        folder, rid, meta, start_ns=DEMO_EPOCH_NS + seed * 1_000_000_000,
        chunk_interval_s=DEMO_CHUNK_S, wall_clock_chunks=False,
    )  # fmt: skip
    session = FlightSession(task, SyntheticSource(task, seed=pilot_seed, params=params),
                            recorder, params)  # fmt: skip
    for _ in range(round(task.duration_s / session.dt)):
        session.step()
        reached_s = session.run.time_reached_s
        if reached_s is not None and session.state.t >= reached_s + DEMO_HOLD_S - 1e-9:
            break
    summary = recorder.finish()
    if summary["error"]:
        raise OSError(summary["error"])
    return {**summary, "time_reached_s": session.run.time_reached_s}


def configure(parser: argparse.ArgumentParser) -> None:
    from server.settings import default_recordings_dir

    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic pilots")
    parser.add_argument(
        "--out",
        type=Path,
        default=default_recordings_dir(),
        help="output folder (default: as the studio)",
    )
    parser.add_argument("--task", action="append", metavar="ID",
                        help="only these catalogue ids (repeatable)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    tasks = demo_tasks()
    chosen = args.task or tasks
    unknown = [t for t in chosen if t not in tasks]
    if unknown:
        print(f"demos: not a demonstration task: {', '.join(unknown)}; use {', '.join(tasks)}",
              file=sys.stderr)  # fmt: skip
        return 2
    if not 0 <= args.seed < 2**31:
        print(f"demos: --seed must be in [0, 2^31), got {args.seed}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    total = 0
    for task_id in tqdm(chosen, desc="demos", unit="task"):
        summary = fly_demo(task_id, args.out, args.seed, tasks.index(task_id))
        size = Path(summary["path"]).stat().st_size
        total += size
        tqdm.write(f"{summary['recording_id']}: {summary['duration_s']:.1f} s, "
                   f"return {summary['return']:.2f}, {size / 1e3:.0f} kB")  # fmt: skip
    print(f"demos: {len(chosen)} recordings, {total / 1e6:.2f} MB in {args.out}")
    return 0
