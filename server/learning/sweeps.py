"""Sweeps: learner parameters × seeds × tasks searched on Ray Tune (DESIGN.md §5, §6, §8).

A sweep spec (TOML or JSON, :func:`parse_spec`) names a search space over the
learner's parameters (:data:`PARAMETERS`), the tasks every trial flies, the
practice seeds and a search: ``grid`` (every combination of listed values),
``random`` (``samples`` points drawn) or ``optuna`` (``samples`` points chosen
by Optuna's TPE, through Ray Tune's ``OptunaSearch``). The space is a
:class:`learner.search.Space`, the one kind of space the learner's own
automatic choice searches (:mod:`learner.airship.tuning`).

A trial (:func:`run_trial`) trains a learner from the pilot recordings with
the trial's parameters, practises each task ``practice.flights`` times per
seed when asked (:func:`learner.airship.practice.practise`), and flies each
task greedily: its score is the mean whole-task return (Eq. 2.1) over tasks ×
seeds (higher is better), with the share reached and each task's return.

Where it runs (:func:`ray_runtime`): an embedded Ray started for the sweep and
stopped after it (``num_cpus`` the machine's cores, a 200 MB object store, no
dashboard; :mod:`server.learning.ray_reaper` ends every Ray process if the
sweep's process dies), or an existing cluster at ``address`` / ``RAY_ADDRESS``.

Results (:func:`run_sweep`): every trial's row in ``results.csv`` and a figure
``results.png`` (each trial's score, the best so far, the defaults) in
``<recordings>/sweeps/<name>-<time>/``; the best parameters saved as the
learner preset ``<recordings>/presets/<name>.json`` that ``POST /api/training``
and `airship-studio train --preset` accept (:func:`load_preset`).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from learner.airship.features import UNITS
from learner.airship.params import AirshipLearnerParams, UnitParams
from learner.search import Dimension, Space, Values, dimension, extremes
from server.learning.jobs import JobRequestError
from server.recording import store

#: the searches a spec may name
SEARCHES = ("grid", "random", "optuna")
#: the learner's own top-level parameters a sweep may search
TOP_PARAMETERS = ("decision_period_s", "hold_s", "values", "replay_sweeps", "replay_tol")
#: each unit's scalar parameters a sweep may search (``<unit>.<name>``)
UNIT_PARAMETERS = tuple(
    f.name for f in fields(UnitParams) if f.name not in ("state_weights", "action_weights")
)
#: the practice parameters a sweep may search or fix (``practice.<name>``)
PRACTICE_PARAMETERS = ("flights", "offset")
#: every searchable parameter name; ``<unit>.state_weights.<feature>`` is the diagonal entry
#: of M (Eq. 3.2) of that state feature, 1/unit²
PARAMETERS = (
    *TOP_PARAMETERS,
    *(f"{u}.{p}" for u in UNITS for p in UNIT_PARAMETERS),
    *(f"{u}.state_weights.{s}" for u in UNITS for s in UNITS[u][0]),
    *(f"practice.{p}" for p in PRACTICE_PARAMETERS),
)
#: the keys of a spec
SPEC_KEYS = (
    "name", "search", "samples", "seed", "tasks", "seeds", "recordings", "practice",
    "space", "compare_defaults", "max_concurrent",
)  # fmt: skip
#: most trials one sweep may run
MAX_TRIALS = 1000
#: the embedded runtime's object store, bytes (trials pass only the demonstrations)
OBJECT_STORE_BYTES = 200 * 1024**2
#: the score of a trial (higher is better)
METRIC = "return"

Progress = Callable[..., None]


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec (the module doc; every field as in the spec file).

    Attributes:
        name: the preset the best parameters are saved as (the id alphabet).
        space: the searched parameters (:data:`PARAMETERS`).
        search: one of :data:`SEARCHES`; samples: trials of ``random``/``optuna``
            (a grid runs each combination once); seed: the search's own draws.
        tasks: catalogue ids or task specs every trial flies.
        seeds: practice seeds (each trial practises once per seed).
        recordings: the pilot recordings trials train on (None: every pilot one).
        practice: fixed practice parameters (``flights`` 0: no practice).
        compare_defaults: also score the default parameters (one more trial).
        max_concurrent: most trials at once (None: as many as the CPUs).
    """

    name: str
    space: Space
    tasks: tuple[Any, ...]
    search: str = "grid"
    samples: int = 1
    seed: int = 0
    seeds: tuple[int, ...] = (0,)
    recordings: tuple[str, ...] | None = None
    practice: dict[str, Any] = field(default_factory=dict)
    compare_defaults: bool = True
    max_concurrent: int | None = None

    @property
    def trials(self) -> int:
        """Trials the search runs (the defaults' not counted)."""
        return len(self.space.grid()) if self.search == "grid" else self.samples

    def as_dict(self) -> dict[str, Any]:
        """The spec as it would be written (``space`` as its dimension specs)."""
        out = asdict(self)
        out["space"] = {k: _dimension_spec(d) for k, d in self.space.dims.items()}
        out["tasks"], out["seeds"] = list(self.tasks), list(self.seeds)
        out["recordings"] = None if self.recordings is None else list(self.recordings)
        return out


