"""Search spaces and the search loop: the one way the project searches parameters.

A :class:`Space` names each searched parameter's :data:`Dimension` (a list of
values, a uniform or log-uniform range, an integer range); :meth:`Space.grid`
is every combination of listed values, :meth:`Space.sample` one random point.
:func:`evaluate` runs an objective over points one after another and
:func:`best` picks the lowest (or highest) score. The learner's automatic
choice of h and weights (:mod:`learner.airship.tuning`) searches with these in
one process; the studio's sweeps (``server.learning.sweeps``) run the same
spaces' points as Ray Tune trials, each trial a call of the same kind of
objective.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Mode = Literal["min", "max"]


@dataclass(frozen=True)
class Values:
    """One of the listed values (a grid axis, or a choice in a random search)."""

    values: tuple[Any, ...]

    def __post_init__(self) -> None:
        if not self.values:
            raise ValueError("an empty list of values")


@dataclass(frozen=True)
class Uniform:
    """A float drawn uniformly from [low, high]."""

    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"an empty range [{self.low}, {self.high}]: need low < high")


@dataclass(frozen=True)
class LogUniform:
    """A float whose logarithm is uniform on [ln low, ln high] (0 < low < high)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.high) and 0 < self.low < self.high):
            raise ValueError(f"log range [{self.low}, {self.high}]: need 0 < low < high")


@dataclass(frozen=True)
class IntRange:
    """An integer drawn uniformly from low..high (both included)."""

    low: int
    high: int

    def __post_init__(self) -> None:
        if not self.low < self.high:
            raise ValueError(f"an empty integer range {self.low}..{self.high}: need low < high")


Dimension = Values | Uniform | LogUniform | IntRange


def dimension(spec: Mapping[str, Any]) -> Dimension:
    """A dimension from its spec: ``{"values": [...]}``, ``{"uniform": [lo, hi]}``,
    ``{"loguniform": [lo, hi]}`` or ``{"int": [lo, hi]}``; ValueError names the problem."""
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise ValueError("give exactly one of values, uniform, loguniform, int")
    ((kind, arg),) = spec.items()
    if kind == "values":
        if not isinstance(arg, list | tuple):
            raise ValueError("values must be a list")
        return Values(tuple(arg))
    kinds: dict[str, Callable[..., Dimension]] = {
        "uniform": Uniform,
        "loguniform": LogUniform,
        "int": IntRange,
    }
    if kind not in kinds:
        raise ValueError(f"unknown kind {kind!r}: one of values, uniform, loguniform, int")
    if not isinstance(arg, list | tuple) or len(arg) != 2:
        raise ValueError(f"{kind} must be [low, high]")
    if kind == "int":
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in arg):
            raise ValueError("int bounds must be integers")
        return IntRange(int(arg[0]), int(arg[1]))
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in arg):
        raise ValueError(f"{kind} bounds must be numbers")
    return kinds[kind](float(arg[0]), float(arg[1]))


def extremes(dim: Dimension) -> tuple[Any, ...]:
    """The points that bound a dimension: every listed value, or a range's two ends."""
    return dim.values if isinstance(dim, Values) else (dim.low, dim.high)


@dataclass(frozen=True)
class Space:
    """Named dimensions, in order; at least one."""

    dims: dict[str, Dimension] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.dims:
            raise ValueError("the search space is empty: name at least one parameter")

    def grid(self) -> list[dict[str, Any]]:
        """Every combination of the listed values, the last dimension fastest;
        ValueError when a dimension is a range (a grid needs listed values)."""
        ranges = [k for k, d in self.dims.items() if not isinstance(d, Values)]
        if ranges:
            raise ValueError(f"a grid needs listed values; {', '.join(ranges)} is a range")
        axes = [d.values for d in self.dims.values() if isinstance(d, Values)]
        return [dict(zip(self.dims, combo, strict=True)) for combo in itertools.product(*axes)]

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """One random point: a listed value uniformly, a range by its distribution."""
        point: dict[str, Any] = {}
        for name, d in self.dims.items():
            if isinstance(d, Values):
                point[name] = d.values[int(rng.integers(len(d.values)))]
            elif isinstance(d, Uniform):
                point[name] = float(rng.uniform(d.low, d.high))
            elif isinstance(d, LogUniform):
                point[name] = float(math.exp(rng.uniform(math.log(d.low), math.log(d.high))))
            else:
                point[name] = int(rng.integers(d.low, d.high + 1))
        return point


@dataclass(frozen=True)
class Trial:
    """One evaluated point: its parameters, score and whatever else the objective measured."""

    config: dict[str, Any]
    score: float
    metrics: dict[str, Any] = field(default_factory=dict)


def evaluate(
    configs: Iterable[Mapping[str, Any]],
    objective: Callable[[dict[str, Any]], float | tuple[float, dict[str, Any]]],
) -> list[Trial]:
    """Each point's :class:`Trial`, one after another in this process; ``objective``
    returns a score, or (score, metrics)."""
    trials = []
    for config in configs:
        out = objective(dict(config))
        score, metrics = out if isinstance(out, tuple) else (out, {})
        trials.append(Trial(dict(config), float(score), dict(metrics)))
    return trials


def best(trials: Iterable[Trial], mode: Mode = "min") -> Trial:
    """The trial of the lowest (``min``) or highest (``max``) score; the first on ties
    and NaN never wins. ValueError for no trials."""
    ranked = [t for t in trials if not math.isnan(t.score)]
    if not ranked:
        raise ValueError("no trial with a score")
    sign = 1.0 if mode == "min" else -1.0
    return min(ranked, key=lambda t: sign * t.score)
