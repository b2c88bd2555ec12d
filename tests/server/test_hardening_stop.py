"""Stopping the studio: SIGTERM with a client stuck before viser's websocket handshake,
and ``kill -9`` in the middle of an upload (nothing half-written survives the next start)."""

from __future__ import annotations

import signal
import socket
import time
from pathlib import Path

from server.cli.benchmarks.http import big_recording
from tests.server.conftest import start_studio

#: the studio's stop contract (tests/server/test_browser.py): Ctrl-C / SIGTERM within 3 s
STOP_S = 3.0


def test_sigterm_with_a_half_open_viser_connection_stops_in_time(tmp_path: Path) -> None:
    served = start_studio(tmp_path)
    stuck = socket.create_connection(("127.0.0.1", served.viser_port))  # no handshake, ever
    try:
        assert served.call("GET", "/api/health")[0] == 200
        took = served.stop(timeout_s=30)  # before: 6.2 s, viser waited for the handshake
    finally:
        stuck.close()
    assert served.proc.returncode == 0 and "Airship Studio: stopped" in "".join(
        served.output + [served.proc.stdout.read() if served.proc.stdout else ""]
    )
    assert took < STOP_S


def test_kill_9_during_an_upload_leaves_nothing_and_the_next_start_works(tmp_path: Path) -> None:
    served = start_studio(tmp_path)
    folder = tmp_path / "recordings"
    upload = socket.create_connection(("127.0.0.1", served.port))
    upload.sendall(
        b"POST /api/recordings?id=halfway HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        b"Content-Type: application/octet-stream\r\nContent-Length: 50000000\r\n\r\n"
        + b"\x89MCAP0\r\n"
        + b"\0" * 4_000_000
    )
    deadline = time.monotonic() + 30
    while not list(folder.glob(".halfway.*.upload")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(folder.glob(".halfway.*.upload")), "the upload never reached the disk"
    served.proc.send_signal(signal.SIGKILL)
    served.proc.wait(10)
    upload.close()
    again = start_studio(tmp_path)
    try:
        assert again.call("GET", "/api/recordings") == (200, [])
        assert again.call("GET", "/api/recordings/halfway")[0] == 404
        assert sorted(p.name for p in folder.iterdir() if p.is_file()) == []
    finally:
        again.stop()


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_kill_9_during_validation_leaves_no_orphan(tmp_path: Path) -> None:
    """The upload validator (a worker process) dies with the studio."""
    served = start_studio(tmp_path)
    body_file = tmp_path / "long.mcap"
    big_recording(body_file, copies=8, size=0)
    body = body_file.read_bytes()
    folder = tmp_path / "recordings"
    upload = socket.create_connection(("127.0.0.1", served.port))
    upload.sendall(
        b"POST /api/recordings?id=long HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        b"Content-Type: application/octet-stream\r\n"
        + f"Content-Length: {len(body)}\r\n\r\n".encode()
        + body
    )
    deadline = time.monotonic() + 60
    children: set[int] = set()
    while time.monotonic() < deadline and not children:
        if any(p.stat().st_size == len(body) for p in folder.glob(".long.*.upload")):
            children = _children(served.proc.pid)  # the validator and its helpers
        time.sleep(0.05)
    assert children, "the validator never started"
    served.proc.send_signal(signal.SIGKILL)
    served.proc.wait(10)
    upload.close()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(pid) for pid in children):
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in children)
    again = start_studio(tmp_path)
    try:
        assert again.call("GET", "/api/recordings/long")[0] == 404  # never half kept
    finally:
        again.stop()