def _dimension_spec(d: Dimension) -> dict[str, Any]:
    if isinstance(d, Values):
        return {"values": list(d.values)}
    kind = {"Uniform": "uniform", "LogUniform": "loguniform", "IntRange": "int"}
    return {kind[type(d).__name__]: [d.low, d.high]}


# ---- parameters ------------------------------------------------------------------------------


def learner_params(config: dict[str, Any]) -> dict[str, Any]:
    """The ``AirshipLearnerParams.from_dict`` body of a trial's ``config`` (its
    ``practice.*`` keys left out); a state weight replaces the default's entry."""
    defaults = AirshipLearnerParams()
    out: dict[str, Any] = {}
    for key, value in config.items():
        parts = key.split(".")
        if parts[0] == "practice":
            continue
        if len(parts) == 1:
            out[key] = value
            continue
        unit = out.setdefault(parts[0], {})
        if len(parts) == 2:
            unit[parts[1]] = value
        else:
            weights = list(unit.get("state_weights", getattr(defaults, parts[0]).state_weights))
            weights[UNITS[parts[0]][0].index(parts[2])] = float(value)
            unit["state_weights"] = weights
    return out


def practice_params(spec_practice: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """The fixed practice parameters overridden by the trial's ``practice.*`` values."""
    out = dict(spec_practice)
    out.update({k.split(".", 1)[1]: v for k, v in config.items() if k.startswith("practice.")})
    return out


def _check_point(config: dict[str, Any], practice: dict[str, Any]) -> None:
    """ValueError if the learner or practice would refuse these parameters."""
    from learner.airship.practice import PracticeParams

    AirshipLearnerParams.from_dict(learner_params(config))
    p = practice_params(practice, config)
    flights = p.pop("flights", 0)
    if isinstance(flights, bool) or not isinstance(flights, int) or not 0 <= flights <= 200:
        raise ValueError(f"practice.flights = {flights!r} is out of range 0-200")
    PracticeParams(**{"flights": max(flights, 1), **p})


# ---- the spec --------------------------------------------------------------------------------


def load_spec_file(path: Path) -> dict[str, Any]:
    """A spec file's content (``.toml``, else JSON); ValueError naming the problem."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text) if str(path).endswith(".toml") else json.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:
        raise ValueError(
            f"{path} is not valid {'TOML' if str(path).endswith('.toml') else 'JSON'}: {exc}"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a spec is an object of keys")
    return data


def parse_spec(data: dict[str, Any], recordings_dir: Path) -> SweepSpec:
    """Check a spec before anything runs; JobRequestError (422, 404 for an unknown task
    id or recording) names the first problem."""
    from server.learning.training import check_request
    from sim import make_task

    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise JobRequestError(
            f"unknown spec key(s): {', '.join(unknown)}; known: {', '.join(SPEC_KEYS)}"
        )
    name = data.get("name")
    if not isinstance(name, str) or not store.ID_PATTERN.fullmatch(name):
        raise JobRequestError("name must be 1-64 characters from A-Z a-z 0-9 _ - (the preset id)")
    search = data.get("search", "grid")
    if search not in SEARCHES:
        raise JobRequestError(f"search = {search!r} is not one of {', '.join(SEARCHES)}")
    raw_space = data.get("space")
    if not isinstance(raw_space, dict) or not raw_space:
        raise JobRequestError("the search space is empty: name at least one parameter in space")
    dims: dict[str, Dimension] = {}
    for key, spec in raw_space.items():
        if key not in PARAMETERS:
            raise JobRequestError(
                f"unknown parameter {key!r} in space; searchable: {', '.join(PARAMETERS)}"
            )
        try:
            dims[key] = dimension(spec)
        except ValueError as exc:
            raise JobRequestError(f"space.{key}: {exc}") from None
    space = Space(dims)
    practice = data.get("practice", {})
    if not isinstance(practice, dict) or set(practice) - set(PRACTICE_PARAMETERS):
        raise JobRequestError(f"practice takes only {', '.join(PRACTICE_PARAMETERS)}")
    for key, dim in dims.items():  # every listed value and each range's ends
        for value in extremes(dim):
            try:
                _check_point({key: value}, practice)
            except (ValueError, TypeError) as exc:
                raise JobRequestError(f"space.{key} = {value!r}: {exc}") from None
    try:
        _check_point({}, practice)
    except (ValueError, TypeError) as exc:
        raise JobRequestError(f"practice: {exc}") from None
    samples = data.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= MAX_TRIALS:
        raise JobRequestError(f"samples = {samples!r} is out of range 1-{MAX_TRIALS}")
    if search == "grid":
        if "samples" in data:
            raise JobRequestError("a grid runs each combination once: give no samples")
        try:
            trials = len(space.grid())
        except ValueError as exc:
            raise JobRequestError(f"grid search: {exc} (use random or optuna)") from None
        if trials > MAX_TRIALS:
            raise JobRequestError(f"the grid has {trials} points, more than {MAX_TRIALS}")
    tasks = data.get("tasks")
    if not isinstance(tasks, list) or not tasks:
        raise JobRequestError("tasks must be a non-empty list of task ids or specs")
    for task in tasks:
        try:
            make_task(task)
        except (ValueError, TypeError) as exc:
            raise JobRequestError(str(exc), 404 if isinstance(task, str) else 422) from None
    seeds = data.get("seeds", [0])
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**32 for s in seeds)
        or len(set(seeds)) != len(seeds)
    ):
        raise JobRequestError("seeds must be a non-empty list of distinct integers 0-2^32")
    practises = practice.get("flights", 0) > 0 or "practice.flights" in dims
    if len(seeds) > 1 and not practises:
        raise JobRequestError("seeds only change practice: give practice.flights or one seed")
    recordings = data.get("recordings")
    if recordings is not None:
        if not isinstance(recordings, list) or not all(isinstance(r, str) for r in recordings):
            raise JobRequestError("recordings must be a list of recording ids")
        check_request(recordings_dir, recordings, {})
    elif not any(r["source"] == "pilot" for r in store.list_recordings(recordings_dir)):
        raise JobRequestError(f"no pilot recordings in {recordings_dir} to train on")
    max_concurrent = data.get("max_concurrent")
    if max_concurrent is not None and (
        isinstance(max_concurrent, bool)
        or not isinstance(max_concurrent, int)
        or max_concurrent < 1
    ):
        raise JobRequestError(f"max_concurrent = {max_concurrent!r} must be an integer >= 1")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise JobRequestError(f"seed = {seed!r} is out of range 0-2^32")
    compare = data.get("compare_defaults", True)
    if not isinstance(compare, bool):
        raise JobRequestError("compare_defaults must be true or false")
    return SweepSpec(
        name=name,
        space=space,
        tasks=tuple(tasks),
        search=search,
        samples=samples if search != "grid" else 1,
        seed=seed,
        seeds=tuple(seeds),
        recordings=None if recordings is None else tuple(recordings),
        practice=dict(practice),
        compare_defaults=compare,
        max_concurrent=max_concurrent,
    )


# ---- one trial -------------------------------------------------------------------------------


def read_demonstrations(recordings_dir: Path, ids: Sequence[str] | None) -> list[Any]:
    """The trials' training data: the named pilot recordings, or every pilot one."""
    from server.learning.training import load_demonstration, pilot_recording_ids

    chosen = list(ids) if ids is not None else pilot_recording_ids(recordings_dir)
    return [load_demonstration(store.recording_path(recordings_dir, i)) for i in chosen]


def run_trial(
    config: dict[str, Any],
    demos: Sequence[Any],
    tasks: Sequence[Any],
    seeds: Sequence[int] = (0,),
    practice: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train with ``config``'s parameters, practise and fly each task (the module doc).

    Returns ``return`` (mean whole-task return over tasks × seeds), ``reached``
    (the share of those flights in the final box at the end), ``return:<task>``
    (each task's mean over seeds) and ``wall_s``."""
    from learner.airship import AirshipLearner
    from learner.airship.practice import PracticeParams, fly, practise
    from sim import make_task

    t0 = time.perf_counter()
    learner = AirshipLearner(AirshipLearnerParams.from_dict(learner_params(config)))
    learner.train(list(demos))
    p = practice_params(practice or {}, config)
    flights = int(p.pop("flights", 0))
    returns: dict[str, list[float]] = {}
    reached = []
    for ref in tasks:
        task = make_task(ref)
        for seed in seeds if flights else seeds[:1]:
            if flights:
                _, result = practise(learner, task, PracticeParams(flights=flights, seed=seed, **p))
                ret, hit = result.final["return"], result.final["reached"]
            else:
                flight = fly(learner, task)
                ret, hit = flight.return_, flight.reached
            returns.setdefault(task.id, []).append(float(ret))
            reached.append(bool(hit))
    every = [r for rs in returns.values() for r in rs]
    return {
        METRIC: sum(every) / len(every),
        "reached": sum(reached) / len(reached),
        **{f"return:{k}": sum(v) / len(v) for k, v in returns.items()},
        "wall_s": time.perf_counter() - t0,
    }


def _tune_trial(config: dict[str, Any], demos: Any = None, setup: Any = None) -> None:
    """A Ray Tune function trainable: :func:`run_trial`, reported once."""
    from ray import tune

    tune.report(run_trial(config, demos, setup["tasks"], setup["seeds"], setup["practice"]))


# ---- the runtime -----------------------------------------------------------------------------


@contextlib.contextmanager
def ray_runtime(address: str | None = None) -> Iterator[str]:
    """Ray for one sweep; yields where it runs (``local`` or the cluster's address).

    ``address`` (else ``RAY_ADDRESS``): connect to that cluster. Neither: start an
    embedded runtime in a fresh temporary folder, with :mod:`server.learning.ray_reaper`
    watching this process, and stop it after (its processes killed whatever happens)."""
    import ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address, log_to_driver=False, logging_level="error")
        try:
            yield address
        finally:
            ray.shutdown()
        return
    temp_dir = f"/tmp/ray-as-{uuid.uuid4().hex[:8]}"
    reaper = subprocess.Popen(
        [sys.executable, "-m", "server.learning.ray_reaper", str(os.getpid()), temp_dir],
        stdin=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    try:
        ray.init(
            num_cpus=os.cpu_count() or 1,
            object_store_memory=OBJECT_STORE_BYTES,
            include_dashboard=False,
            log_to_driver=False,
            logging_level="error",
            _temp_dir=temp_dir,
        )
        yield "local"
    finally:
        with contextlib.suppress(Exception):
            ray.shutdown()
        assert reaper.stdin is not None
        reaper.stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            reaper.wait(10.0)


def _exit_on_sigterm() -> None:
    """SIGTERM (a cancelled job, a stopping server) ends this process at once; the reaper
    then ends the embedded runtime."""

    def die(signum: int, frame: Any) -> None:
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, die)


# ---- the sweep -------------------------------------------------------------------------------


def _tune_space(spec: SweepSpec) -> dict[str, Any]:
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


def presets_dir(recordings_dir: Path) -> Path:
    """Where learner presets live: ``presets/`` in the recordings folder."""
    return Path(recordings_dir) / "presets"


def load_preset(recordings_dir: Path, name: str) -> dict[str, Any]:
    """A preset's learner parameters; FileNotFoundError if there is none."""
    try:
        store.validate_id(name)
        return dict(
            json.loads((presets_dir(recordings_dir) / f"{name}.json").read_text())["params"]
        )
    except (store.InvalidRecordingId, OSError, ValueError, KeyError):
        raise FileNotFoundError(f"no learner preset {name!r}") from None


def list_presets(recordings_dir: Path) -> list[dict[str, Any]]:
    """Every readable preset (its file), by name."""
    out = []
    for path in sorted(presets_dir(recordings_dir).glob("*.json")):
        with contextlib.suppress(OSError, ValueError):
            out.append(json.loads(path.read_text()))
    return out


def _save_preset(recordings_dir: Path, record: dict[str, Any]) -> Path:
    folder = presets_dir(recordings_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{record['name']}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, path)
    return path


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def _write_figure(path: Path, rows: list[dict[str, Any]], default: float | None, name: str) -> None:
    """Each trial's score in the order it finished, the best so far, the defaults' score."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scores = [r[METRIC] for r in rows if isinstance(r.get(METRIC), float)]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    ax.plot(range(1, len(scores) + 1), scores, "o", ms=4, label="trial")
    best = [max(scores[: i + 1]) for i in range(len(scores))]
    ax.step(range(1, len(scores) + 1), best, where="post", label="best so far")
    if default is not None:
        ax.axhline(default, color="0.4", ls="--", lw=1, label="defaults")
    ax.set_xlabel("trial (in the order it finished)")
    ax.set_ylabel("mean whole-task return")
    ax.set_title(f"sweep {name}")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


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
    the address), ``startup_s`` (starting or joining Ray) and ``wall_s``.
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
    report(0.0, "reading the pilot recordings", None)
    demos = read_demonstrations(recordings_dir, spec.recordings)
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
                self.log.add(trial.config, _metrics(trial.last_result or {}))

        def on_trial_error(self, iteration: int, trials: Any, trial: Any, **info: Any) -> None:
            if self.log is not None:
                self.log.add(trial.config, {"error": "failed"})

    t_ray = time.perf_counter()
    with ray_runtime(address) as where:
        startup_s = time.perf_counter() - t_ray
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
        defaults = _metrics(ray.get(default_ref)) if default_ref is not None else None
    rows = log.rows
    _write_csv(out / "results.csv", rows)
    scored = [r for r in rows if isinstance(r.get(METRIC), float)]
    if not scored:
        raise RuntimeError(f"every trial failed ({len(rows)}); see {out / 'ray'}")
    top = max(scored, key=lambda r: r[METRIC])
    config = {k: top[k] for k in spec.space.dims}
    params = AirshipLearnerParams.from_dict(learner_params(config)).as_dict()
    _write_figure(out / "results.png", scored, defaults[METRIC] if defaults else None, spec.name)
    best = {"config": config, "params": params, **_metrics(top)}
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
    _save_preset(recordings_dir, preset)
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


def _metrics(result: dict[str, Any]) -> dict[str, Any]:
    """A trial's own metrics (Tune adds its bookkeeping to what a trial reports)."""
    return {
        k: v
        for k, v in result.items()
        if k in (METRIC, "reached", "wall_s") or k.startswith("return:")
    }


def sweep_job(
    ctx: Any, recordings_dir: str, spec: dict[str, Any], address: str | None = None
) -> dict[str, Any]:
    """Job-runner entry (``server.learning.jobs``): :func:`run_sweep`'s result."""
    _exit_on_sigterm()
    checked = parse_spec(spec, Path(recordings_dir))
    return run_sweep(checked, Path(recordings_dir), address=address, progress=ctx.progress)


# ---- CLI -------------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    from server.settings import default_recordings_dir

    parser.add_argument("spec", type=Path, help="the sweep spec, SPEC.toml or SPEC.json")
    parser.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster (e.g. 127.0.0.1:6379; default RAY_ADDRESS, "
        "else an embedded Ray for this sweep)",
    )
    parser.add_argument(
        "--recordings-dir",
        type=Path,
        default=default_recordings_dir(),
        help="the pilot recordings, and where sweeps/ and presets/ go (default: as the studio)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="results folder (default <recordings>/sweeps/…)"
    )


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    try:
        spec = parse_spec(load_spec_file(args.spec), args.recordings_dir)
    except (ValueError, JobRequestError) as exc:
        print(f"airship-studio sweep: {exc}", file=sys.stderr)
        return 2
    try:
        import ray  # noqa: F401
    except ImportError:
        print(
            "airship-studio sweep: needs Ray: pip install 'airship-studio[sweep]'", file=sys.stderr
        )
        return 2
    _exit_on_sigterm()
    with tqdm(
        total=spec.trials,
        unit="trial",
        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} {elapsed} {postfix}",
    ) as bar:

        def progress(f: float, msg: str, data: dict[str, Any] | None = None) -> None:
            if data is not None:
                bar.n = data["done"]
                bar.refresh()
            bar.set_postfix_str(msg[:60])

        result = run_sweep(spec, args.recordings_dir, args.out, args.address, progress)
    shown = {k: v for k, v in result.items() if k != "best"}
    shown["best"] = {k: v for k, v in result["best"].items() if k != "params"}
    print(json.dumps(shown, indent=1))
    if result["failed"]:
        print(f"airship-studio sweep: {result['failed']} trial(s) failed", file=sys.stderr)
    return 0
