"""The parameters a sweep may search, and a trial's point mapped onto the learner's and
practice's parameters (DESIGN.md §8)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from learner.airship.features import UNITS
from learner.airship.params import AirshipLearnerParams, UnitParams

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


def check_point(config: dict[str, Any], practice: dict[str, Any]) -> None:
    """ValueError if the learner or practice would refuse these parameters."""
    from learner.airship.practice import PracticeParams

    AirshipLearnerParams.from_dict(learner_params(config))
    p = practice_params(practice, config)
    flights = p.pop("flights", 0)
    if isinstance(flights, bool) or not isinstance(flights, int) or not 0 <= flights <= 200:
        raise ValueError(f"practice.flights = {flights!r} is out of range 0-200")
    PracticeParams(**{"flights": max(flights, 1), **p})
