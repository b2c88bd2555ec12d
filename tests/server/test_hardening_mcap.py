"""Crafted MCAP files (a chunk declaring 2^40 record bytes or 2^44 uncompressed bytes,
truncated, garbage): a clear 4xx on upload, skipped by the listing, 422 on
metadata, replay and training, and set aside at start when left as a ``.part``."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.learning.jobs import JobRunner
from server.recording.reader import RecordingError, read_recording
from server.recording.recovery import recover_folder
from server.settings import Settings
from server.studio import live_flight as Studio
from tests.server.conftest import LOCAL, start_studio
from tests.server.crafted_mcap import crafted


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    settings = Settings(recordings_dir=tmp_path / "rec", calibration_path=tmp_path / "cal.json")
    settings.recordings_dir.mkdir()
    studio = Studio(settings, record=False)
    jobs = JobRunner(settings.jobs_dir)
    try:
        with TestClient(create_app(settings, studio, jobs=jobs), base_url=LOCAL) as c:
            yield c
    finally:
        jobs.shutdown(timeout_s=1.0)


CASES = ["records-length-2^40", "uncompressed-size-2^44", "truncated", "garbage"]


def test_the_crafted_files_are_valid_but_for_the_crafted_field(
    good_recording: bytes, tmp_path: Path
) -> None:
    """The valid file reads; each variant is refused by name of what is wrong."""
    (tmp_path / "ok.mcap").write_bytes(good_recording)
    assert read_recording(tmp_path / "ok.mcap").duration_s > 1.9
    reasons = {
        "records-length-2^40": "declares 1099511627776 bytes",
        "uncompressed-size-2^44": "declares 17592186044416 bytes uncompressed",
        "truncated": "remain",
        "garbage": "not an MCAP file",
    }
    for name, data in crafted(good_recording).items():
        (tmp_path / f"{name}.mcap").write_bytes(data)
        with pytest.raises(RecordingError, match=reasons[name]):
            read_recording(tmp_path / f"{name}.mcap")


@pytest.mark.parametrize("case", CASES)
def test_crafted_upload_gets_422_and_keeps_nothing(
    client: TestClient, good_recording: bytes, case: str, tmp_path: Path
) -> None:
    r = client.post(
        "/api/recordings?id=crafted",
        content=crafted(good_recording)[case],
        headers={"Content-Type": "application/octet-stream"},
    )
    assert r.status_code == 422, r.text
    assert isinstance(r.json()["detail"], str) and "not kept" in r.json()["detail"]
    # the upload's temporary file (.crafted.<hex>.upload) is not named to the sender
    assert ".upload" not in r.json()["detail"] and ".crafted." not in r.json()["detail"]
    assert sorted(p.name for p in (tmp_path / "rec").iterdir() if p.is_file()) == []


@pytest.mark.parametrize("case", CASES)
def test_crafted_file_in_the_folder_is_skipped_and_answered_422(
    client: TestClient, good_recording: bytes, case: str, tmp_path: Path
) -> None:
    folder = tmp_path / "rec"
    (folder / "good.mcap").write_bytes(good_recording)
    (folder / "bad.mcap").write_bytes(crafted(good_recording)[case])
    assert [row["id"] for row in client.get("/api/recordings").json()] == ["good"]
    r = client.get("/api/recordings/bad")
    assert r.status_code == 422 and "bad" in r.json()["detail"]
    r = client.post("/api/replay", json={"recordings": ["good", "bad"]})
    assert r.status_code == 422 and "cannot be replayed" in r.json()["detail"]
    assert client.get("/api/flight").json()["state"] == "idle"  # nothing changed
    r = client.post("/api/training", json={"recordings": ["bad"]})
    assert r.status_code == 422 and "not readable" in r.json()["detail"]
    assert client.get("/api/jobs").json() == []


def test_crafted_parts_are_recovered_up_to_the_damage_or_set_aside(
    good_recording: bytes, tmp_path: Path
) -> None:
    """recover_folder never raises: what precedes the damage is kept (the session record
    comes before the first chunk), a file without it becomes .mcap.damaged."""
    for name, data in crafted(good_recording).items():
        (tmp_path / f"{name.replace('^', '')}.mcap.part").write_bytes(data)
    results = {r.recording_id: r for r in recover_folder(tmp_path)}
    assert {k: (r.path is not None, r.note.split(":")[0]) for k, r in results.items()} == {
        "records-length-240": (True, "cut off"),
        "uncompressed-size-244": (True, "cut off"),
        "truncated": (True, "cut off"),
        "garbage": (False, "no session metadata; kept as garbage.mcap.damaged"),
    }
    assert "declares 1099511627776 bytes" in results["records-length-240"].note
    assert "declares 17592186044416 bytes" in results["uncompressed-size-244"].note
    assert not list(tmp_path.glob("*.part"))


def test_serve_starts_with_crafted_parts_left_over(good_recording: bytes, tmp_path: Path) -> None:
    folder = tmp_path / "recordings"
    folder.mkdir()
    for name, data in crafted(good_recording).items():
        (folder / f"{name.replace('^', '')}.mcap.part").write_bytes(data)
    (folder / "junk-session.mcap.part").write_bytes(_junk_session())
    (folder / "good.mcap").write_bytes(good_recording)
    served = start_studio(tmp_path)
    try:
        status, listing = served.call("GET", "/api/recordings")
        assert status == 200 and "good" in [row["id"] for row in listing]
    finally:
        served.stop()
    out = "".join(served.output)
    for rid in (
        "records-length-240",
        "uncompressed-size-244",
        "truncated",
        "garbage",
        "junk-session",
    ):
        assert f"recovered {rid}:" in out
    assert "junk-session.mcap.damaged" in out and not list(folder.glob("*.part"))


def _junk_session() -> bytes:
    """A .part whose session metadata is there but whose task is not JSON."""
    import io

    from mcap.writer import Writer

    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    w.add_metadata(
        "airship_studio.session",
        {
            "task": "{not json",
            "pilot": "p",
            "source": "pilot",
            "started_at": "x",
            "sim_params": "{}",
        },
    )
    w.finish()
    return buf.getvalue()
