"""Bench rows of the HTTP server: the API stays responsive during a large upload and the
sticks during a training job.

- ``GET /api/flight p99 during a 50 MB upload``: latency of the live-status
  route, polled back to back while a 50 MB recording is uploaded (streamed to
  disk, then validated in the upload validator process), against the same
  polling with no upload in the same run (ratio = baseline / value, < 1: slower).
- ``upload 50 MB``: the upload's throughput (stream + write + validate +
  listing entry), against ``read_recording`` of the same file alone.
- ``PUT /api/flight/sticks → applied p95 during training``: from sending a stick value
  (the dashboard's gamepad and keyboard path) to seeing the physics loop fly it
  (``pilot_input`` of ``GET /api/flight``), while ``POST /api/training`` trains on the
  24 bundled demonstrations in the job runner's worker, against the same with no job.

The server is a real ``airship-studio serve`` (a subprocess: physics, viser,
job runner) on loopback ports; this process is the client.
"""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from server.cli.benchmarks import BenchRow

#: the upload's size, bytes
UPLOAD_BYTES = 50 * 10**6
#: copies of a bundled demonstration's messages in it (the rest: an attachment)
FLIGHT_COPIES = 10
BUNDLED = Path(__file__).resolve().parents[3] / "recordings"


def big_recording(path: Path, copies: int = FLIGHT_COPIES, size: int = UPLOAD_BYTES) -> None:
    """A valid studio recording of ``size`` bytes: the messages of the longest bundled
    demonstration ``copies`` times one after the other, padded by an MCAP attachment."""
    from mcap.records import Channel, Message, Metadata

    from server.recording import schemas
    from server.recording.reader import iter_records, state_row
    from server.recording.writer import McapOut, summary_metadata

    demo = max(BUNDLED.glob("demo-*.mcap"), key=lambda p: p.stat().st_size)
    topics: dict[int, str] = {}
    session: dict[str, str] = {}
    messages: list[tuple[str, int, bytes]] = []
    for record in iter_records(demo):
        if isinstance(record, Message):
            messages.append((topics[record.channel_id], record.log_time, record.data))
        elif isinstance(record, Metadata) and record.name == schemas.SESSION_METADATA:
            session = dict(record.metadata)
        elif isinstance(record, Channel):
            topics[record.id] = record.topic
    span = messages[-1][1] - messages[0][1] + 10**7
    rows = []
    with open(path, "wb") as f:
        out = McapOut(f, session)
        for k in range(copies):
            for topic, log_time, data in messages:
                out.write(topic, log_time + k * span, data)
                if topic == "/airship/state":
                    rows.append(state_row(data))
        out.add_attachment(
            "padding", "application/octet-stream", os.urandom(max(0, size - f.tell() - 4096))
        )
        out.finish(summary_metadata(rows))


def _gets(port: int, until: threading.Event | None, n: int) -> list[float]:
    """Back-to-back ``GET /api/flight`` latencies, s: ``n`` of them, or until ``until``."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    out: list[float] = []
    while (until is None and len(out) < n) or (until is not None and not until.is_set()):
        t0 = time.perf_counter()
        conn.request("GET", "/api/flight")
        res = conn.getresponse()
        res.read()
        out.append(time.perf_counter() - t0)
        if res.status != 200:
            raise RuntimeError(f"GET /api/flight → {res.status}")
    conn.close()
    return out


def _upload(port: int, body: bytes, done: threading.Event, result: dict[str, Any]) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
    t0 = time.perf_counter()
    conn.request(
        "POST",
        "/api/recordings?id=bench-upload",
        body=body,
        headers={"Content-Type": "application/octet-stream"},
    )
    res = conn.getresponse()
    result["body"] = json.loads(res.read())
    result["status"], result["s"] = res.status, time.perf_counter() - t0
    conn.close()
    done.set()


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _serve(folder: Path) -> tuple[subprocess.Popen[bytes], int]:
    """``airship-studio serve`` on free loopback ports, ready to fly (warmed up)."""
    port = _free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server.cli",
            "serve",
            "--port",
            str(port),
            "--viser-port",
            str(_free_port()),
            "--recordings",
            str(folder / "rec"),
            "--calibration",
            str(folder / "calibration.json"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            conn.request("GET", "/api/flight")
            answer = conn.getresponse()
            if answer.status == 200 and json.loads(answer.read())["state"] != "warming_up":
                return proc, port
        except OSError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("airship-studio serve did not start for the bench")


def _call(
    conn: http.client.HTTPConnection, method: str, path: str, body: Any = None
) -> tuple[int, Any]:
    conn.request(
        method,
        path,
        body=None if body is None else json.dumps(body),
        headers={"Content-Type": "application/json"},
    )
    res = conn.getresponse()
    return res.status, json.loads(res.read() or b"null")


def _once(port: int, method: str, path: str, body: Any = None) -> tuple[int, Any]:
    """One request on a connection of its own (an idle kept-alive one times out)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    try:
        return _call(conn, method, path, body)
    finally:
        conn.close()


