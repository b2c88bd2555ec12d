"""Training over HTTP and the CLI: bad requests get 4xx, a small train → mission → replay
run works end to end through the API (issue 7)."""

from __future__ import annotations

import argparse
import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from learner.lwr import OUTCOMES
from server.api.app import create_app
from server.learning.jobs import JobRunner
from server.settings import Settings
from tests.server.conftest import LOCAL

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
#: two short bundled demonstrations (16 s and 20 s)
SMALL = ("demo-waypoint-psi-45", "demo-waypoint-z-3_5")


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    rec = tmp_path / "recordings"
    rec.mkdir()
    for rid in SMALL:
        shutil.copy(BUNDLED / f"{rid}.mcap", rec / f"{rid}.mcap")
    return rec


@pytest.fixture
def api(folder: Path) -> Iterator[tuple[TestClient, JobRunner]]:
    from server.studio import live_flight as Studio

    settings = Settings(recordings_dir=folder, calibration_path=folder / "cal.json")
    runner = JobRunner(settings.jobs_dir)
    runner.start()
    studio = Studio(settings, record=False)  # headless: no viser, for POST /api/replay
    try:
        with TestClient(create_app(settings, studio, jobs=runner), base_url=LOCAL) as client:
            yield client, runner
    finally:
        runner.shutdown()


def finished(client: TestClient, runner: JobRunner, job_id: str) -> dict[str, Any]:
    runner.wait(job_id, timeout_s=300)
    body = client.get(f"/api/jobs/{job_id}").json()
    assert body["status"] == "succeeded", body["message"]
    return body["result"]


def test_train_mission_replay_end_to_end(api: tuple[TestClient, JobRunner]) -> None:
    client, runner = api
    r = client.post(
        "/api/training", json={"recordings": list(SMALL), "params": {"replay_sweeps": 2}}
    )
    assert r.status_code == 202
    result = finished(client, runner, r.json()["job_id"])
    learner_id = result["learner_id"]
    summary = client.get(f"/api/learners/{learner_id}").json()
    assert summary["recordings"] == result["recordings"] == list(SMALL)
    assert summary["dataset_sizes"] == result["dataset_sizes"]
    assert summary["dataset_sizes"]["longitudinal"] > 0
    assert summary["params"]["replay_sweeps"] == 2
    assert [x["id"] for x in client.get("/api/learners").json()] == [learner_id]

    r = client.post(
        "/api/missions", json={"learner": learner_id, "task": "waypoint-psi-45", "duration_s": 20}
    )
    assert r.status_code == 202
    mission = finished(client, runner, r.json()["job_id"])
    assert set(mission["final_error"]) == {"dx", "dy", "dz", "dpsi_deg"}
    assert mission["reached"] is True  # the demonstrated turn (reached at 6.4 s in the demo)
    rec = client.get(f"/api/recordings/{mission['recording_id']}").json()
    assert rec["source"] == "learner" and rec["learner_id"] == learner_id
    # the comparison table: the recorded error's box test gives what the flight's own
    # TaskRun said (reached, first time in the box, to one 10 ms step)
    table = client.get("/api/learners/comparison").json()
    assert [t["task"] for t in table] == ["waypoint-psi-45"]
    pilot, flown = table[0]["rows"]
    assert (pilot["who"], pilot["recording_id"], pilot["flown"]) == ("pilot", SMALL[0], "pilot")
    assert (flown["learner_id"], flown["recording_id"]) == (learner_id, mission["recording_id"])
    assert flown["return"] == pytest.approx(mission["return"], rel=1e-9)
    assert flown["reached"] == mission["reached"]
    assert flown["time_to_reach_s"] == pytest.approx(mission["time_to_reach_s"], abs=0.011)
    # the reference: the tuned controller's flight of the same task (sim.controller)
    from sim import CATALOGUE
    from sim.controller import fly

    reference = table[0]["controller"]
    assert reference["flown"] == "controller" and reference["recording_id"] is None
    assert reference["return"] == pytest.approx(
        fly(CATALOGUE["waypoint-psi-45"]).return_, abs=0.005
    )
    assert pilot["gap_fraction"] == 0.0 and reference["gap_fraction"] == 1.0
    assert flown["gap_fraction"] == pytest.approx(
        (flown["return"] - pilot["return"]) / (reference["return"] - pilot["return"]), abs=0.02
    )
    assert rec["return"] == pytest.approx(mission["return"], rel=1e-9)
    assert rec["duration_s"] == pytest.approx(20.0, abs=0.05)

    r = client.post("/api/replay", json={"recordings": [SMALL[0], mission["recording_id"]]})
    assert r.status_code == 201, r.text
    assert client.get("/api/flight").json()["state"] == "replaying"
    assert client.delete("/api/replay").status_code in (200, 204)

    # a mission recording is not a pilot demonstration
    r = client.post("/api/training", json={"recordings": [mission["recording_id"]]})
    assert r.status_code == 422 and "not a pilot" in r.json()["detail"]
    # omitted recordings: every *pilot* recording (the mission's is left out)
    r = client.post("/api/training", json={"params": {"replay_sweeps": 1}})
    learner_id = finished(client, runner, r.json()["job_id"])["learner_id"]
    assert client.get(f"/api/learners/{learner_id}").json()["recordings"] == list(SMALL)


