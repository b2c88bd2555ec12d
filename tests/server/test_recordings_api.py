"""/api/recordings: list, metadata, download, upload (validated), delete, id safety."""

from __future__ import annotations

import io
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from mcap.writer import Writer

from server.api.app import create_app
from server.recording.reader import read_recording
from server.settings import Settings
from tests.server.conftest import LOCAL, serving
from tests.server.test_recording_util import fly

SECRET = b"secret outside the recordings folder"


@pytest.fixture(scope="module")
def source_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("source")
    fly(folder, "alpha", seconds=1.0)
    fly(folder, "beta", seconds=1.5, task_id="waypoint-z-1.0")
    return folder


@pytest.fixture
def folder(tmp_path: Path, source_folder: Path) -> Path:
    recordings = tmp_path / "recordings"
    shutil.copytree(source_folder, recordings)
    (tmp_path / "secret.mcap").write_bytes(SECRET)  # what a path trick would reach
    return recordings


@pytest.fixture
def client(folder: Path) -> Iterator[TestClient]:
    with TestClient(create_app(Settings(recordings_dir=folder)), base_url=LOCAL) as c:
        yield c


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.parent.rglob("*")) if p.is_file()}


def test_list_gives_task_pilot_duration_size_and_return(client: TestClient, folder: Path) -> None:
    r = client.get("/api/recordings")
    assert r.status_code == 200
    rows = {row["id"]: row for row in r.json()}
    assert sorted(rows) == ["alpha", "beta"]
    for rid, row in rows.items():
        rec = read_recording(folder / f"{rid}.mcap")
        assert row["task"] == rec.task and row["pilot"] == "tester" and row["source"] == "pilot"
        assert row["size_bytes"] == (folder / f"{rid}.mcap").stat().st_size
        # the API rounds returns to 0.01 and times to 0.01 s (DESIGN.md §5)
        assert row["return"] == round(rec.undiscounted_return, 2) < 0.0  # reward rates are ≤ 0
        assert row["duration_s"] == round(rec.duration_s, 2)
        assert row["started_at"] and row["recovered"] is False
    assert rows["beta"]["task"] == {"kind": "waypoint", "z": -1.0}
    assert rows["beta"]["duration_s"] == pytest.approx(1.49)


def test_metadata_and_download(client: TestClient, folder: Path) -> None:
    r = client.get("/api/recordings/alpha")
    assert r.status_code == 200
    assert r.json()["channels"]["/airship/state"]["count"] == 51  # t = 0.01, 0.02 ... 1.00 @ 50 Hz
    r = client.get("/api/recordings/alpha/mcap")
    assert r.status_code == 200 and r.content == (folder / "alpha.mcap").read_bytes()
    assert r.headers["content-type"] == "application/octet-stream"
    assert client.get("/api/recordings/nope").status_code == 404
    assert client.get("/api/recordings/nope/mcap").status_code == 404
    r = client.get("/api/recordings/bad.id")
    assert r.status_code == 400 and "invalid recording id" in r.json()["detail"]


def test_upload_keeps_a_valid_recording(client: TestClient, folder: Path) -> None:
    data = (folder / "alpha.mcap").read_bytes()
    r = client.post("/api/recordings?id=copy", content=data)
    assert r.status_code == 201 and r.json()["id"] == "copy"
    assert (folder / "copy.mcap").read_bytes() == data
    assert client.post("/api/recordings?id=copy", content=data).status_code == 409
    r = client.post("/api/recordings", content=data)  # no id: a fresh one
    assert r.status_code == 201 and r.json()["id"].endswith(r.json()["id"][-4:])
    assert len(client.get("/api/recordings").json()) == 4
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no temp file left


def _foreign() -> bytes:
    """A valid MCAP of another tool (no studio metadata or channels)."""
    buffer = io.BytesIO()
    w = Writer(buffer)
    w.start()
    sid = w.register_schema("sensor_msgs/Imu", "jsonschema", b"{}")
    w.add_message(w.register_channel("/imu", "json", sid), 1, b"{}", 1)
    w.finish()
    return buffer.getvalue()


def test_garbage_truncated_and_foreign_uploads_are_refused(
    client: TestClient, folder: Path
) -> None:
    data = (folder / "alpha.mcap").read_bytes()
    before = _snapshot(folder)
    bad = {
        "garbage": b"\x00\x01 this is not an mcap " * 100,
        "truncated": data[: len(data) // 2],
        "foreign": _foreign(),
        "empty": b"",
    }
    for name, body in bad.items():
        r = client.post(f"/api/recordings?id={name}", content=body)
        assert r.status_code == 422, name
        assert r.json()["detail"], name  # a message naming the problem
        assert _snapshot(folder) == before, name  # the folder is unchanged
    assert client.post("/api/recordings?id=../x", content=data).status_code == 400
    assert _snapshot(folder) == before


def test_delete(client: TestClient, folder: Path) -> None:
    assert client.delete("/api/recordings/alpha").status_code == 204
    assert not (folder / "alpha.mcap").exists()
    assert client.delete("/api/recordings/alpha").status_code == 404
    assert [row["id"] for row in client.get("/api/recordings").json()] == ["beta"]


@pytest.fixture
def live_server(folder: Path) -> Iterator[int]:
    app = create_app(Settings(recordings_dir=folder))
    with serving(app) as port:
        yield port


def _raw(port: int, method: str, target: str) -> tuple[int, bytes]:
    """Send the request line exactly as given (no client-side normalisation)."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(
            f"{method} {target} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n".encode()
        )
        response = b""
        while chunk := s.recv(65536):
            response += chunk
    status = int(response.split(b" ", 2)[1])
    return status, response


@pytest.mark.parametrize(
    "method,target",
    [
        ("GET", "/api/recordings/../secret/mcap"),
        ("GET", "/api/recordings/..%2fsecret/mcap"),
        ("GET", "/api/recordings/%2e%2e%2fsecret/mcap"),
        ("GET", "/api/recordings/%2e%2e/mcap"),
        ("GET", "/api/recordings/%2Ftmp%2Fsecret/mcap"),
        ("GET", "/api/recordings//etc/passwd"),
        ("GET", "/api/recordings/..%5csecret"),
        ("DELETE", "/api/recordings/..%2fsecret"),
        ("DELETE", "/api/recordings/%2e%2e%2fsecret"),
        ("DELETE", "/api/recordings/%2e%2e"),
    ],
)
def test_path_tricks_in_ids_are_refused(
    live_server: int, folder: Path, method: str, target: str
) -> None:
    before = _snapshot(folder)
    status, response = _raw(live_server, method, target)
    assert 400 <= status < 500, response[:200]
    assert SECRET not in response
    assert (folder.parent / "secret.mcap").read_bytes() == SECRET
    assert _snapshot(folder) == before
