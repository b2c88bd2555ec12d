"""`airship-studio info FILE`: the summary, and exit code 2 on a damaged file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main
from server.recording.reader import read_recording
from tests.server.test_recording_util import fly


def test_info_summarises_a_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    summary, _, _ = fly(tmp_path, "info-me", seconds=2.0)
    assert main(["info", summary["path"]]) == 0
    out = capsys.readouterr().out
    assert '{"kind": "waypoint", "x": 7.0}' in out and "tester" in out
    assert "duration    1.99 s" in out  # first state sample at t = 0.01 s, last at 2.00 s
    assert f"return      {summary['return']:.3f}" in out
    for topic in (
        "/airship/state",
        "/pilot/input",
        "/airship/pose",
        "/target/pose",
        "/scene",
        "/tf",
    ):
        assert topic in out
    assert main(["info", "--json", summary["path"]]) == 0
    info = json.loads(capsys.readouterr().out)
    rec = read_recording(summary["path"])
    # state samples at t = 0.01, then 0.02 … 2.00 s
    assert info["channels"]["/airship/state"]["count"] == len(rec.t) == 101
    assert info["channels"]["/pilot/input"]["rate_hz"] == pytest.approx(50.0, rel=1e-3)
    assert info["return"] == rec.undiscounted_return


def test_info_reports_a_damaged_file_with_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    summary, _, _ = fly(tmp_path, "whole", seconds=1.0)
    data = Path(summary["path"]).read_bytes()
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(data[: len(data) // 2])
    assert main(["info", str(damaged)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "damaged.mcap" in err
    assert main(["info", str(tmp_path / "missing.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err
