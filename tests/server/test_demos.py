"""The bundled demonstrations (recordings/) and `airship-studio demos`."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.cli import main
from server.cli.demos import DEMO_HOLD_S, demo_id, demo_tasks, fly_demo
from server.recording.reader import read_recording
from server.recording.store import list_recordings

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"


def test_catalogue_has_the_24_demonstrations_of_ch6() -> None:
    tasks = demo_tasks()
    assert len(tasks) == 24  # 12 speed commands (Ch. 6.1.1) + 12 waypoints (Ch. 6.1.2)
    assert sum(t.startswith("speed-") for t in tasks) == 12
    assert "mission-3d" not in tasks
    assert demo_id("speed-u+0.10") == "demo-speed-up0_10"
    assert demo_id("waypoint-psi-45") == "demo-waypoint-psi-45"


def test_bundled_set_is_complete_small_and_readable() -> None:
    files = sorted(BUNDLED.glob("demo-*.mcap"))
    assert [f.stem for f in files] == sorted(demo_id(t) for t in demo_tasks())
    total = sum(f.stat().st_size for f in files)
    # small enough for git ("a few MB"): 6.6 MB before the /tf frame tree, 8.7 MB with it
    assert total < 10e6
    rows = {r["id"]: r for r in list_recordings(BUNDLED)}
    for task_id in demo_tasks():
        row = rows[demo_id(task_id)]
        assert row["source"] == "pilot" and row["pilot"].startswith("synthetic")
        assert row["started_at"] == "2016-05-01T00:00:00+00:00"  # DEMO_EPOCH_NS, seed 0
        assert row["return"] < 0.0 and row["duration_s"] > DEMO_HOLD_S


def test_each_bundled_demo_ends_hold_time_after_reaching_its_box() -> None:
    from sim import REACH_TOL

    for task_id in ("waypoint-x+7.0", "speed-w-0.10", "waypoint-psi-90"):
        rec = read_recording(BUNDLED / f"{demo_id(task_id)}.mcap")
        # the box was reached DEMO_HOLD_S before the end (sim.REACH_TOL: m, m, m, rad);
        # state samples are 20 ms apart, so look at the two around that instant
        i = int(abs(rec.t - (rec.t[-1] - DEMO_HOLD_S)).argmin())
        inside = [
            all(abs(e) <= tol for e, tol in zip(err[:4], REACH_TOL, strict=True))
            for err in rec.error[i - 1 : i + 2]
        ]
        assert any(inside), task_id


def test_regenerating_one_demo_is_bit_for_bit_the_bundled_file(tmp_path: Path) -> None:
    task_id = "waypoint-psi+45"  # a short one (≈ 16 s of flight)
    index = demo_tasks().index(task_id)
    summary = fly_demo(task_id, tmp_path, seed=0, index=index)
    fresh = Path(summary["path"]).read_bytes()
    bundled = (BUNDLED / f"{demo_id(task_id)}.mcap").read_bytes()
    assert fresh == bundled, "the bundled demos are stale: run `airship-studio demos`"
    (tmp_path / "seed1").mkdir()
    other = fly_demo(task_id, tmp_path / "seed1", seed=1, index=index)
    assert Path(other["path"]).read_bytes() != bundled  # the seed matters


def test_demos_cli_refuses_unknown_tasks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demos", "--out", str(tmp_path), "--task", "mission-3d"]) == 2
    assert "not a demonstration task: mission-3d" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