@pytest.mark.parametrize(
    ("body", "status", "match"),
    [
        ({"recordings": ["no-such-recording"]}, 404, "unknown recording 'no-such-recording'"),
        ({"recordings": ["../etc/passwd"]}, 422, "invalid recording id"),
        ({"recordings": []}, 422, "recordings is empty"),
        ({"recordings": [SMALL[0], SMALL[0]]}, 422, "twice"),
        ({"params": {"decision_period_s": -1}}, 422, "decision_period_s"),
        ({"params": {"hold_s": 9, "decision_period_s": 0.3}}, 422, "hold_s"),
        ({"params": {"longitudinal": {"k": 10**6}}}, 422, "longitudinal.k"),
        ({"params": {"learning_rate": 0.5}}, 422, "unknown learner parameter"),
        ({"params": {"lateral": "fast"}}, 422, "lateral must be an object"),
    ],
)
def test_bad_training_requests_get_4xx_and_start_nothing(
    api: tuple[TestClient, JobRunner], body: dict[str, Any], status: int, match: str
) -> None:
    client, runner = api
    r = client.post("/api/training", json=body)
    assert r.status_code == status
    assert match in r.json()["detail"]
    assert runner.jobs() == []


def test_bad_mission_requests_get_4xx(api: tuple[TestClient, JobRunner]) -> None:
    client, runner = api
    r = client.post("/api/missions", json={"learner": "nobody", "task": "waypoint-x+7.0"})
    assert r.status_code == 404 and "unknown learner" in r.json()["detail"]
    assert client.get("/api/learners/nobody").status_code == 404
    assert client.get("/api/learners/bad id!").status_code == 400
    assert runner.jobs() == []


def test_cli_train_and_mission(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from server.learning import missions, training

    def parse(module: Any, argv: list[str]) -> argparse.Namespace:
        parser = argparse.ArgumentParser()
        module.configure(parser)
        return parser.parse_args(argv)

    bad = parse(training, ["--recordings-dir", str(folder), "--params", '{"hold_s": -1}'])
    assert training.run(bad) == 2
    assert "hold_s" in capsys.readouterr().err
    # a trust region makes each decision and each mission update ask the LWR: 5^A actions
    steer = '{"trust_region": 0.1}'
    args = parse(
        training,
        [
            SMALL[0],
            "--recordings-dir",
            str(folder),
            "--params",
            f'{{"replay_sweeps": 1, "longitudinal": {steer}, "lateral": {steer}}}',
        ],
    )
    assert training.run(args) == 0
    trained = json.loads(capsys.readouterr().out)
    learner_id = trained["learner_id"]
    assert (folder / "learners" / learner_id / "learner.json").is_file()
    # returns-to-go training adds entries and evaluates no Q
    assert trained["lwr_outcomes"] == {
        name: dict.fromkeys(OUTCOMES, 0) for name in ("longitudinal", "lateral")
    }
    args = parse(
        missions,
        [
            learner_id,
            '{"kind": "waypoint", "psi_deg": -30}',
            "--recordings-dir",
            str(folder),
            "--duration",
            "5",
        ],
    )
    assert missions.run(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert (folder / f"{result['recording_id']}.mcap").is_file()
    # every decision and every update but the last period's (not closed when the mission ends)
    searches = 2 * result["decisions"] - 1
    counts = result["lwr_outcomes"]
    assert set(counts["longitudinal"]) == set(OUTCOMES)
    assert sum(counts["longitudinal"].values()) == 25 * searches
    assert sum(counts["lateral"].values()) == 5 * searches
    assert (
        missions.run(parse(missions, ["nobody", "waypoint-x+7.0", "--recordings-dir", str(folder)]))
        == 2
    )