#: the long task the stick bench flies (mission-3d: 300 s), restarted if it ends
STICK_TASK = "mission-3d"


def _stick_latencies(port: int, until: threading.Event | None, n: int) -> list[float]:
    """Seconds from ``PUT /api/flight/sticks`` to its rudder value in ``pilot_input``:
    ``n`` of them, or until ``until``; a new rudder value each time (1400-1590 µs)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    out: list[float] = []
    k = 0
    while (until is None and len(out) < n) or (until is not None and not until.is_set()):
        tail = 1400 + 10 * (k % 20)
        k += 1
        t0 = time.perf_counter()
        status, _ = _call(
            conn, "PUT", "/api/flight/sticks", {"pwm": {"main": 1300, "tilt": 1500, "tail": tail}}
        )
        if status != 200:
            raise RuntimeError(f"PUT /api/flight/sticks → {status}")
        while True:
            flight = _call(conn, "GET", "/api/flight")[1]
            if flight["state"] != "flying":  # the task ended: fly it again, drop this one
                _call(conn, "POST", "/api/flight/start", {"task": STICK_TASK, "input": "api"})
                break
            pwm = (flight["pilot_input"] or {}).get("pwm") or []
            if len(pwm) == 3 and pwm[2] == tail:
                out.append(time.perf_counter() - t0)
                break
    conn.close()
    return out


def stick_rows(quick: bool) -> list[BenchRow]:
    """The stick latency during a training job (module docstring)."""
    import shutil

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "rec").mkdir()
        for demo in BUNDLED.glob("demo-*.mcap"):
            shutil.copy(demo, folder / "rec")
        proc, port = _serve(folder)
        try:
            status, _ = _once(
                port, "POST", "/api/flight/start", {"task": STICK_TASK, "input": "api"}
            )
            if status != 201:
                raise RuntimeError(f"the stick bench's flight did not start: {status}")
            idle = _stick_latencies(port, None, 50 if quick else 200)
            status, job = _once(port, "POST", "/api/training", {})
            if status != 202:
                raise RuntimeError(f"the stick bench's training was refused: {job}")
            done = threading.Event()

            def wait() -> None:
                while _once(port, "GET", f"/api/jobs/{job['job_id']}")[1]["status"] in (
                    "queued",
                    "running",
                ):
                    time.sleep(0.5)
                done.set()

            watcher = threading.Thread(target=wait)
            watcher.start()
            during = _stick_latencies(port, done, 0)
            watcher.join()
            trained = _once(port, "GET", f"/api/jobs/{job['job_id']}")[1]
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(30)
    if trained["status"] != "succeeded":
        raise RuntimeError(f"the stick bench's training failed: {trained['message']}")
    p95, idle_p95 = (float(np.percentile(x, 95)) * 1e3 for x in (during, idle))
    return [
        BenchRow(
            "http",
            "PUT /api/flight/sticks → applied p95 during training",
            p95,
            "ms",
            "no job",
            idle_p95,
            goal="≤ 100 ms",
            met=p95 <= 100.0,
            note=f"{len(during)} stick changes while training on "
            f"{len(trained['result']['recordings'])} demonstrations, max "
            f"{max(during) * 1e3:.1f} ms; ratio = baseline / value",
        )
    ]


def rows(quick: bool) -> list[BenchRow]:
    return upload_rows(quick) + stick_rows(quick)


def upload_rows(quick: bool) -> list[BenchRow]:
    """The status latency during an upload and the upload's throughput (module docstring)."""
    from server.recording.reader import read_recording

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        source = folder / "big.mcap"
        big_recording(source)
        body = source.read_bytes()
        t0 = time.perf_counter()
        read_recording(source)
        validate_s = time.perf_counter() - t0
        proc, port = _serve(folder)
        try:
            idle = _gets(port, None, 200 if quick else 1000)
            done = threading.Event()
            result: dict[str, Any] = {}
            sender = threading.Thread(target=_upload, args=(port, body, done, result))
            sender.start()
            during = _gets(port, done, 0)
            sender.join()
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(30)
    if result.get("status") != 201:
        raise RuntimeError(f"the bench upload was refused: {result}")
    p99, idle_p99 = (float(np.percentile(x, 99)) * 1e3 for x in (during, idle))
    mb = len(body) / 1e6
    return [
        BenchRow(
            "http",
            "GET /api/flight p99 during a 50 MB upload",
            p99,
            "ms",
            "no upload",
            idle_p99,
            goal="≤ 100 ms",
            met=p99 <= 100.0,
            note=f"{len(during)} GETs during the upload, max "
            f"{max(during) * 1e3:.1f} ms; ratio = baseline / value",
        ),
        BenchRow(
            "http",
            "upload 50 MB (stream, write, validate)",
            mb / result["s"],
            "MB/s",
            "read_recording alone",
            mb / validate_s,
            higher_is_better=True,
            note=f"{result['s']:.2f} s for {FLIGHT_COPIES} copies of a demonstration "
            "padded by an attachment; ratio = value / baseline",
        ),
    ]
