"""The baselines case's figures from several runs' summary rows (server.cli.reproduce_baselines)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from learner.case_studies import LinePanel
from server.cli.reproduce_baselines import main, merged_rows, task_figure


def _summary(pilot: float, rows: dict[str, Any]) -> dict[str, Any]:
    numbers = {"waypoint-x+7.0": {"pilot_return": pilot, **rows}, "seed": 0}
    return {"cases": {"baselines": {"numbers": numbers}}}


def _row(steps: list[int], returns: list[float]) -> dict[str, Any]:
    return {"steps": steps, "returns": returns, "wall_s": 1.0}


def test_merge_takes_each_policys_last_non_null_row() -> None:
    others = _summary(-600.0, {"bc": _row([0], [-900.0]), "sac": None})
    sac = _summary(-600.0, {"bc": None, "sac": _row([1000, 2000], [-5000.0, -3000.0])})
    rows = merged_rows([others, sac])["waypoint-x+7.0"]
    assert rows["pilot_return"] == -600.0
    assert rows["bc"]["returns"] == [-900.0]  # a later null does not erase it
    assert rows["sac"]["steps"] == [1000, 2000]
    (panel,) = task_figure("waypoint-x+7.0", rows, 2000.0).panels
    assert isinstance(panel, LinePanel)
    labels = [s.label for s in panel.series]
    assert labels == ["bc (no simulator steps)", "sac", "pilot"]


def test_merge_refuses_runs_of_different_pilots() -> None:
    with pytest.raises(ValueError, match="pilot returns differ"):
        merged_rows([_summary(-600.0, {}), _summary(-601.0, {})])


def test_main_writes_one_figure_per_task(tmp_path: Path) -> None:
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(_summary(-600.0, {"sac": _row([1000, 2000], [-5e3, -3e3])})))
    main(["--out", str(tmp_path / "figures"), str(path)])
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == ["baselines-waypoint-x+7.0.png"]
