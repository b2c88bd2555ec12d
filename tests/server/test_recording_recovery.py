"""Crash safety: a recorder killed with SIGKILL loses at most its last second."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server.recording.reader import read_recording
from server.recording.recovery import recover_folder, recover_part
from server.recording.store import list_recordings
from tests.server.test_recording_util import fly

#: the child flies in real time (paced by sleep), printing the sim time after each add()
CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, sys.argv[2])
    from test_recording_util import ConstantSticks, META
    from server.live.flight import FlightSession
    from server.recording.writer import SessionRecorder
    from sim.tasks import make_task

    task = make_task("waypoint-x+7.0")
    rec = SessionRecorder.start(sys.argv[1], "killed", dict(META, task=task.spec))
    session = FlightSession(task, ConstantSticks(), rec)
    t0 = time.monotonic()
    while True:
        sample = session.step()
        print(f"{sample.t:.2f}", flush=True)
        delay = t0 + sample.t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    """
)


def test_sigkill_mid_flight_then_recovery_keeps_all_but_the_last_second(tmp_path: Path) -> None:
    tests_dir = str(Path(__file__).parent)
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path), tests_dir],
        stdout=subprocess.PIPE, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert child.stdout is not None
    last = 0.0
    try:
        for line in child.stdout:
            last = float(line)
            if last >= 2.5:  # 2.5 s of real-time flight, then pull the plug
                os.kill(child.pid, signal.SIGKILL)
                break
    finally:
        child.kill()
        child.wait(10)
    assert child.returncode == -signal.SIGKILL
    assert (tmp_path / "killed.mcap.part").exists() and not (tmp_path / "killed.mcap").exists()

    results = recover_folder(tmp_path)  # what the server does at start
    assert [r.recording_id for r in results] == ["killed"]
    assert not (tmp_path / "killed.mcap.part").exists()
    rec = read_recording(tmp_path / "killed.mcap")
    assert rec.meta["recovered"] is True
    print(f"killed at t >= {last:.2f} s, recovered up to {rec.t[-1]:.2f} s")
    assert rec.t[-1] >= last - 1.0  # DESIGN.md §4: loses at most about its last second
    assert rec.t[0] == pytest.approx(0.01)
    listed = list_recordings(tmp_path)
    assert [(e["id"], e["recovered"]) for e in listed] == [("killed", True)]


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, Any]:
    summary, _, _ = fly(tmp_path_factory.mktemp("whole"), "whole", seconds=3.0)
    return Path(summary["path"]).read_bytes(), read_recording(summary["path"])


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(fraction=st.floats(0.05, 0.999))
def test_a_part_cut_anywhere_recovers_a_prefix(whole, tmp_path: Path, fraction: float) -> None:
    data, full = whole
    cut = int(len(data) * fraction)
    part = tmp_path / "cut.mcap.part"
    part.write_bytes(data[:cut])
    (tmp_path / "cut.mcap").unlink(missing_ok=True)
    result = recover_part(part)
    assert result.path == tmp_path / "cut.mcap" and not part.exists()
    rec = read_recording(result.path)  # valid MCAP, summary record consistent
    n = len(rec.t)
    assert n <= len(full.t) and (rec.state == full.state[:n]).all()  # a prefix, bit for bit
    assert rec.meta["recovered"] is True and rec.task == full.task
    # chunks close every 0.5 s of sim time: a cut loses the chunk it falls in, at most
    # 0.5 s after the last closed one (bytes grow about linearly with time)
    assert n == 0 or rec.t[-1] >= full.t[-1] * fraction - 1.0
    assert result.note.startswith("cut off:") or cut >= len(data) - 8


def test_stale_upload_and_recovery_temporaries_are_removed(tmp_path: Path) -> None:
    (tmp_path / ".x.1234.upload").write_bytes(b"half an upload")
    (tmp_path / ".y.recovering").write_bytes(b"half a recovery")
    keep = tmp_path / "keep.mcap"
    keep.write_bytes(b"not touched")
    assert recover_folder(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.mcap"]


def test_part_without_session_metadata_is_set_aside(tmp_path: Path) -> None:
    part = tmp_path / "empty.mcap.part"
    part.write_bytes(b"\x89MCAP0\r\n")  # killed right after the magic
    result = recover_part(part)
    assert result.path is None and (tmp_path / "empty.mcap.damaged").exists()
    assert list_recordings(tmp_path) == []
