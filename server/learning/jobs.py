"""Process-based job runner for training and missions (DESIGN.md §5, ``/api/jobs``).

Each job runs in its own worker process (multiprocessing *spawn* context), so a
training run never steals the GIL from the real-time flight loop. The parent
keeps one record per job::

    status    queued → running → succeeded | failed | cancelled
    progress  0..1, never decreasing (clamped here, whatever the worker sends)
    message   the latest human-readable line from the worker (or why it failed)
    data      the latest structured progress the worker sent (a practice job's
              learning curve so far), or None
    result    the JSON-able dict the job function returned

Records are persisted as ``<folder>/<job_id>.json`` (written atomically) on
every status change and at most once a second for progress, so a server that
is killed mid-job shows that job as ``failed`` at the next start.

Workers yield the CPU to the flight loop: each runs at a lower priority
(``os.nice(WORKER_NICE)``) and with one thread for numpy's BLAS, OpenMP and
numba (:data:`WORKER_THREAD_ENV`, set in the environment a worker is spawned
with), so a training job cannot take both cores of a small machine from the
studio's loop and its HTTP handlers.

Workers die with the server: the worker asks the kernel for ``SIGKILL`` when
its parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux) and, as a second line, a
watchdog thread polls ``os.getppid()`` and exits when the parent is gone. The
processes are started from the runner's own long-lived dispatcher thread,
because ``PR_SET_PDEATHSIG`` fires when the *thread* that forked the child
ends, and request-handler threads come and go.

A job function is a module-level callable ``fn(ctx: JobContext, **kwargs) ->
dict`` (importable by the spawned worker); it reports with
``ctx.progress(fraction, message, data=None)``.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import logging
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
TERMINAL: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})

#: seconds between two persisted progress updates of one job
_PERSIST_PERIOD_S = 1.0
#: seconds the dispatcher sleeps waiting for worker messages
_POLL_S = 0.05
#: seconds between two parent-alive checks in the worker
_WATCHDOG_S = 0.25
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: niceness a worker adds to its own (the studio's loop keeps the default priority)
WORKER_NICE = 10
#: the thread counts a worker is spawned with: one thread for each numeric library
WORKER_THREAD_ENV = {
    name: "1"
    for name in (
        "OMP_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
        "NUMEXPR_NUM_THREADS",
        "NUMBA_NUM_THREADS",
    )
}
#: one line per job event: queued, started, every 10 % of progress, finished/failed/cancelled
LOG = logging.getLogger("airship_studio.jobs")


class JobRequestError(ValueError):
    """A job request (training, mission) that cannot run, found before it is queued;
    ``status`` is the HTTP code (404 or 422)."""

    def __init__(self, message: str, status: int = 422) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Job:
    """The public record of one job (the body of ``GET /api/jobs/{id}``)."""

    id: str
    kind: str
    status: JobStatus = "queued"
    progress: float = 0.0
    message: str = ""
    data: dict[str, Any] | None = None
    result: dict[str, Any] | None = None
    params: dict[str, Any] = field(default_factory=dict)
    created_at: float = 0.0  # epoch s
    started_at: float | None = None
    finished_at: float | None = None

    @property
    def done(self) -> bool:
        return self.status in TERMINAL

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class JobContext:
    """What a job function gets in the worker: progress reporting to the parent."""

    def __init__(self, conn: multiprocessing.connection.Connection) -> None:
        self._conn = conn
        self._last_sent = (-1.0, "", 0.0)

    def progress(
        self, fraction: float, message: str = "", data: dict[str, Any] | None = None
    ) -> None:
        """Report ``fraction`` (0..1) done, with an optional message and JSON-able data.

        Sends are thinned (a change of ≥ 0.5 %, a new message, or 0.2 s
        passed) so a tight loop can call this every iteration; a call with
        ``data`` is always sent.
        """
        fraction = float(min(max(fraction, 0.0), 1.0))
        last_f, last_m, last_t = self._last_sent
        now = time.monotonic()
        if data is None and fraction - last_f < 0.005 and message == last_m and now - last_t < 0.2:
            return
        self._last_sent = (fraction, message, now)
        self._conn.send(("progress", fraction, message, data))


def _die_with_parent(parent_pid: int) -> None:
    """Make this worker exit when the server process is gone (see module doc)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(_WATCHDOG_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watchdog, name="job-watchdog", daemon=True).start()


