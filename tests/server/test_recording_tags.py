"""Recording tags (good / bad / a note) in a sidecar beside the MCAP, over HTTP; the
default training set leaves bad recordings out; a task error reads the same from the
live flight and the headless mission."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.learning.jobs import JobRequestError
from server.learning.missions import check_request
from server.learning.training import pilot_recording_ids
from server.live.errors import TaskNotFound
from server.settings import Settings
from server.studio import live_flight as Studio
from tests.server.conftest import LOCAL
from tests.server.test_recording_util import fly


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    recordings = tmp_path / "recordings"
    recordings.mkdir()
    fly(recordings, "alpha", seconds=1.0)
    fly(recordings, "beta", seconds=1.0, task_id="waypoint-z-1.0")
    return recordings


@pytest.fixture
def client(folder: Path) -> Iterator[TestClient]:
    with TestClient(create_app(Settings(recordings_dir=folder)), base_url=LOCAL) as c:
        yield c


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_tags_live_beside_the_recording_and_show_in_the_list(
    client: TestClient, folder: Path
) -> None:
    mcap = (folder / "alpha.mcap").read_bytes()
    assert client.get("/api/recordings/alpha").json()["tags"] == {"quality": None, "note": ""}
    r = client.put("/api/recordings/alpha/tags", json={"quality": "bad", "note": " wobbly "})
    assert r.status_code == 200, r.text
    assert r.json()["tags"] == {"quality": "bad", "note": "wobbly"}
    assert (folder / "alpha.mcap").read_bytes() == mcap  # the recording is never rewritten
    assert json.loads((folder / "alpha.tags.json").read_text()) == {
        "quality": "bad",
        "note": "wobbly",
    }
    rows = {row["id"]: row["tags"] for row in client.get("/api/recordings").json()}
    assert rows == {
        "alpha": {"quality": "bad", "note": "wobbly"},
        "beta": {"quality": None, "note": ""},
    }
    # no tags at all: the sidecar goes
    assert client.put("/api/recordings/alpha/tags", json={}).status_code == 200
    assert not (folder / "alpha.tags.json").exists()
    client.put("/api/recordings/beta/tags", json={"quality": "good"})
    assert client.delete("/api/recordings/beta").status_code == 204
    assert sorted(p.name for p in folder.iterdir()) == ["alpha.mcap"]


@pytest.mark.parametrize(
    ("rid", "body", "status", "words"),
    [
        ("alpha", {"quality": "great"}, 422, "quality"),
        ("alpha", {"quality": ""}, 422, "quality"),
        ("alpha", {"quality": "good", "note": "x" * 201}, 422, "at most 200 characters"),
        ("alpha", {"quality": 3}, 422, "quality"),
        ("nobody", {"quality": "good"}, 404, "no recording with id 'nobody'"),
        ("bad id!", {"quality": "good"}, 400, "invalid recording id"),
    ],
)
def test_bad_tags_get_4xx_and_change_nothing(
    client: TestClient, folder: Path, rid: str, body: dict[str, object], status: int, words: str
) -> None:
    client.put("/api/recordings/beta/tags", json={"quality": "good", "note": "kept"})
    before = files(folder)
    r = client.put(f"/api/recordings/{rid}/tags", json=body)
    assert r.status_code == status and words in r.text, r.text
    assert files(folder) == before


def test_the_default_training_set_leaves_bad_recordings_out(folder: Path) -> None:
    from server.recording.tags import write_tags

    assert pilot_recording_ids(folder) == ["alpha", "beta"]
    write_tags(folder, "alpha", "bad", "")
    write_tags(folder, "beta", "good", "")
    assert pilot_recording_ids(folder) == ["beta"]


def test_a_task_error_reads_the_same_live_and_headless(tmp_path: Path) -> None:
    """One message, no doubled prefix ("unknown task '…': unknown task id '…'",
    "invalid task spec: task spec: …" before)."""
    (tmp_path / "learners" / "someone").mkdir(parents=True)
    (tmp_path / "learners" / "someone" / "learner.json").write_text("{}")
    studio = Studio(Settings(recordings_dir=tmp_path / "recordings"), record=False)
    for ref, live_error, start, once in (
        ("waypoint-x+99", TaskNotFound, "unknown task id 'waypoint-x+99'", "unknown task"),
        ({"kind": "warp"}, ValueError, "task spec: kind must be", "task spec"),
    ):
        with pytest.raises(live_error) as live:
            studio.start_flight(ref, "sliders")
        with pytest.raises(JobRequestError) as headless:
            check_request(tmp_path / "learners", "someone", ref)
        assert str(live.value) == str(headless.value)
        assert str(live.value).startswith(start) and str(live.value).count(once) == 1
