"""Live autonomy with takeover: the learner flies the live airship until the pilot moves
a stick; from that instant the pilot flies and a new pilot demonstration is recorded."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.learning.jobs import JobRunner
from server.live.clock import FakeClock
from server.recording import store
from server.recording.reader import read_recording
from server.settings import Settings
from tests.server.conftest import LOCAL, wait_until

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"


def test_pilot_takes_over_and_the_rest_is_a_new_pilot_demonstration(tmp_path: Path) -> None:
    from learner.airship import AirshipLearnerParams
    from server.learning.training import check_request, train
    from server.studio import live_flight as Studio

    rec = tmp_path / "recordings"
    rec.mkdir()
    shutil.copy(BUNDLED / "demo-waypoint-psi-45.mcap", rec)
    settings = Settings(recordings_dir=rec, calibration_path=tmp_path / "cal.json")
    request = check_request(
        rec, ["demo-waypoint-psi-45"], AirshipLearnerParams(replay_sweeps=1).as_dict()
    )
    learner_id = train(rec, settings.learners_dir, request)["learner_id"]

    clock = FakeClock()
    studio = Studio(settings, clock=clock)  # headless, recording, no loop thread: we tick
    runner = JobRunner(settings.jobs_dir)
    runner.start()
    try:
        with TestClient(create_app(settings, studio, jobs=runner), base_url=LOCAL) as client:
            bad = client.post(
                "/api/flight/start", json={"task": "waypoint-psi-45", "input": "learner"}
            )
            assert bad.status_code == 422 and "learner id" in bad.json()["detail"]
            bad = client.post(
                "/api/flight/start",
                json={"task": "waypoint-psi-45", "input": "learner", "learner": "nobody"},
            )
            assert bad.status_code == 404

            r = client.post(
                "/api/flight/start",
                json={
                    "task": "waypoint-psi-45",
                    "input": "learner",
                    "learner": learner_id,
                    "takeover": "api",
                },
            )
            assert r.status_code == 201, r.text
            learner_rec = r.json()["recording_id"]

            def fly(seconds: float) -> None:
                for _ in range(round(seconds / 0.1)):
                    clock.advance(0.1)
                    studio.loop.tick()

            fly(3.0)
            status = client.get("/api/flight").json()
            assert status["input"] == "learner" and status["recording_id"] == learner_rec
            assert status["pilot_input"]["source"] == "learner"
            # sticks inside the threshold (30 µs off neutral): the learner keeps flying
            client.put(
                "/api/flight/sticks", json={"pwm": {"main": 1000, "tilt": 1530, "tail": 1500}}
            )
            fly(1.0)
            assert client.get("/api/flight").json()["recording_id"] == learner_rec
            t_takeover = client.get("/api/flight").json()["sim"]["t"]
            # the pilot pushes the rudder: from now on the pilot flies
            client.put(
                "/api/flight/sticks", json={"pwm": {"main": 1000, "tilt": 1500, "tail": 1600}}
            )
            fly(3.0)
            status = client.get("/api/flight").json()
            assert status["input"] == "api"
            assert status["pilot_input"]["source"] == "api"
            assert status["pilot_input"]["pwm"] == [1000, 1500, 1600]
            pilot_rec = status["recording_id"]
            assert pilot_rec != learner_rec
            assert client.post("/api/flight/stop").json()["recording_id"] == pilot_rec
            studio.loop.shutdown()
            # the learner's recording is finalised on its own thread
            assert wait_until(store.recording_path(rec, learner_rec).exists, every_s=0.05)

            first = read_recording(store.recording_path(rec, learner_rec))
            second = read_recording(store.recording_path(rec, pilot_rec))
            assert first.meta["source"] == "learner" and first.meta["learner_id"] == learner_id
            assert first.input_sources == ("learner",)
            assert second.meta["source"] == "pilot"
            assert second.meta["took_over_from"] == learner_rec
            assert "learner_id" not in second.meta
            assert second.input_sources == ("api",)
            # the two recordings split the flight at the takeover (the sticks moved at
            # t_takeover, read at the next 10 ms step; states are recorded at 50 Hz)
            assert first.t[-1] == pytest.approx(t_takeover, abs=0.03)
            assert 0 < second.t[0] - first.t[-1] <= 0.03
            # and the new demonstration trains a learner
            r = client.post("/api/training", json={"recordings": [pilot_rec]})
            assert r.status_code == 202, r.text
    finally:
        runner.shutdown()


def test_an_unknown_task_is_404_and_a_bad_spec_422_for_the_pilot_and_the_learner(
    tmp_path: Path,
) -> None:
    """The live flight service resolves the task once for both inputs (DESIGN.md §5)."""
    from learner.airship import AirshipLearnerParams
    from server.learning.training import check_request, train
    from server.studio import live_flight as Studio

    rec = tmp_path / "recordings"
    rec.mkdir()
    shutil.copy(BUNDLED / "demo-waypoint-psi-45.mcap", rec)
    settings = Settings(recordings_dir=rec, calibration_path=tmp_path / "cal.json")
    request = check_request(
        rec, ["demo-waypoint-psi-45"], AirshipLearnerParams(replay_sweeps=1).as_dict()
    )
    learner_id = train(rec, settings.learners_dir, request)["learner_id"]
    studio = Studio(settings, clock=FakeClock(), record=False)
    with TestClient(create_app(settings, studio), base_url=LOCAL) as client:
        for body in ({"input": "sliders"}, {"input": "learner", "learner": learner_id}):
            r = client.post("/api/flight/start", json={"task": "waypoint-nowhere", **body})
            assert r.status_code == 404, (body, r.text)
            assert "waypoint-nowhere" in r.json()["detail"]
            r = client.post("/api/flight/start", json={"task": {"kind": "warp"}, **body})
            assert r.status_code == 422, (body, r.text)
            assert client.get("/api/flight").json()["state"] == "idle"


_LEARNER_WARM_UP_PROBE = """
import json, sys
from pathlib import Path

