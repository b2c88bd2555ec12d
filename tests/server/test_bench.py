"""`airship-studio bench`: the JSON rows are the table's rows, and stdout carries nothing else."""

from __future__ import annotations

import json

import pytest

from server.cli import main
from server.cli.benchmarks import BenchRow, format_table


def test_bench_json_is_pure_json_even_when_the_measured_code_prints(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # the flight area starts a viser server, which prints a banner: it must not reach stdout
    assert main(["bench", "--only", "flight", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    names = [row["name"] for row in rows]
    assert "physics loop jitter p50" in names
    for row in rows:
        assert set(row) == {*BenchRow.__dataclass_fields__, "ratio"}
        if row["baseline_value"] is not None and row["value"] > 0:
            # jitter and latency are times: ratio = baseline / value
            assert row["ratio"] == pytest.approx(row["baseline_value"] / row["value"])
        assert row["area"] == "flight"
        assert row["value"] >= 0.0


def test_table_has_one_line_per_row_with_the_ratio() -> None:
    rows = [
        BenchRow("sim", "a", 2.0, "ms", "base", 4.0, "<= 3 ms", True),
        BenchRow("sim", "b", 1.5, "x"),
    ]
    lines = format_table(rows).splitlines()
    assert len(lines) == 3
    assert "base=4" in lines[1] and "2x" in lines[1] and lines[1].endswith("yes")
    assert lines[2].split() == ["sim", "b", "1.5", "x"]