@contextlib.contextmanager
def _spawn_env(env: dict[str, str]) -> Iterator[None]:
    """``env`` in this process's environment while a worker is spawned (a spawned
    process inherits it; the numeric libraries read it when they load), then as before."""
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_main(
    conn: multiprocessing.connection.Connection,
    parent_pid: int,
    fn: Callable[..., dict[str, Any] | None],
    kwargs: dict[str, Any],
) -> None:
    """Entry point of a worker process."""
    _die_with_parent(parent_pid)
    with contextlib.suppress(OSError):
        os.nice(WORKER_NICE)
    try:
        result = fn(JobContext(conn), **kwargs)
        conn.send(("result", json.loads(json.dumps(result if result is not None else {}))))
    except BaseException as exc:  # noqa: BLE001 - every failure is reported to the parent
        tb = traceback.format_exc(limit=8)
        conn.send(("error", f"{type(exc).__name__}: {exc}", tb))
    finally:
        conn.close()


@dataclass
class _Slot:
    """Parent-side bookkeeping of one job."""

    job: Job
    fn: Callable[..., Any] | None  # None for jobs loaded from disk (they never run again)
    kwargs: dict[str, Any]
    process: Any = None  # multiprocessing.process.BaseProcess once started
    conn: multiprocessing.connection.Connection | None = None
    cancel_requested: bool = False
    persisted_at: float = 0.0
    version: int = 0


def _log_event(old: Job, new: Job) -> None:
    """The :data:`LOG` line of a record change, if it is an event (see LOG)."""
    if new.status != old.status:
        if new.status == "running":
            LOG.info("job %s started", new.id)
        elif new.status == "succeeded":
            took = (new.finished_at or 0.0) - (new.started_at or new.created_at)
            LOG.info("job %s finished in %.1f s", new.id, took)
        elif new.status == "failed":
            LOG.warning("job %s failed: %s", new.id, new.message)
        else:
            LOG.info("job %s %s", new.id, new.status)
    elif new.status == "running" and int(new.progress * 10) > int(old.progress * 10):
        LOG.info("job %s %d %% %s", new.id, int(new.progress * 10) * 10, new.message)


