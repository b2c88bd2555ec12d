"""A server killed (SIGTERM, SIGKILL) while a job runs leaves no worker behind, and the
next start shows the job as failed."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import httpx
import pytest

from server.learning.jobs import JobRunner
from tests.server.conftest import wait_until
from tests.server.test_jobs import pid_alive

HERE = Path(__file__).resolve().parent

# A minimal server process: the jobs router on uvicorn, one test route that submits
# test_jobs.sleepy_job, the runner started and stopped in the app's lifespan.
SERVER = textwrap.dedent(
    """
    import contextlib, sys
    import uvicorn
    from fastapi import FastAPI
    from server.learning.jobs import JobRunner
    from server.api.routes import jobs as jobs_routes
    import test_jobs

    folder, port, pid_file = sys.argv[1], int(sys.argv[2]), sys.argv[3]

    @contextlib.asynccontextmanager
    async def lifespan(app):
        app.state.jobs = JobRunner(folder)
        app.state.jobs.start()
        yield
        app.state.jobs.shutdown()

    app = FastAPI(lifespan=lifespan)
    app.include_router(jobs_routes.router)

    @app.post("/submit")
    def submit():
        return {"job_id": app.state.jobs.submit(
            "demo", test_jobs.sleepy_job, {"pid_file": pid_file, "report": False}).id}

    uvicorn.run(app, host="127.0.0.1", port=port, log_level="warning")
    """
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("sig", [signal.SIGKILL], ids=["SIGKILL"])
def test_killed_server_leaves_no_worker_and_job_shows_failed(tmp_path: Path, sig: int) -> None:
    """A worker that never reports (a long computation) still dies with its server: the
    kernel's PR_SET_PDEATHSIG and the parent-pid watchdog, not a broken pipe, end it.
    (SIGTERM, the graceful stop, is covered with the real studio below.)"""
    folder, pid_file, port = tmp_path / "jobs", tmp_path / "pid", free_port()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), *sys.path]))
    server = subprocess.Popen(
        [sys.executable, "-c", SERVER, str(folder), str(port), str(pid_file)], env=env
    )
    try:
        base = f"http://127.0.0.1:{port}"

        def up() -> bool:
            try:
                return httpx.get(f"{base}/api/jobs", timeout=1).status_code == 200
            except httpx.HTTPError:
                return False

        assert wait_until(up, 60, 0.05), "server did not start"
        job_id = httpx.post(f"{base}/submit", timeout=5).json()["job_id"]
        assert wait_until(pid_file.exists, 60, 0.05), "worker did not start"
        worker = int(pid_file.read_text())
        assert httpx.get(f"{base}/api/jobs/{job_id}", timeout=5).json()["status"] == "running"

        server.send_signal(sig)
        server.wait(30)
        assert wait_until(lambda: not pid_alive(worker), 10, 0.05), "worker outlived the server"
        # the port is free again: a new server could bind it
        with socket.socket() as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(("127.0.0.1", port))
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()

    record = json.loads((folder / f"{job_id}.json").read_text())
    if sig == signal.SIGTERM:  # graceful stop: the runner recorded the failure itself
        assert record["status"] == "failed"
    else:  # SIGKILL: the file still says running ...
        assert record["status"] == "running"
    runner = JobRunner(folder)  # ... and the next start shows it failed
    runner.start()
    try:
        job = runner.get(job_id)
        assert job.status == "failed"
        assert "server stopped" in job.message
    finally:
        runner.shutdown()


def children(pid: int) -> list[int]:
    """Live (non-zombie) processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killed_studio_during_training_leaves_no_worker_and_shows_the_job_failed(
    tmp_path: Path, sig: int
) -> None:
    """The real `airship-studio serve`, a training job on the whole bundled set."""
    import shutil

    from tests.server.conftest import port_is_free, start_studio

    bundled = HERE.parents[1] / "recordings"
    (tmp_path / "recordings").mkdir()
    for mcap in bundled.glob("demo-*.mcap"):
        shutil.copy(mcap, tmp_path / "recordings" / mcap.name)
    served = start_studio(tmp_path)
    try:
        status, body = served.call("POST", "/api/training", {"params": {"replay_sweeps": 50}})
        assert status == 202, body
        job_id = body["job_id"]
        assert wait_until(
            lambda: served.call("GET", f"/api/jobs/{job_id}")[1]["status"] == "running", 60, 0.05
        )
        assert wait_until(lambda: bool(children(served.proc.pid)), 30, 0.05)
        workers = children(served.proc.pid)
        served.proc.send_signal(sig)
        served.proc.wait(30)
        assert wait_until(lambda: not any(pid_alive(p) for p in workers), 10, 0.05), (
            "a worker outlived the studio"
        )
        assert wait_until(lambda: port_is_free(served.port), 10, 0.05)
    finally:
        if served.proc.poll() is None:
            served.proc.kill()
            served.proc.wait(10)
    again = start_studio(tmp_path)  # the next start works ...
    try:
        status, job = again.call("GET", f"/api/jobs/{job_id}")
        assert status == 200
        assert job["status"] == "failed"  # ... and the job is failed, not running forever
        assert "server stopped" in job["message"]
    finally:
        again.stop()
