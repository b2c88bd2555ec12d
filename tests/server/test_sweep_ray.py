"""Sweeps on Ray: the embedded runtime and a head started apart give the trials' own numbers,
and a cancelled sweep or a killed studio leaves no Ray process behind (the job cancelled or
failed). Each test starts Ray (a 200 MB object store, no dashboard) and ends every process it
started."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import uuid
from pathlib import Path
from typing import Any

import pytest

from server.cli import main
from server.learning.jobs import JobRunner
from server.learning.ray_reaper import descendants, naming
from server.learning.sweeps import read_demonstrations, run_trial, sweep_job
from server.learning.sweeps.runtime import TEMP_PREFIX, WORKER_NICENESS, ray_runtime
from tests.server.conftest import free_port, start_studio, wait_until
from tests.server.test_jobs import pid_alive

pytest.importorskip("ray", reason="the [sweep] extra (make install installs it)")

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
SMALL = ("demo-speed-up0_10", "demo-speed-up0_15")
TASKS = ["speed-u+0.10"]


@pytest.fixture
def rec(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    folder = tmp_path / "recordings"
    folder.mkdir()
    for rid in SMALL:
        shutil.copy(BUNDLED / f"{rid}.mcap", folder / f"{rid}.mcap")
    return folder


def spec(values: list[float], **changes: Any) -> dict[str, Any]:
    return {
        "name": "small",
        "tasks": TASKS,
        "space": {"lateral.select_radius": {"values": values}},
        **changes,
    }


def ray_processes(root: int) -> dict[int, int]:
    """The Ray processes below ``root`` (the raylet, the GCS, agents, workers)."""
    out = {}
    for pid, started in descendants(root).items():
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if "ray" in cmdline or "gcs_server" in cmdline:
            out[pid] = started
    return out


def has_raylet(root: int) -> bool:
    return any(
        "raylet" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
        for p in ray_processes(root)
        if Path(f"/proc/{p}/cmdline").exists()
    )


def sweep_cli(path: Path, rec: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> Any:
    capsys.readouterr()
    assert main(["sweep", str(path), "--recordings-dir", str(rec), *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_embedded_sweep_scores_as_the_trials_in_process_and_leaves_nothing(
    rec: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = rec.parent / "small.json"
    path.write_text(json.dumps(spec([0.0, 0.05])))
    result = sweep_cli(path, rec, capsys)
    assert result["runtime"] == "local" and result["trials"] == 2 and result["failed"] == 0
    assert not ray_processes(os.getpid()), "the embedded Ray outlived its sweep"
    # its own runtime only: another worker may be sweeping (a served studio's job)
    assert not naming(f"{TEMP_PREFIX}{os.getpid()}-")
    # reference: the same trials flown one after another in this process (the simulator
    # and the learner are deterministic)
    demos = read_demonstrations(rec, None)
    rows = (Path(result["csv"])).read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("trial,lateral.select_radius,return")
    for line in rows[1:]:
        cells = line.split(",")
        here = run_trial({"lateral.select_radius": float(cells[1])}, demos, TASKS)
        assert float(cells[2]) == pytest.approx(here["return"], abs=1e-9)
    assert result["defaults"]["return"] == pytest.approx(run_trial({}, demos, TASKS)["return"])
    assert result["improvement"] == pytest.approx(
        result["best"]["return"] - result["defaults"]["return"]
    )
    assert Path(result["figure"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    preset = json.loads((rec / "presets" / "small.json").read_text())
    assert (
        preset["params"]["lateral"]["select_radius"]
        == result["best"]["config"]["lateral.select_radius"]
    )
    assert preset["return"] == result["best"]["return"]


def _niceness() -> int:
    return os.nice(0)


def _ray_commands(root: int) -> list[str]:
    out = []
    for pid in ray_processes(root):
        with contextlib.suppress(OSError):
            out.append(Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace"))
    return out


def test_the_embedded_runtimes_workers_run_at_the_sweeps_own_niceness(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # reference: this process's niceness (os.nice(0)); Ray's default adds 15 to it
    import ray

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    with ray_runtime(None) as where:
        assert where == "local"
        worker = ray.get(ray.remote(num_cpus=1)(_niceness).remote())
        commands = _ray_commands(os.getpid())
    assert WORKER_NICENESS == 0 and worker == os.nice(0)
    # the lean head: a GCS and a raylet, but no log monitor, no autoscaler monitor and no
    # dashboard head (ray/dashboard/dashboard.py; the raylet's agents stay)
    assert any("gcs_server" in c for c in commands) and any("raylet" in c for c in commands)
    assert not any(
        "log_monitor.py" in c or "autoscaler" in c or "dashboard/dashboard.py" in c
        for c in commands
    ), commands


def test_sweep_on_a_ray_head_started_apart(rec: Path, capsys: pytest.CaptureFixture[str]) -> None:
    port, temp_dir = free_port(), f"/tmp/ray-as-head-{uuid.uuid4().hex[:6]}"
    ray = shutil.which("ray") or str(Path(sys.executable).parent / "ray")
    head = [ray, "start", "--head", "--port", str(port), "--node-ip-address", "127.0.0.1"]
    head += ["--num-cpus", "2", "--object-store-memory", str(200 * 1024**2)]
    head += ["--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", temp_dir]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    try:
        subprocess.run(head, check=True, env=env, capture_output=True, timeout=180)
        assert naming(temp_dir), "ray start --head started nothing"
        path = rec.parent / "small.toml"
        path.write_text(
            'name = "apart"\ntasks = ["speed-u+0.10"]\ncompare_defaults = false\n'
            '[space]\n"lateral.select_radius" = {values = [0.0, 0.05]}\n'
        )
        result = sweep_cli(path, rec, capsys, "--address", f"127.0.0.1:{port}")
        assert result["runtime"] == f"127.0.0.1:{port}"
        assert result["trials"] == 2 and result["failed"] == 0 and result["defaults"] is None
        demos = read_demonstrations(rec, None)
        best = max(
            run_trial({"lateral.select_radius": r}, demos, TASKS)["return"] for r in (0, 0.05)
        )
        assert result["best"]["return"] == pytest.approx(best, abs=1e-9)
        assert naming(temp_dir), "the sweep stopped the cluster it only used"
    finally:
        for pid in naming(temp_dir):
            os.kill(pid, signal.SIGKILL)
    assert wait_until(lambda: not naming(temp_dir), 20, 0.05)


def test_a_cancelled_sweep_leaves_no_ray_process(rec: Path) -> None:
    runner = JobRunner(rec / ".jobs")
    runner.start()
    try:
        job = runner.submit(
            "sweep",
            sweep_job,
            {"recordings_dir": str(rec), "spec": spec([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])},
        )
        assert wait_until(lambda: bool(runner.worker_pids()), 60, 0.05)
        (worker,) = runner.worker_pids()
        assert wait_until(lambda: has_raylet(worker), 240, 0.05), "Ray did not start"
        started = ray_processes(worker)
        assert runner.cancel(job.id).status == "cancelled"
        assert wait_until(lambda: not any(pid_alive(p) for p in started), 20, 0.05), (
            "a Ray process outlived the cancelled sweep"
        )
        assert not pid_alive(worker)
        assert not (rec / "presets").exists()
    finally:
        runner.shutdown()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_killed_studio_leaves_no_ray_process_and_the_sweep_failed(rec: Path, sig: int) -> None:
    served = start_studio(rec.parent)
    try:
        status, body = served.call("POST", "/api/sweeps", spec([0.0, 0.01, 0.02, 0.03]))
        assert status == 202, body
        job_id = body["job_id"]
        assert wait_until(lambda: has_raylet(served.proc.pid), 240, 0.05), "Ray did not start"
        assert served.call("GET", f"/api/jobs/{job_id}")[1]["status"] == "running"
        started = ray_processes(served.proc.pid)
        served.proc.send_signal(sig)
        served.proc.wait(30)
        assert wait_until(lambda: not any(pid_alive(p) for p in started), 20, 0.05), (
            "a Ray process outlived the studio"
        )
    finally:
        if served.proc.poll() is None:
            served.proc.kill()
            served.proc.wait(10)
    runner = JobRunner(rec / ".jobs")  # the next start shows the sweep failed
    runner.start()
    try:
        job = runner.get(job_id)
        assert job.status == "failed" and "server stopped" in job.message
    finally:
        runner.shutdown()


@pytest.mark.parametrize("search", ["random", "optuna"])
def test_random_and_optuna_sweeps_as_jobs_report_the_best_so_far(rec: Path, search: str) -> None:
    body = {
        "name": f"drawn-{search}",
        "search": search,
        "samples": 3,
        "seed": 1,
        "tasks": TASKS,
        "compare_defaults": False,
        "space": {"lateral.select_radius": {"uniform": [0.0, 0.1]}},
    }
    runner = JobRunner(rec / ".jobs")
    runner.start()
    try:
        job = runner.wait(
            runner.submit("sweep", sweep_job, {"recordings_dir": str(rec), "spec": body}).id, 600
        )
    finally:
        runner.shutdown()
    assert job.status == "succeeded", job.message
    assert job.result is not None and job.data is not None
    assert job.result["trials"] == 3 and job.result["failed"] == 0
    demos = read_demonstrations(rec, None)
    lines = Path(job.result["csv"]).read_text().splitlines()[1:]
    drawn = [float(line.split(",")[1]) for line in lines]
    assert all(0.0 <= r <= 0.1 for r in drawn) and len(set(drawn)) == 3
    # reference: each drawn point flown in this process
    here = [run_trial({"lateral.select_radius": r}, demos, TASKS)["return"] for r in drawn]
    for line, ref in zip(lines, here, strict=True):
        assert float(line.split(",")[2]) == pytest.approx(ref, abs=1e-9)
    assert job.data["done"] == job.data["total"] == 3
    assert job.data["best"]["return"] == pytest.approx(max(here), abs=1e-9)
    assert job.result["best"]["return"] == job.data["best"]["return"]
