"""The controller's tuning script (server/controller_tuning.py): seeded, reproducible, and
it keeps the best flight it saw."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli.controller_tuning import POPSIZE, main, score, tune
from sim.controller import Gains, hand_gains


def test_the_same_seed_gives_the_same_search(tmp_path: Path) -> None:
    out = tmp_path / "gains.json"
    out.write_text(json.dumps({"families": {}}))
    assert (
        main(
            [
                "--family",
                "waypoint-z",
                "--flights",
                str(1 + POPSIZE),
                "--seed",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    entry = json.loads(out.read_text())["families"]["waypoint-z"]
    again = tune("waypoint-z", 1 + POPSIZE, seed=3)
    assert again.gains == Gains.from_dict(entry["gains"]) and again.return_ == entry["return"]
    assert entry["flights"] == 1 + POPSIZE and entry["seed"] == 3
    # the start is the hand gains, and the search keeps the best flight it flew
    start_score, start_return, legs = score("waypoint-z-1.0", hand_gains())
    assert entry["start_return"] == start_return and legs == 1
    assert again.score >= start_score


def test_bad_requests_are_refused() -> None:
    with pytest.raises(ValueError, match="not tuned"):
        tune("waypoint-q", 20)
    with pytest.raises(ValueError, match="flights must be"):
        tune("waypoint-z", POPSIZE)
