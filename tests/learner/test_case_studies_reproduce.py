"""`airship-studio reproduce`: the case registry, the files it writes, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main, reproduce


def test_quick_run_writes_summary_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--cases", "ch3-discrete", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    case = summary["cases"]["ch3-discrete"]
    assert summary["seed"] == 0 and summary["quick"] is True
    # Demonstration returns in closed form (±40 % = 1 δ a move): -3 from s = -3, -6 from s = +4.
    assert case["numbers"]["returns"]["s0=-3"]["demonstration"] == -3.0
    assert case["numbers"]["returns"]["s0=+4"]["demonstration"] == -6.0
    assert case["notes"]
    for file in case["figures"]:
        assert (out / file).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_seed_same_numbers() -> None:
    case = reproduce.CASES["ch3-discrete"]
    na, nb, nc = (case(True, seed).numbers for seed in (4, 4, 5))
    for n in (na, nb, nc):
        n.pop("run_time_s")
    assert na == nb
    assert na != nc  # the seed does reach the exploration


def test_unknown_case_is_refused_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["reproduce", "--cases", "ch3-discrete,nope", "--out", str(out)]) == 2
    assert not out.exists()
    with pytest.raises(ValueError, match="nope"):
        reproduce.parse_cases("nope")