import numba

from learner.airship import AirshipLearner, AirshipLearnerParams
from server.learning.training import load_demonstration
from server.live.autonomy import warm_up_learner
from server.live.flight import FlightLoop, FlightSession
from server.live.inputs.learner import LearnerSource
from sim import make_task


def compiled():
    return {
        f"{name}.{attr}": len(k.signatures)
        for name, module in list(sys.modules.items())
        if name.split(".")[0] in ("learner", "sim", "server")
        for attr, k in vars(module).items()
        if isinstance(k, numba.core.dispatcher.Dispatcher)
    }


learner = AirshipLearner(AirshipLearnerParams(replay_sweeps=1))
learner.train([load_demonstration(Path(sys.argv[1]))])
task = make_task("waypoint-psi-45")
FlightLoop().warm_up()  # the studio's own, at its start: the physics, sticks, controller
trained = compiled()
warm_up_learner(learner, task, None)
warm = compiled()
session = FlightSession(task, LearnerSource(learner.controller(learn=True)), None, None, 0.01)
for _ in range(500):  # 5 s of the live flight's path, learning as it flies
    session.step()
flown = compiled()
print(json.dumps({
    "by_warm_up": sorted(k for k, n in warm.items() if n > trained.get(k, 0)),
    "by_flight": sorted(k for k, n in flown.items() if n > warm.get(k, 0)),
}))
"""


def test_the_learners_warm_up_compiles_what_its_live_decisions_run() -> None:
    """In a fresh process, after training and the studio's warm-up: ``warm_up_learner``
    (run by a live learner flight's start, on the request's thread) compiles the learner's
    kernels its decisions need (numba's ``Dispatcher.signatures``), so 5 s of the live
    flight's own path, learning as it flies, compile nothing more on the physics thread."""
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", _LEARNER_WARM_UP_PROBE, str(BUNDLED / "demo-waypoint-psi-45.mcap")],
        capture_output=True, text=True, check=True, timeout=900,
    )  # fmt: skip
    found = json.loads(out.stdout.splitlines()[-1])
    assert found["by_warm_up"] != []  # the decisions' kernels, first compiled (or loaded) there
    assert found["by_flight"] == []
