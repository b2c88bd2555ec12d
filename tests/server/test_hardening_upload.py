"""Uploads: validated on a worker thread (the API answers meanwhile), a declared
oversize refused before a byte is read, the id of the flight being recorded refused."""

from __future__ import annotations

import http.client
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.routes.recordings import MAX_UPLOAD_BYTES
from server.cli.benchmarks.http import big_recording
from server.recording import store
from server.settings import Settings
from server.studio import live_flight as Studio
from tests.server.conftest import LOCAL, serving


@pytest.fixture
def studio(tmp_path: Path) -> Iterator[Studio]:
    settings = Settings(recordings_dir=tmp_path / "rec", calibration_path=tmp_path / "cal.json")
    s = Studio(settings)  # records every flight
    s.open()
    yield s
    s.close()


@pytest.fixture
def live(studio: Studio) -> Iterator[int]:
    """``create_app`` under a real uvicorn on a loopback port."""
    with serving(create_app(studio.settings, studio)) as port:
        yield port


def _post(port: int, path: str, body: bytes, out: list[Any]) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    conn.request("POST", path, body=body, headers={"Content-Type": "application/octet-stream"})
    res = conn.getresponse()
    out.append((res.status, res.read()))
    conn.close()


def test_get_is_answered_while_an_upload_is_being_validated(
    live: int, studio: Studio, tmp_path: Path
) -> None:
    """A long flight (eight demonstrations in a row: seconds of validation) is uploaded;
    once its body is on disk, GET /api/flight is sent. Were the validation on the event
    loop, that loop would answer the upload first, then the GET."""
    big = tmp_path / "long.mcap"
    big_recording(big, copies=8, size=0)
    body = big.read_bytes()
    upload: list[Any] = []
    sender = threading.Thread(target=_post, args=(live, "/api/recordings?id=long", body, upload))
    sender.start()
    folder = studio.settings.recordings_dir
    deadline = time.monotonic() + 120
    while (
        time.monotonic() < deadline
        and not upload
        and not any(p.stat().st_size == len(body) for p in folder.glob(".long.*.upload"))
    ):
        time.sleep(0.01)
    conn = http.client.HTTPConnection("127.0.0.1", live, timeout=120)
    conn.request("GET", "/api/flight")
    status = conn.getresponse().status
    conn.close()
    pending = upload == []  # the upload was still being validated when the GET came back
    sender.join(120)
    assert status == 200 and pending, upload
    assert upload[0][0] == 201, upload


def test_declared_oversize_is_refused_before_the_body_is_read(live: int, studio: Studio) -> None:
    """Content-Length beyond the limit → 413 at once: no body sent, no file written."""
    declared = MAX_UPLOAD_BYTES + 1
    with socket.create_connection(("127.0.0.1", live), timeout=30) as s:
        s.sendall(
            f"POST /api/recordings?id=huge HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            "Content-Type: application/octet-stream\r\n"
            f"Content-Length: {declared}\r\n\r\n".encode()
        )
        head = b""  # the server answers without waiting for 256 MiB
        while b"larger than" not in head and (chunk := s.recv(65536)):
            head += chunk
        files = sorted(p.name for p in studio.settings.recordings_dir.iterdir())
    assert head.split(b" ", 2)[1] == b"413" and b"larger than" in head
    assert files == []


def test_stream_beyond_the_limit_without_length_is_cut_at_the_limit(
    studio: Studio, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A chunked body (no Content-Length) is counted as it arrives: 413, temp file gone."""
    from server.api.routes import recordings

    monkeypatch.setattr(recordings, "MAX_UPLOAD_BYTES", 1000)
    with TestClient(create_app(studio.settings, studio), base_url=LOCAL) as client:
        r = client.post(
            "/api/recordings?id=chunked",
            content=iter([b"x" * 600] * 3),
            headers={"Content-Type": "application/octet-stream"},
        )
    assert r.status_code == 413
    assert list(studio.settings.recordings_dir.iterdir()) == []


def test_upload_with_the_live_flights_id_is_refused(studio: Studio, good_recording: bytes) -> None:
    with TestClient(create_app(studio.settings, studio), base_url=LOCAL) as client:
        r = client.post(
            "/api/flight/start", json={"task": "waypoint-x+7.0", "input": "api", "pilot": "ada"}
        )
        rid = r.json()["recording_id"]
        time.sleep(0.3)  # a few physics steps recorded
        r = client.post(
            f"/api/recordings?id={rid}",
            content=good_recording,
            headers={"Content-Type": "application/octet-stream"},
        )
        assert r.status_code == 409 and "being recorded" in r.json()["detail"]
        client.post("/api/flight/stop")
        kept = client.get(f"/api/recordings/{rid}").json()
    assert kept["pilot"] == "ada"  # the flight, not the upload (pilot "tester")
    assert store.recording_path(studio.settings.recordings_dir, rid).read_bytes() != good_recording
