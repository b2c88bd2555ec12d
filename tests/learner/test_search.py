"""learner.search: the spaces and the search loop that the automatic choice and sweeps share."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from learner.search import (
    IntRange,
    LogUniform,
    Space,
    Trial,
    Uniform,
    Values,
    best,
    dimension,
    evaluate,
)


def test_grid_is_every_combination_in_itertools_product_order() -> None:
    space = Space({"a": Values((1, 2)), "b": Values(("x", "y", "z"))})
    expected = [{"a": a, "b": b} for a, b in itertools.product((1, 2), ("x", "y", "z"))]
    assert space.grid() == expected


def test_a_grid_over_a_range_is_refused() -> None:
    with pytest.raises(ValueError, match="b is a range"):
        Space({"a": Values((1,)), "b": Uniform(0.0, 1.0)}).grid()


def test_samples_follow_their_distributions() -> None:
    space = Space(
        {
            "u": Uniform(2.0, 4.0),
            "l": LogUniform(0.01, 100.0),
            "i": IntRange(1, 3),
            "v": Values((7,)),
        }
    )
    rng = np.random.default_rng(0)
    points = [space.sample(rng) for _ in range(4000)]
    u = np.array([p["u"] for p in points])
    logs = np.log10([p["l"] for p in points])
    ints = [p["i"] for p in points]
    assert u.min() >= 2.0 and u.max() <= 4.0
    # uniform on [2, 4]: mean 3, sd 2/sqrt(12); log10 uniform on [-2, 2]: mean 0
    assert abs(u.mean() - 3.0) < 4 * (2 / math.sqrt(12)) / math.sqrt(4000)
    assert abs(logs.mean()) < 4 * (4 / math.sqrt(12)) / math.sqrt(4000)
    assert sorted(set(ints)) == [1, 2, 3] and {p["v"] for p in points} == {7}


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"values": []}, "empty list"),
        ({"uniform": [1.0, 1.0]}, "need low < high"),
        ({"loguniform": [0.0, 1.0]}, "0 < low < high"),
        ({"int": [1.5, 3]}, "must be integers"),
        ({"normal": [0, 1]}, "unknown kind"),
        ({"values": [1], "uniform": [0, 1]}, "exactly one"),
    ],
)
def test_bad_dimensions_are_named(spec: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        dimension(spec)


def test_an_empty_space_is_refused() -> None:
    with pytest.raises(ValueError, match="empty"):
        Space({})


def test_evaluate_and_best() -> None:
    trials = evaluate(Space({"x": Values((-1.0, 0.5, 2.0))}).grid(), lambda c: (c["x"] - 0.4) ** 2)
    assert [t.score for t in trials] == pytest.approx([1.96, 0.01, 2.56])
    assert best(trials).config == {"x": 0.5}
    assert best(trials, "max").config == {"x": 2.0}
    assert best([Trial({}, math.nan), Trial({"k": 1}, 3.0)]).config == {"k": 1}
