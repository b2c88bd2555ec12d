"""A sweep spec (TOML or JSON), checked before anything runs (DESIGN.md §8).

:func:`parse_spec` names the first problem of a spec as a ``JobRequestError``
(422; 404 for an unknown task id or recording): unknown keys or parameters, an
empty space, values the learner or practice would refuse (every listed value and
each range's ends), a grid too large, bad tasks, seeds or recordings.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from learner.search import Dimension, Space, Values, dimension, extremes
from server.learning.jobs import JobRequestError
from server.learning.sweeps.params import PARAMETERS, PRACTICE_PARAMETERS, check_point
from server.recording import store

#: the searches a spec may name
SEARCHES = ("grid", "random", "optuna")
#: the keys of a spec
SPEC_KEYS = (
    "name", "search", "samples", "seed", "tasks", "seeds", "recordings", "practice",
    "space", "compare_defaults", "max_concurrent",
)  # fmt: skip
#: most trials one sweep may run
MAX_TRIALS = 1000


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
                check_point({key: value}, practice)
            except (ValueError, TypeError) as exc:
                raise JobRequestError(f"space.{key} = {value!r}: {exc}") from None
    try:
        check_point({}, practice)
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
