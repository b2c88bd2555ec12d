"""A sweep run on Ray: its trials, its result files and the preset of its best (DESIGN.md §8).

:func:`run_sweep` turns the spec's space into Ray Tune's (``grid`` → ``grid_search``,
``random`` → Tune's own draws, ``optuna`` → Tune's ``OptunaSearch``, TPE), asks Tune's
search algorithm for each trial's point (:class:`_Search`), runs the trials
(:func:`server.learning.sweeps.trial.run_trial`) on Ray actors, one per CPU of the runtime
of :func:`server.learning.sweeps.runtime.ray_runtime`, each running its trials one after
another (:class:`server.learning.sweeps.trial.TrialWorker`: a worker's start, imports and
numba caches paid once, not Tune's trainable machinery), writes ``results.csv`` and
``results.png`` in ``<recordings>/sweeps/<name>-<time>/`` and saves the best parameters
as the learner preset ``<name>`` (:mod:`server.learning.sweeps.presets`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from learner.airship.params import AirshipLearnerParams
from learner.search import Values
from server.learning.sweeps.params import learner_params, practice_params
from server.learning.sweeps.presets import save_preset
from server.learning.sweeps.results import figure_library, write_csv, write_figure
from server.learning.sweeps.runtime import exit_on_sigterm, ray_runtime
from server.learning.sweeps.spec import SweepSpec, parse_spec
from server.learning.sweeps.trial import METRIC, TrialWorker, metrics, read_demonstrations

Progress = Callable[..., None]


def _tune_space(spec: SweepSpec) -> dict[str, Any]:
    """The spec's space as Tune's: listed values a grid (``grid``) or a choice, ranges
    Tune's own distributions (``int``: both ends included)."""
    from ray import tune

    out: dict[str, Any] = {}
    for key, d in spec.space.dims.items():
        if isinstance(d, Values):
            out[key] = (tune.grid_search if spec.search == "grid" else tune.choice)(list(d.values))
        elif type(d).__name__ == "Uniform":
            out[key] = tune.uniform(d.low, d.high)
        elif type(d).__name__ == "LogUniform":
            out[key] = tune.loguniform(d.low, d.high)
        else:
            out[key] = tune.randint(d.low, d.high + 1)
    return out


class _Search:
    """The spec's search on Ray Tune's search algorithms, asked for one point at a time.

    ``grid`` and ``random``: Tune's variant generator (what its ``BasicVariantGenerator``
    runs: every grid combination, or ``samples`` draws from Tune's distributions seeded by
    the spec's ``seed``); ``optuna``: Tune's ``OptunaSearch`` (TPE), told each result."""

    def __init__(self, spec: SweepSpec) -> None:
        import numpy as np
        from ray.tune.search.variant_generator import generate_variants

        space = _tune_space(spec)
        self.left = spec.trials
        self.optuna: Any = None
        self.points: list[dict[str, Any]] = []
        if spec.search == "optuna":
            from ray.tune.search.optuna import OptunaSearch

            self.optuna = OptunaSearch(space=space, metric=METRIC, mode="max", seed=spec.seed)
        elif spec.search == "grid":
            self.points = [v["config"] for _, v in generate_variants({"config": space})]
        else:
            rng = np.random.default_rng(spec.seed)
            for _ in range(spec.samples):
                _, variant = next(generate_variants({"config": space}, random_state=rng))
                self.points.append(variant["config"])

    def suggest(self, trial_id: str) -> dict[str, Any] | None:
        """The next point to try, or None once the search has given all of its trials."""
        if self.left == 0:
            return None
        self.left -= 1
        if self.optuna is not None:
            return dict(self.optuna.suggest(trial_id))
        return self.points.pop(0)

    def complete(self, trial_id: str, result: dict[str, Any] | None) -> None:
        """A trial's result (None: it failed), for a search that adapts to them."""
        if self.optuna is not None:
            self.optuna.on_trial_complete(trial_id, result, error=result is None)


