"""A sweep run on Ray Tune: its trials, its result files and the preset of its best (DESIGN.md §8).

:func:`run_sweep` turns the spec's space into Tune's (``grid`` → ``grid_search``,
``random`` → Tune's own draws, ``optuna`` → ``OptunaSearch``, TPE), runs every
trial (:func:`server.learning.sweeps.trial.run_trial`) as a Tune function
trainable in the runtime of :func:`server.learning.sweeps.runtime.ray_runtime`,
writes ``results.csv`` and ``results.png`` in ``<recordings>/sweeps/<name>-<time>/``
and saves the best parameters as the learner preset ``<name>``
(:mod:`server.learning.sweeps.presets`).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from learner.airship.params import AirshipLearnerParams
from learner.search import Values
from server.learning.sweeps.params import learner_params, practice_params
from server.learning.sweeps.presets import save_preset
from server.learning.sweeps.results import write_csv, write_figure
from server.learning.sweeps.runtime import exit_on_sigterm, ray_runtime
from server.learning.sweeps.spec import SweepSpec, parse_spec
from server.learning.sweeps.trial import METRIC, metrics, read_demonstrations, run_trial

Progress = Callable[..., None]


def _tune_trial(config: dict[str, Any], demos: Any = None, setup: Any = None) -> None:
    """A Ray Tune function trainable: :func:`run_trial`, reported once."""
    from ray import tune

    tune.report(run_trial(config, demos, setup["tasks"], setup["seeds"], setup["practice"]))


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
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # no experiment table on stdout
    os.environ.setdefault("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", "1")  # results.csv is ours
    import ray
    from ray import tune

    report = progress or (lambda f, m, d=None: None)
    t0 = time.perf_counter()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    out = Path(out_dir) if out_dir else Path(recordings_dir) / "sweeps" / f"{spec.name}-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    setup = {"tasks": list(spec.tasks), "seeds": list(spec.seeds), "practice": spec.practice}
    total = spec.trials
    log = _TrialLog(tuple(spec.space.dims), total, report)

    class Progress(tune.Callback):  # type: ignore[misc]
        """Tune's trial events to the log; pickled with the tuner's state without it."""

        def __init__(self, log: _TrialLog) -> None:
            self.log: _TrialLog | None = log

        def __getstate__(self) -> dict[str, Any]:
            return {"log": None}

        def on_trial_complete(self, iteration: int, trials: Any, trial: Any, **info: Any) -> None:
            if self.log is not None:
                self.log.add(trial.config, metrics(trial.last_result or {}))

        def on_trial_error(self, iteration: int, trials: Any, trial: Any, **info: Any) -> None:
            if self.log is not None:
                self.log.add(trial.config, {"error": "failed"})

    report(0.0, "reading the pilot recordings, starting Ray", None)
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(ThreadPoolExecutor(1))  # the recordings read while Ray starts
        reading = pool.submit(read_demonstrations, recordings_dir, spec.recordings)
        t_ray = time.perf_counter()
        where = stack.enter_context(ray_runtime(address))
        startup_s = time.perf_counter() - t_ray
        demos = reading.result()
        report(0.05, f"running {total} trials on Ray ({where})", None)
        trainable = tune.with_parameters(_tune_trial, demos=demos, setup=setup)
        default_ref = (
            ray.remote(run_trial).remote({}, demos, spec.tasks, spec.seeds, spec.practice)
            if spec.compare_defaults
            else None
        )
        search_alg: Any = None
        if spec.search == "optuna":
            from ray.tune.search.optuna import OptunaSearch

            search_alg = OptunaSearch(metric=METRIC, mode="max", seed=spec.seed)
        elif spec.search == "random":
            from ray.tune.search.basic_variant import BasicVariantGenerator

            search_alg = BasicVariantGenerator(random_state=spec.seed)
        tuner = tune.Tuner(
            trainable,
            param_space=_tune_space(spec),
            tune_config=tune.TuneConfig(
                num_samples=spec.samples,
                search_alg=search_alg,
                max_concurrent_trials=spec.max_concurrent,
                reuse_actors=True,
            ),
            run_config=tune.RunConfig(
                name=f"sweep-{spec.name}",
                storage_path=str(out / "ray"),
                verbose=0,
                callbacks=[Progress(log)],
            ),
        )
        tuner.fit()
        defaults = metrics(ray.get(default_ref)) if default_ref is not None else None
    rows = log.rows
    write_csv(out / "results.csv", rows)
    scored = [r for r in rows if isinstance(r.get(METRIC), float)]
    if not scored:
        raise RuntimeError(f"every trial failed ({len(rows)}); see {out / 'ray'}")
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


class _TrialLog:
    """Every finished trial's row, in the order they finished, reported as they come."""

    def __init__(self, dims: tuple[str, ...], total: int, report: Progress) -> None:
        self.dims, self.total, self.report = dims, total, report
        self.rows: list[dict[str, Any]] = []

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
