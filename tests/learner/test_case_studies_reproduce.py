"""`airship-studio reproduce`: the case registry, the files it writes, bad input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from server.cli import main, reproduce


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """`airship-studio reproduce --quick --cases ch3-discrete` (seed 0): its folder and
    summary."""
    out = tmp_path_factory.mktemp("reproduce") / "out"
    assert main(["reproduce", "--quick", "--cases", "ch3-discrete", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_quick_run_writes_summary_and_figures(quick_run: tuple[Path, dict[str, Any]]) -> None:
    out, summary = quick_run
    case = summary["cases"]["ch3-discrete"]
    assert summary["seed"] == 0 and summary["quick"] is True
    # Demonstration returns in closed form (±40 % = 1 δ a move): -3 from s = -3, -6 from s = +4.
    assert case["numbers"]["returns"]["s0=-3"]["demonstration"] == -3.0
    assert case["numbers"]["returns"]["s0=+4"]["demonstration"] == -6.0
    assert case["notes"]
    for file in case["figures"]:
        assert (out / file).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_seed_same_numbers(quick_run: tuple[Path, dict[str, Any]]) -> None:
    # seed 0 run again in this process gives the CLI run's numbers (as its summary writes
    # them); seed 5 does not
    case = reproduce.CASES["ch3-discrete"]
    na = dict(quick_run[1]["cases"]["ch3-discrete"]["numbers"])
    nb, nc = (reproduce.jsonable(case(True, seed).numbers) for seed in (0, 5))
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
