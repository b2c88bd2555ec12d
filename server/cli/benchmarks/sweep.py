"""Bench rows of the sweep area (``server.learning.sweeps``; needs the ``[sweep]`` extra).

- ``16-trial sweep``: wall time of :func:`server.learning.sweeps.run_sweep`, a 4 × 4
  grid over ``lateral.select_radius`` × ``longitudinal.state_weights.dx`` (the
  defaults, 0.01 and 1, among its points), each trial trained on the twelve bundled
  waypoint demonstrations and flying three waypoints none of them flies, on the
  embedded Ray (started and stopped within the measured time, which includes reading
  the recordings). Baseline, same run: the same 16 configurations through
  :func:`run_trial` one after another in this process (the recordings read included),
  the first 8 before the sweep and the last 8 after it, so that both arms run under the
  load of the same minutes on a machine shared with other jobs;
  ratio = baseline / value. Goal ≥ 1.7× on 2 cores. The note gives Ray's start-up
  time, the baseline's CPU seconds (about its wall time when it had a core to itself)
  and the machine's load average (``os.getloadavg``, last minute) before, between the
  arms' halves and after.
- ``16-trial sweep with practice``: the same grid, each trial also practising each
  task once before its greedy flight (a sweep as it is run to choose practice
  settings: longer trials, so Ray's fixed start-up weighs less); same baseline and goal.
- ``two trial processes at once``: what two cores give CPU-bound trials here, the ceiling of
  the rows above: four of the grid's trials (one per dx weight, flights only) in one forked
  process of this one (imports and numba's caches loaded), against the same four in each of
  two such processes at once; value = the pair's wall time, baseline = twice the lone one's
  (the eight trials one after another), ratio = the pair's throughput over one process's
  (2 on two free, independent cores; no sweep on two workers can beat it). No goal.
- ``sweep best vs defaults``: the sweep's best mean whole-task return minus the default
  parameters' (flown in process), and on which tasks; goal > 0.
  ``--quick``: a 2-point grid, one task, four demonstrations.
"""

from __future__ import annotations

import os
import resource
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from server.cli.benchmarks import BenchRow

RECORDINGS = Path(__file__).resolve().parents[3] / "recordings"
#: waypoints none of the demonstrations flies (x = 5 m, z 2 m up, psi = 60 deg): where the
#: state weights decide which demonstrated decision the learner takes
TASKS = [
    {"kind": "waypoint", "x": 5.0},
    {"kind": "waypoint", "z": -7.0},
    {"kind": "waypoint", "psi_deg": 60.0},
]
SPACE = {
    "lateral.select_radius": {"values": [0.0, 0.01, 0.03, 0.1]},
    "longitudinal.state_weights.dx": {"values": [0.25, 1.0, 4.0, 16.0]},
}


def spec(quick: bool) -> dict[str, Any]:
    from server.recording import store

    ids = [i for i in store.recording_ids(RECORDINGS) if i.startswith("demo-waypoint")]
    if quick:
        return {
            "name": "bench-quick",
            "tasks": TASKS[2:],
            "recordings": ids[:4],
            "compare_defaults": False,
            "space": {"lateral.select_radius": {"values": [0.0, 0.03]}},
        }
    return {
        "name": "bench",
        "tasks": TASKS,
        "recordings": ids,
        "compare_defaults": False,
        "space": SPACE,
    }