def run_sweep(
    spec: SweepSpec,
    recordings_dir: Path,
    out_dir: Path | None = None,
    address: str | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run the sweep on Ray Tune, write its CSV and figure, save the best as a preset.

    Returns ``preset``, ``best`` (``config``, ``params``: the preset's learner
    parameters, ``return``, ``reached``, each task's return), ``defaults`` (the
    default parameters' metrics, or None), ``improvement`` (best − defaults
    return), ``trials``, ``failed``, ``csv``, ``figure``, ``runtime`` (``local`` or
    the address), ``startup_s`` (starting or joining Ray, the recordings read meanwhile)
    and ``wall_s``.
    ``progress(fraction, message, data)`` after each trial, ``data`` = {``done``,
    ``total``, ``best``}."""
    import ray

    report = progress or (lambda f, m, d=None: None)
    t0 = time.perf_counter()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    out = Path(out_dir) if out_dir else Path(recordings_dir) / "sweeps" / f"{spec.name}-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    total = spec.trials
    log = _TrialLog(tuple(spec.space.dims), total, report)

    report(0.0, "reading the pilot recordings, starting Ray", None)
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(ThreadPoolExecutor(1))  # all three while Ray starts
        reading = pool.submit(read_demonstrations, recordings_dir, spec.recordings)
        searching = pool.submit(_Search, spec)
        pool.submit(figure_library)
        t_ray = time.perf_counter()
        where = stack.enter_context(ray_runtime(address))
        startup_s = time.perf_counter() - t_ray
        demos, search = reading.result(), searching.result()
        report(0.05, f"running {total} trials on Ray ({where})", None)
        defaults = _run_trials(ray, spec, demos, search, log)
    rows = log.rows
    write_csv(out / "results.csv", rows)
    scored = [r for r in rows if isinstance(r.get(METRIC), float)]
    if not scored:
        raise RuntimeError(f"every trial failed ({len(rows)}): {log.first_error}")
    top = max(scored, key=lambda r: r[METRIC])
    config = {k: top[k] for k in spec.space.dims}
    params = AirshipLearnerParams.from_dict(learner_params(config)).as_dict()
    write_figure(out / "results.png", scored, defaults[METRIC] if defaults else None, spec.name)
    best = {"config": config, "params": params, **metrics(top)}
    preset = {
        "name": spec.name,
        "params": params,
        "practice": practice_params(spec.practice, config),
        "return": top[METRIC],
        "defaults_return": defaults[METRIC] if defaults else None,
        "tasks": list(spec.tasks),
        "created_at": stamp,
        "results": str(out),
    }
    save_preset(recordings_dir, preset)
    report(1.0, f"best {top[METRIC]:.2f}, saved preset {spec.name}", None)
    return {
        "preset": spec.name,
        "best": best,
        "defaults": defaults,
        "improvement": None if defaults is None else top[METRIC] - defaults[METRIC],
        "trials": len(rows),
        "failed": len(rows) - len(scored),
        "csv": str(out / "results.csv"),
        "figure": str(out / "results.png"),
        "runtime": where,
        "startup_s": startup_s,
        "wall_s": time.perf_counter() - t0,
    }


def _run_trials(
    ray: Any, spec: SweepSpec, demos: list[Any], search: _Search, log: _TrialLog
) -> dict[str, Any] | None:
    """Every trial of ``search`` on Ray: one actor (:class:`TrialWorker`) per CPU of the
    runtime (at most ``max_concurrent``, at most one per trial), each running the trials it
    is given one after another, the next point asked for as soon as an actor is free; each
    result to ``log`` and the search. The default parameters' trial first when the spec
    compares them; returns their metrics (or None)."""
    cpus = int(ray.cluster_resources().get("CPU", 1))
    jobs = spec.trials + int(spec.compare_defaults)
    actor = ray.remote(num_cpus=1)(TrialWorker)
    demos_ref = ray.put(demos)
    setup = (demos_ref, list(spec.tasks), list(spec.seeds), spec.practice)
    idle = [actor.remote(*setup) for _ in range(max(1, min(spec.max_concurrent or cpus, jobs)))]
    running: dict[Any, tuple[Any, str, dict[str, Any] | None]] = {}
    if spec.compare_defaults:
        worker = idle.pop()
        running[worker.run.remote({})] = (worker, "defaults", None)
    defaults = None
    count = 0
    while True:
        while idle and (config := search.suggest(str(count))) is not None:
            worker = idle.pop()
            running[worker.run.remote(config)] = (worker, str(count), config)
            count += 1
        if not running:
            return defaults
        (ref,), _ = ray.wait(list(running), num_returns=1)
        worker, trial_id, config = running.pop(ref)
        try:
            result: dict[str, Any] | None = metrics(ray.get(ref))
        except ray.exceptions.RayError as e:
            if config is None:
                raise
            result = None
            log.first_error = log.first_error or str(e).strip().splitlines()[-1]
            if isinstance(e, ray.exceptions.RayActorError):  # the actor died: a new one
                worker = actor.remote(*setup)
        idle.append(worker)
        if config is None:
            defaults = result
            continue
        search.complete(trial_id, result)
        log.add(config, result if result is not None else {"error": "failed"})


class _TrialLog:
    """Every finished trial's row, in the order they finished, reported as they come."""

    def __init__(self, dims: tuple[str, ...], total: int, report: Progress) -> None:
        self.dims, self.total, self.report = dims, total, report
        self.rows: list[dict[str, Any]] = []
        self.first_error: str | None = None

    def add(self, config: dict[str, Any], metrics: dict[str, Any]) -> None:
        self.rows.append({"trial": len(self.rows) + 1, **config, **metrics})
        scored = [r for r in self.rows if isinstance(r.get(METRIC), float)]
        top = max(scored, key=lambda r: r[METRIC]) if scored else None
        best = None
        if top is not None:
            config = {k: top[k] for k in self.dims}
            best = {"return": top[METRIC], "reached": top["reached"], "config": config}
        done = len(self.rows)
        msg = f"{done}/{self.total} trials" + (f", best {top[METRIC]:.2f}" if top else "")
        data = {"done": done, "total": self.total, "best": best}
        self.report(0.05 + 0.9 * done / self.total, msg, data)


def sweep_job(
    ctx: Any, recordings_dir: str, spec: dict[str, Any], address: str | None = None
) -> dict[str, Any]:
    """Job-runner entry (``server.learning.jobs``): :func:`run_sweep`'s result."""
    exit_on_sigterm()
    checked = parse_spec(spec, Path(recordings_dir))
    return run_sweep(checked, Path(recordings_dir), address=address, progress=ctx.progress)
