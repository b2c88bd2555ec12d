"""Practice over HTTP and the CLI: bad requests get 4xx, a practice job reports its
learning curve, saves a new learner with its parent, and can be cancelled."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.learning.jobs import JobRunner
from server.settings import Settings
from tests.server.conftest import LOCAL

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
SMALL = ("demo-waypoint-psi-45", "demo-waypoint-z-3_5")


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, JobRunner, str]]:
    from server.studio import live_flight as Studio

    rec = tmp_path_factory.mktemp("practice") / "recordings"
    rec.mkdir()
    for rid in SMALL:
        shutil.copy(BUNDLED / f"{rid}.mcap", rec / f"{rid}.mcap")
    settings = Settings(recordings_dir=rec, calibration_path=rec / "cal.json")
    runner = JobRunner(settings.jobs_dir)
    runner.start()
    studio = Studio(settings, record=False)
    try:
        with TestClient(create_app(settings, studio, jobs=runner), base_url=LOCAL) as client:
            job = client.post("/api/training", json={"recordings": list(SMALL)}).json()["job_id"]
            runner.wait(job, timeout_s=300)
            learner_id = client.get(f"/api/jobs/{job}").json()["result"]["learner_id"]
            yield client, runner, learner_id
    finally:
        runner.shutdown()


def test_bad_practice_requests_are_4xx_and_queue_nothing(
    api: tuple[TestClient, JobRunner, str],
) -> None:
    client, _, learner_id = api
    jobs_before = client.get("/api/jobs").json()
    cases = [
        ("nobody", {"task": "waypoint-z-1.0"}, 404),
        (learner_id, {"task": "no-such-task"}, 404),
        (learner_id, {"task": {"kind": "waypoint"}}, 422),
        (learner_id, {"task": "waypoint-z-1.0", "flights": 0}, 422),
        (learner_id, {"task": "waypoint-z-1.0", "flights": 1000}, 422),
        (learner_id, {"task": "waypoint-z-1.0", "offset": 2.0}, 422),
        (learner_id, {"task": "waypoint-z-1.0", "window_s": [5, 1]}, 422),
        (learner_id, {"task": "waypoint-z-1.0", "flights": "many"}, 422),
        (learner_id, {}, 422),
    ]
    for lid, body, status in cases:
        r = client.post(f"/api/learners/{lid}/practice", json=body)
        assert r.status_code == status, (lid, body, r.text)
        assert r.json()["detail"]
    assert client.get("/api/jobs").json() == jobs_before


def test_practice_job_reports_the_curve_and_saves_a_child_learner(
    api: tuple[TestClient, JobRunner, str],
) -> None:
    client, runner, learner_id = api
    r = client.post(
        f"/api/learners/{learner_id}/practice",
        json={"task": "waypoint-z-3.5", "flights": 2, "seed": 1},
    )
    assert r.status_code == 202
    job_id = r.json()["job_id"]
    runner.wait(job_id, timeout_s=600)
    job = client.get(f"/api/jobs/{job_id}").json()
    assert job["status"] == "succeeded", job["message"]
    result = job["result"]
    assert len(result["curve"]) == 2 and len(result["practice_returns"]) == 2
    assert result["curve"][0] >= result["imitation_return"]
    assert result["curve"][1] >= result["curve"][0]
    assert job["data"]["curve"] == result["curve"]
    assert job["data"]["imitation_return"] == result["imitation_return"]
    child = client.get(f"/api/learners/{result['learner_id']}").json()
    assert child["parent_id"] == learner_id
    assert child["practice"][-1]["curve"] == result["curve"]
    ids = [entry["id"] for entry in client.get("/api/learners").json()]
    assert learner_id in ids and result["learner_id"] in ids


def test_practice_job_can_be_cancelled_and_saves_nothing(
    api: tuple[TestClient, JobRunner, str],
) -> None:
    client, runner, learner_id = api
    before = [e["id"] for e in client.get("/api/learners").json()]
    job_id = client.post(
        f"/api/learners/{learner_id}/practice", json={"task": "waypoint-z-3.5", "flights": 200}
    ).json()["job_id"]
    assert client.delete(f"/api/jobs/{job_id}").status_code == 200
    runner.wait(job_id, timeout_s=60)
    assert client.get(f"/api/jobs/{job_id}").json()["status"] == "cancelled"
    assert [e["id"] for e in client.get("/api/learners").json()] == before


def test_cli_practice(
    api: tuple[TestClient, JobRunner, str], capsys: pytest.CaptureFixture[str]
) -> None:
    from server.cli import main

    client, _, learner_id = api
    rec = Path(client.app.state.settings.recordings_dir)
    assert (
        main(
            [
                "practice",
                learner_id,
                "waypoint-z-3.5",
                "--flights",
                "1",
                "--recordings-dir",
                str(rec),
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["parent_id"] == learner_id and len(out["curve"]) == 1
    assert main(["practice", "nobody", "waypoint-z-3.5", "--recordings-dir", str(rec)]) == 2
    assert main(["practice", learner_id, "nope", "--recordings-dir", str(rec)]) == 2