def _cpu_s() -> float:
    """CPU seconds of this process so far (user + system)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def timed_sweep(raw: dict[str, Any], label: str, quick: bool) -> tuple[BenchRow, dict[str, Any]]:
    """The sweep of ``raw`` on the embedded Ray against its trials one by one in process,
    half of them before the sweep and half after (both arms under the machine's load of
    the same minutes)."""
    from learner.search import Space, dimension
    from server.learning.sweeps import parse_spec, read_demonstrations, run_sweep, run_trial

    loads = [os.getloadavg()[0]]
    checked = parse_spec(raw, RECORDINGS)
    configs = Space({k: dimension(v) for k, v in raw["space"].items()}).grid()
    practice = raw.get("practice")
    half = len(configs) // 2
    with tempfile.TemporaryDirectory() as tmp:
        for rid in checked.recordings or ():  # the preset lands beside copies, not the checkout
            shutil.copy(RECORDINGS / f"{rid}.mcap", Path(tmp) / f"{rid}.mcap")
        t0, c0 = time.perf_counter(), _cpu_s()
        demos = read_demonstrations(RECORDINGS, checked.recordings)
        in_process = [
            run_trial(c, demos, checked.tasks, practice=practice)["return"] for c in configs[:half]
        ]
        sequential_s, sequential_cpu = time.perf_counter() - t0, _cpu_s() - c0
        loads.append(os.getloadavg()[0])
        t0 = time.perf_counter()
        result = run_sweep(checked, Path(tmp), Path(tmp) / "out")
        sweep_s = time.perf_counter() - t0
        loads.append(os.getloadavg()[0])
        t0, c0 = time.perf_counter(), _cpu_s()
        in_process += [
            run_trial(c, demos, checked.tasks, practice=practice)["return"] for c in configs[half:]
        ]
        sequential_s += time.perf_counter() - t0
        sequential_cpu += _cpu_s() - c0
        loads.append(os.getloadavg()[0])
    ratio = sequential_s / sweep_s
    same = abs(max(in_process) - result["best"]["return"]) < 1e-9
    row = BenchRow(
        "sweep",
        f"{len(configs)}-trial sweep{label} (embedded Ray)",
        sweep_s,
        "s",
        "same trials in one process",
        sequential_s,
        ">= 1.7x" if not quick else "",
        ratio >= 1.7 if not quick else None,
        f"ratio = baseline / value; Ray start {result['startup_s']:.1f} s; in process "
        f"{sequential_cpu:.1f} CPU-s; load avg {' / '.join(f'{x:.2f}' for x in loads)} "
        f"(before, between the arms' halves, after); best as in process: "
        f"{'yes' if same else 'NO'}",
    )
    return row, result


def _trials_when_told(conn: Any, configs: list[Any], demos: list[Any], tasks: list[Any]) -> None:
    """A forked process's loop: each message, run ``configs`` one after another, answer."""
    from server.learning.sweeps import run_trial

    while conn.recv():
        for c in configs:
            run_trial(c, demos, tasks)
        conn.send(True)


def two_at_once(raw: dict[str, Any]) -> BenchRow:
    """Four trials in one process, then in each of two at once (the module doc)."""
    import multiprocessing

    from learner.search import Space, dimension
    from server.learning.sweeps import parse_spec, read_demonstrations

    checked = parse_spec(raw, RECORDINGS)
    configs = Space({k: dimension(v) for k, v in raw["space"].items()}).grid()
    configs = configs[:: max(1, len(configs) // 4)]
    demos = read_demonstrations(RECORDINGS, checked.recordings)
    fork = multiprocessing.get_context("fork")
    pipes, procs = [], []
    for _ in range(2):
        mine, theirs = fork.Pipe()
        proc = fork.Process(
            target=_trials_when_told, args=(theirs, configs, demos, list(checked.tasks))
        )
        proc.start()
        pipes.append(mine)
        procs.append(proc)
    try:
        walls = []
        for group in (pipes[:1], pipes):
            t0 = time.perf_counter()
            for conn in group:
                conn.send(True)
            for conn in group:
                conn.recv()
            walls.append(time.perf_counter() - t0)
    finally:
        for conn in pipes:
            conn.send(False)
        for proc in procs:
            proc.join(30)
    alone, pair = walls
    return BenchRow(
        "sweep",
        f"two trial processes at once ({len(configs)} trials each)",
        pair,
        "s",
        "one process, the trials twice over",
        2 * alone,
        "",
        None,
        f"ratio = throughput of two CPU-bound processes over one's, the ceiling of the sweep "
        f"rows' ratios on this machine; one process {alone:.1f} s for {len(configs)} "
        f"trials; load avg {os.getloadavg()[0]:.2f} after",
    )


def rows(quick: bool) -> list[BenchRow]:
    from server.learning.sweeps import parse_spec, read_demonstrations, run_trial

    os.environ.pop("RAY_ADDRESS", None)
    raw = spec(quick)
    timed, result = timed_sweep(raw, "", quick)
    practised = (
        []
        if quick
        else [timed_sweep({**raw, "practice": {"flights": 1}}, " with practice", quick)[0]]
    )
    checked = parse_spec(raw, RECORDINGS)
    defaults = run_trial({}, read_demonstrations(RECORDINGS, checked.recordings), checked.tasks)
    best = result["best"]
    per_task = ", ".join(
        f"{k.split(':', 1)[1]} {best[k] - defaults[k]:+.2f}" for k in defaults if ":" in k
    )
    gain = best["return"] - defaults["return"]
    return [
        timed,
        *practised,
        two_at_once(raw),
        BenchRow(
            "sweep",
            "sweep best vs defaults (mean return)",
            gain,
            "return",
            "",
            None,
            "> 0",
            gain > 0,
            f"best {best['return']:.2f} at {best['config']} vs defaults "
            f"{defaults['return']:.2f}; per task: {per_task}",
            higher_is_better=True,
        ),
    ]
