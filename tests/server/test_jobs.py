"""Job runner lifecycle: progress never backwards, cancel, failures reported, persistence."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from server.api.routes import jobs as jobs_routes
from server.learning.jobs import JobContext, JobRunner
from tests.server.conftest import wait_until

# ---- job functions (module level: the spawned worker imports them by name) ----------------


def steps_job(ctx: JobContext, values: list[float]) -> dict[str, Any]:
    """Reports the given progress values in order (some go backwards) and returns them."""
    for i, v in enumerate(values):
        ctx.progress(v, f"step {i}")
        time.sleep(0.05)
    return {"n": len(values), "pid": os.getpid()}


def failing_job(ctx: JobContext, why: str) -> dict[str, Any]:
    ctx.progress(0.3, "about to fail")
    raise ValueError(why)


def exiting_job(ctx: JobContext) -> dict[str, Any]:
    os._exit(3)


def sleepy_job(
    ctx: JobContext, pid_file: str, seconds: float = 120.0, report: bool = True
) -> dict[str, Any]:
    """Writes its pid, then sleeps until killed or done, reporting progress if ``report``
    (a silent worker is like a long computation: it never notices a broken pipe)."""
    Path(pid_file).write_text(str(os.getpid()))
    ctx.progress(0.01, "started")
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        if report:
            ctx.progress((time.monotonic() - t0) / seconds, "sleeping")
        time.sleep(0.05)
    return {}


def yielding_job(ctx: JobContext) -> dict[str, Any]:
    """The worker's niceness, its numeric libraries' thread counts and its environment's."""
    import numba

    from server.learning.jobs import WORKER_THREAD_ENV

    return {
        "nice": os.nice(0),
        "numba_threads": numba.get_num_threads(),
        "env": {k: os.environ.get(k) for k in WORKER_THREAD_ENV},
    }


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); it burns nothing, but check /proc for the state
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.fixture
def runner(tmp_path: Path):
    r = JobRunner(tmp_path / "jobs")
    r.start()
    yield r
    r.shutdown()


# ---- tests -------------------------------------------------------------------------------


def test_progress_never_goes_backwards_and_result_arrives(runner: JobRunner) -> None:
    values = [0.1, 0.4, 0.2, 0.6, 0.5, 0.9]  # 0.2 and 0.5 go backwards on purpose
    job = runner.submit("demo", steps_job, {"values": values})
    seen: list[float] = []
    while not runner.get(job.id).done:
        seen.append(runner.get(job.id).progress)
        time.sleep(0.01)
    final = runner.get(job.id)
    seen.append(final.progress)
    assert final.status == "succeeded", final.message
    assert final.result is not None and final.result["n"] == len(values)
    assert final.result["pid"] != os.getpid()  # it ran in another process
    assert all(b >= a for a, b in zip(seen, seen[1:], strict=False)), seen
    assert final.progress == 1.0
    assert max(seen[:-1]) <= 0.9 + 1e-12  # never more than the worker reported before the end


def test_a_worker_yields_the_cpu_to_the_flight_loop(runner: JobRunner) -> None:
    """Lower priority (nice + WORKER_NICE over the server's) and one numeric thread, and the
    server's own environment is left as it was."""
    from server.learning.jobs import WORKER_NICE, WORKER_THREAD_ENV

    before = {k: os.environ.get(k) for k in WORKER_THREAD_ENV}
    job = runner.wait(runner.submit("demo", yielding_job).id, timeout_s=60)
    assert job.status == "succeeded", job.message
    assert job.result is not None
    assert job.result["nice"] == min(os.nice(0) + WORKER_NICE, 19)
    assert job.result["numba_threads"] == 1
    assert job.result["env"] == dict.fromkeys(WORKER_THREAD_ENV, "1")
    assert {k: os.environ.get(k) for k in WORKER_THREAD_ENV} == before


def test_failing_job_reports_why(runner: JobRunner) -> None:
    job = runner.submit("demo", failing_job, {"why": "the recording has no pilot input"})
    final = runner.wait(job.id, timeout_s=60)
    assert final.status == "failed"
    assert final.message == "ValueError: the recording has no pilot input"
    assert final.result is not None and "failing_job" in final.result["traceback"]


def test_worker_that_dies_is_a_failed_job(runner: JobRunner) -> None:
    final = runner.wait(runner.submit("demo", exiting_job).id, timeout_s=60)
    assert final.status == "failed"
    assert "exit code 3" in final.message


def test_cancel_running_job_kills_the_worker(runner: JobRunner, tmp_path: Path) -> None:
    pid_file = tmp_path / "pid"
    job = runner.submit("demo", sleepy_job, {"pid_file": str(pid_file)})
    assert wait_until(pid_file.exists, 60, 0.05)
    pid = int(pid_file.read_text())
    assert wait_until(lambda: runner.get(job.id).progress > 0, 20, 0.05)
    final = runner.cancel(job.id)
    assert final.status == "cancelled"
    assert not pid_alive(pid)
    with pytest.raises(ValueError, match="already ended"):
        runner.cancel(job.id)


