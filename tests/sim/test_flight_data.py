"""The flight data of sim.flight_data: fields, columns, reward terms (the attitude
conversions are checked against scipy in tests/server/test_recording.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sim import AirshipState, TaskError, reward
from sim.flight_data import (
    ERROR_COLUMNS,
    ERROR_FIELDS,
    REWARD_TERMS,
    STATE_COLUMNS,
    STATE_FIELDS,
    UNITS,
    reward_rate,
)


def test_fields_are_the_documented_row_layouts_with_a_unit_each() -> None:
    # reference: DESIGN.md §4 / ARCHITECTURE.md ("AirshipState fields, in this order")
    assert STATE_FIELDS == (
        "t",
        "x",
        "y",
        "z",
        "phi",
        "theta",
        "psi",
        "u",
        "v",
        "w",
        "p",
        "q",
        "r",
        "thrust_main",
        "tilt",
        "thrust_tail",
    )
    assert ERROR_FIELDS == ("dx", "dy", "dz", "dpsi", "du", "dv", "dw", "dr")
    assert set(UNITS) == set(STATE_FIELDS + ERROR_FIELDS) and all(UNITS.values())
    assert len(STATE_COLUMNS) == 16 and len(ERROR_COLUMNS) == 8


def test_columns_name_the_rows_of_the_dataclasses() -> None:
    rows = np.random.default_rng(0).normal(size=(5, 16))
    for name in STATE_FIELDS:
        np.testing.assert_array_equal(
            STATE_COLUMNS(rows, name), [getattr(AirshipState(*r), name) for r in rows]
        )
    err = np.random.default_rng(1).normal(size=(3, 2, 8))  # any leading shape
    assert ERROR_COLUMNS(err, "dpsi").shape == (3, 2)
    np.testing.assert_array_equal(ERROR_COLUMNS(err, "dpsi"), err[..., 3])


def test_reward_is_the_closed_form_and_the_sum_of_its_terms() -> None:
    # by hand: dx = 1, dpsi = 0.5, du = 2, q = 1 → −[1 + 0.25 + 0.2·4 + 0.2·1] = −2.25
    s = AirshipState(*[0.0] * 11, 1.0, 0.0, 0.0, 0.0, 0.0)
    e = TaskError(1.0, 0.0, 0.0, 0.5, 2.0)
    assert reward(e, s) == pytest.approx(-2.25, abs=1e-15)
    rng = np.random.default_rng(2)
    state, error = rng.normal(size=(200, 16)), rng.normal(size=(200, 8))
    total = reward_rate(state, error)
    # scalar (dataclasses) and vectorised agree to rounding (Python's x**2 vs numpy's x*x)
    scalar = [reward(TaskError(*e), AirshipState(*s)) for s, e in zip(state, error, strict=True)]
    np.testing.assert_allclose(total, scalar, rtol=1e-15, atol=0)
    # any partition of the terms sums to the reward
    names = list(REWARD_TERMS)
    parts = [reward_rate(state, error, tuple(names[i::3])) for i in range(3)]
    np.testing.assert_allclose(sum(parts), total, rtol=1e-13)
    with pytest.raises(ValueError, match="unknown reward term"):
        reward_rate(state, error, ("dx", "warp"))