class JobRunner:
    """Runs jobs in worker processes, at most ``max_workers`` at a time.

    Use ``start()`` once (marks leftovers of a killed server as failed, starts
    the dispatcher thread) and ``shutdown()`` at server stop.
    """

    def __init__(self, folder: Path | str, max_workers: int = 1) -> None:
        if max_workers < 1:
            raise ValueError(f"max_workers must be >= 1, got {max_workers}")
        self.folder = Path(folder)
        self.max_workers = max_workers
        self._ctx = multiprocessing.get_context("spawn")
        self._lock = threading.Condition()
        self._slots: dict[str, _Slot] = {}
        self._order: list[str] = []
        self._thread: threading.Thread | None = None
        self._stopping = False

    # ---- lifecycle -------------------------------------------------------------------------

    def start(self) -> None:
        """Load persisted jobs (unfinished ones become failed) and start dispatching."""
        self.folder.mkdir(parents=True, exist_ok=True)
        loaded = []
        for path in self.folder.glob("*.json"):
            try:
                data = json.loads(path.read_text())
                job = Job(**data)
            except (OSError, ValueError, TypeError):
                continue  # a foreign or damaged file is not a job record
            if not job.done:
                job = replace(
                    job,
                    status="failed",
                    finished_at=time.time(),
                    message=f"the server stopped while the job was {job.status}",
                )
                self._write(job)
            loaded.append(job)
        with self._lock:
            for job in sorted(loaded, key=lambda j: j.created_at):
                self._slots[job.id] = _Slot(job=job, fn=None, kwargs={})
                self._order.append(job.id)
            self._stopping = False
        self._thread = threading.Thread(target=self._dispatch, name="job-dispatcher", daemon=True)
        self._thread.start()

    def shutdown(self, timeout_s: float = 5.0) -> None:
        """Stop every worker; running and queued jobs are recorded as failed."""
        with self._lock:
            self._stopping = True
            self._lock.notify_all()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    # ---- public API ------------------------------------------------------------------------

    def submit(
        self,
        kind: str,
        fn: Callable[..., dict[str, Any] | None],
        kwargs: dict[str, Any] | None = None,
        params: dict[str, Any] | None = None,
    ) -> Job:
        """Queue ``fn(ctx, **kwargs)``; ``params`` is the JSON shown with the job."""
        if self._thread is None:
            raise RuntimeError("JobRunner.start() was not called")
        job = Job(
            id=f"{kind}-{uuid.uuid4().hex[:12]}",
            kind=kind,
            params=dict(params or {}),
            created_at=time.time(),
            message="queued",
        )
        with self._lock:
            self._slots[job.id] = _Slot(job=job, fn=fn, kwargs=dict(kwargs or {}))
            self._order.append(job.id)
            self._write(job)
            self._lock.notify_all()
        LOG.info("job %s queued", job.id)
        return job

    def get(self, job_id: str) -> Job:
        """The job's record; KeyError if there is no such job."""
        with self._lock:
            return self._slots[job_id].job

    def jobs(self) -> list[Job]:
        """All jobs, oldest first."""
        with self._lock:
            return [self._slots[i].job for i in self._order]

    def version(self, job_id: str) -> int:
        """A counter that grows whenever the job's record changes (for event streams)."""
        with self._lock:
            return self._slots[job_id].version

    def cancel(self, job_id: str) -> Job:
        """Cancel a queued or running job; ValueError if it has already ended."""
        with self._lock:
            slot = self._slots[job_id]
            if slot.job.done:
                raise ValueError(f"job {job_id} has already ended ({slot.job.status})")
            slot.cancel_requested = True
            self._lock.notify_all()
        return self.wait(job_id, timeout_s=10.0)

    def wait(self, job_id: str, timeout_s: float | None = None) -> Job:
        """Block until the job ends (or the timeout passes); returns its record."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._lock:
            while not self._slots[job_id].job.done:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                self._lock.wait(left)
            return self._slots[job_id].job

    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (for tests and diagnostics)."""
        with self._lock:
            return [
                s.process.pid
                for s in self._slots.values()
                if s.process is not None and s.process.is_alive()
            ]

    # ---- internals -------------------------------------------------------------------------

    def _write(self, job: Job) -> None:
        """Persist one record atomically (tmp file + rename)."""
        path = self.folder / f"{job.id}.json"
        tmp = path.with_suffix(".json.tmp")
        try:
            tmp.write_text(json.dumps(job.as_dict()))
            os.replace(tmp, path)
        except OSError as exc:  # the job goes on; the record is only less durable
            print(f"jobs: cannot persist {job.id}: {exc}", file=sys.stderr)

    def _update(self, slot: _Slot, persist: bool, **changes: Any) -> None:
        """Change a record (caller holds the lock); progress never decreases."""
        if "progress" in changes:
            changes["progress"] = max(slot.job.progress, min(1.0, float(changes["progress"])))
        old, slot.job = slot.job, replace(slot.job, **changes)
        _log_event(old, slot.job)
        slot.version += 1
        now = time.monotonic()
        if persist or slot.job.done or now - slot.persisted_at >= _PERSIST_PERIOD_S:
            self._write(slot.job)
            slot.persisted_at = now
        self._lock.notify_all()

    def _launch(self, slot: _Slot) -> None:
        parent_conn, child_conn = self._ctx.Pipe(duplex=False)
        process = self._ctx.Process(
            target=_worker_main,
            args=(child_conn, os.getpid(), slot.fn, slot.kwargs),
            name=f"job-{slot.job.id}",
            daemon=True,
        )
        try:
            with _spawn_env(WORKER_THREAD_ENV):
                process.start()
        except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable job function
            self._update(
                slot,
                True,
                status="failed",
                finished_at=time.time(),
                message=f"cannot start the worker: {type(exc).__name__}: {exc}",
            )
            return
        finally:
            child_conn.close()
        slot.process, slot.conn = process, parent_conn
        self._update(slot, True, status="running", started_at=time.time(), message="running")

    def _stop_process(self, slot: _Slot) -> None:
        process = slot.process
        if process is None:
            return
        if process.is_alive():
            process.terminate()
            process.join(2.0)
            if process.is_alive():
                process.kill()
                process.join(2.0)
        if slot.conn is not None:
            slot.conn.close()
        slot.process, slot.conn = None, None

    def _drain(self, slot: _Slot) -> None:
        """Apply every message the worker has sent; finish the job when it ends."""
        assert slot.conn is not None and slot.process is not None
        try:
            while slot.conn.poll():
                msg = slot.conn.recv()
                if msg[0] == "progress":
                    data = msg[3] if msg[3] is not None else slot.job.data
                    self._update(
                        slot, False, progress=msg[1], message=msg[2] or slot.job.message, data=data
                    )
                elif msg[0] == "result":
                    self._update(
                        slot,
                        True,
                        status="succeeded",
                        progress=1.0,
                        result=msg[1],
                        finished_at=time.time(),
                        message="done",
                    )
                elif msg[0] == "error":
                    self._update(
                        slot,
                        True,
                        status="failed",
                        finished_at=time.time(),
                        message=msg[1],
                        result={"traceback": msg[2]},
                    )
        except (EOFError, OSError):
            pass
        if slot.job.done:
            self._stop_process(slot)
        elif not slot.process.is_alive():
            code = slot.process.exitcode
            self._stop_process(slot)
            self._update(
                slot,
                True,
                status="failed",
                finished_at=time.time(),
                message=f"the worker process ended without a result (exit code {code})",
            )

    def _end(self, slot: _Slot, status: JobStatus, message: str) -> None:
        """Stop a job's worker (if any) and record how the job ended."""
        self._stop_process(slot)
        self._update(slot, True, status=status, finished_at=time.time(), message=message)

    def _dispatch(self) -> None:
        while True:
            with self._lock:
                if self._stopping:
                    for slot in self._slots.values():
                        if not slot.job.done:
                            self._end(slot, "failed", "the server stopped while the job ran")
                    return
                running = [s for s in self._slots.values() if s.process is not None]
                for slot in self._slots.values():
                    if slot.cancel_requested and not slot.job.done:
                        self._end(slot, "cancelled", "cancelled")
                running = [s for s in running if s.process is not None]
                for job_id in self._order:
                    if len(running) >= self.max_workers:
                        break
                    slot = self._slots[job_id]
                    if slot.job.status == "queued":
                        self._launch(slot)
                        if slot.process is not None:
                            running.append(slot)
                waitables = [s.conn for s in running if s.conn is not None]
                waitables += [s.process.sentinel for s in running if s.process is not None]
            if waitables:
                multiprocessing.connection.wait(waitables, timeout=_POLL_S)
            else:
                with self._lock:
                    self._lock.wait(_POLL_S * 4)
            with self._lock:
                for slot in running:
                    if slot.process is not None and not slot.job.done:
                        self._drain(slot)