def test_queued_job_waits_for_the_free_worker_and_can_be_cancelled(
    runner: JobRunner, tmp_path: Path
) -> None:
    first = runner.submit("demo", sleepy_job, {"pid_file": str(tmp_path / "p1")})
    second = runner.submit("demo", sleepy_job, {"pid_file": str(tmp_path / "p2")})
    assert wait_until(lambda: runner.get(first.id).status == "running", 60, 0.05)
    assert runner.get(second.id).status == "queued"  # max_workers = 1
    assert runner.cancel(second.id).status == "cancelled"
    assert not (tmp_path / "p2").exists()
    runner.cancel(first.id)


def test_unfinished_records_become_failed_at_next_start(tmp_path: Path) -> None:
    folder = tmp_path / "jobs"
    folder.mkdir()
    running = {
        "id": "training-abc",
        "kind": "training",
        "status": "running",
        "progress": 0.4,
        "message": "replay 3",
        "result": None,
        "params": {},
        "created_at": 1.0,
        "started_at": 2.0,
        "finished_at": None,
    }
    (folder / "training-abc.json").write_text(json.dumps(running))
    (folder / "junk.json").write_text("{not json")
    r = JobRunner(folder)
    r.start()
    try:
        job = r.get("training-abc")
        assert job.status == "failed"
        assert job.progress == 0.4
        assert "server stopped" in job.message
        assert json.loads((folder / "training-abc.json").read_text())["status"] == "failed"
    finally:
        r.shutdown()


def test_shutdown_fails_running_jobs_and_stops_workers(tmp_path: Path) -> None:
    r = JobRunner(tmp_path / "jobs")
    r.start()
    job = r.submit("demo", sleepy_job, {"pid_file": str(tmp_path / "pid")})
    assert wait_until((tmp_path / "pid").exists, 60, 0.05)
    pid = int((tmp_path / "pid").read_text())
    r.shutdown()
    assert r.get(job.id).status == "failed"
    assert not pid_alive(pid)


def test_bad_max_workers_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="max_workers"):
        JobRunner(tmp_path, max_workers=0)


# ---- HTTP --------------------------------------------------------------------------------


@pytest.fixture
def client(runner: JobRunner):
    app = FastAPI()
    app.state.jobs = runner
    app.state.stopping = lambda: False  # as create_app sets it
    app.include_router(jobs_routes.router)
    with TestClient(app) as c:
        yield c


def test_http_job_status_events_and_cancel(
    client: TestClient, runner: JobRunner, tmp_path: Path
) -> None:
    assert client.get("/api/jobs/nope").status_code == 404
    assert "nope" in client.get("/api/jobs/nope").json()["detail"]
    assert client.delete("/api/jobs/nope").status_code == 404

    job = runner.submit("demo", steps_job, {"values": [0.2, 0.5, 0.8]})
    events = []
    with client.stream("GET", f"/api/jobs/{job.id}/events") as resp:
        assert resp.headers["content-type"].startswith("text/event-stream")
        for line in resp.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
    progress = [e["progress"] for e in events]
    assert events[-1]["status"] == "succeeded"
    assert all(b >= a for a, b in zip(progress, progress[1:], strict=False))
    body = client.get(f"/api/jobs/{job.id}").json()
    assert body["status"] == "succeeded" and body["progress"] == 1.0
    assert body["result"]["n"] == 3
    assert client.delete(f"/api/jobs/{job.id}").status_code == 409
    assert [j["id"] for j in client.get("/api/jobs").json()] == [job.id]

    sleeper = runner.submit("demo", sleepy_job, {"pid_file": str(tmp_path / "pid")})
    resp = client.delete(f"/api/jobs/{sleeper.id}")
    assert resp.status_code == 200 and resp.json()["status"] == "cancelled"


def test_a_stopping_studio_ends_its_event_streams_while_the_job_runs(
    client: TestClient, runner: JobRunner, tmp_path: Path
) -> None:
    """The stream ends once ``app.state.stopping()`` says so (uvicorn's ``should_exit`` in
    the studio), not when the job ends: a stop does not wait out the graceful timeout."""
    sleeper = runner.submit("demo", sleepy_job, {"pid_file": str(tmp_path / "pid"), "seconds": 30})
    assert wait_until(lambda: runner.get(sleeper.id).status == "running", 60, 0.05)
    events = []
    with client.stream("GET", f"/api/jobs/{sleeper.id}/events") as resp:
        for line in resp.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
                client.app.state.stopping = lambda: True  # type: ignore[attr-defined]
    assert [e["status"] for e in events] == ["running"]
    assert runner.get(sleeper.id).status == "running"  # the job goes on; only the stream ended
    assert client.delete(f"/api/jobs/{sleeper.id}").status_code == 200
