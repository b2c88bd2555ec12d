"""The tuned controller as a pilot aid: ``POST /api/flight/start`` with input ``controller``
flies the live task as ``sim.controller.fly`` does headless, and a pilot takes over."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.learning.jobs import JobRunner
from server.live.clock import FakeClock
from server.recording import store
from server.recording.reader import read_recording
from server.settings import Settings
from sim import make_task
from sim.controller import fly
from tests.server.conftest import LOCAL, wait_until


def test_controller_flies_the_live_task_and_the_pilot_takes_over(tmp_path: Path) -> None:
    from server.studio import live_flight as Studio

    rec = tmp_path / "recordings"
    rec.mkdir()
    settings = Settings(recordings_dir=rec, calibration_path=tmp_path / "cal.json")
    clock = FakeClock()
    studio = Studio(settings, clock=clock)  # headless, recording, no loop thread: we tick
    headless = fly(make_task("waypoint-psi-45"))
    runner = JobRunner(settings.jobs_dir)
    runner.start()
    try:
        _fly_live(
            client_of=lambda: TestClient(create_app(settings, studio, jobs=runner), base_url=LOCAL),
            studio=studio,
            clock=clock,
            rec=rec,
            headless=headless,
        )
    finally:
        runner.shutdown()


def _fly_live(client_of: Any, studio: Any, clock: FakeClock, rec: Path, headless: Any) -> None:
    with client_of() as client:
        for body, code in (
            ({"task": "no-such-task", "input": "controller"}, 404),
            ({"task": {"kind": "waypoint"}, "input": "controller"}, 422),
            ({"task": "waypoint-psi-45", "input": "controller", "takeover": "learner"}, 422),
        ):
            bad = client.post("/api/flight/start", json=body)
            assert bad.status_code == code, bad.text
            assert client.get("/api/flight").json()["state"] == "idle"

        r = client.post(
            "/api/flight/start",
            json={"task": "waypoint-psi-45", "input": "controller", "takeover": "api"},
        )
        assert r.status_code == 201, r.text
        ctrl_rec = r.json()["recording_id"]
        busy = client.post(
            "/api/flight/start", json={"task": "waypoint-psi-45", "input": "controller"}
        )
        assert busy.status_code == 409

        def tick(seconds: float) -> None:
            for _ in range(round(seconds / 0.1)):
                clock.advance(0.1)
                studio.loop.tick()

        tick(4.0)
        status = client.get("/api/flight").json()
        assert status["input"] == "controller" and status["recording_id"] == ctrl_rec
        assert status["pilot_input"]["source"] == "controller"
        # the live flight is the headless one (same physics, sticks, decisions), step for step
        t = status["sim"]["t"]
        same = headless.states[round(t / 0.01)]
        assert same.t == pytest.approx(t, abs=1e-9)
        assert status["sim"]["psi"] == pytest.approx(same.psi, abs=1e-9)
        assert status["sim"]["y"] == pytest.approx(same.y, abs=1e-9)
        t_takeover = t
        client.put("/api/flight/sticks", json={"pwm": {"main": 1000, "tilt": 1500, "tail": 1600}})
        tick(2.0)
        status = client.get("/api/flight").json()
        assert status["input"] == "api" and status["pilot_input"]["pwm"] == [1000, 1500, 1600]
        pilot_rec = status["recording_id"]
        assert pilot_rec != ctrl_rec
        assert client.post("/api/flight/stop").json()["recording_id"] == pilot_rec
        studio.loop.shutdown()
        # the controller's recording is finalised on its own thread
        assert wait_until(store.recording_path(rec, ctrl_rec).exists, every_s=0.05)
        first = read_recording(store.recording_path(rec, ctrl_rec))
        second = read_recording(store.recording_path(rec, pilot_rec))
        assert first.meta["source"] == "controller" and first.input_sources == ("controller",)
        assert first.t[-1] == pytest.approx(t_takeover, abs=0.03)
        assert second.meta["source"] == "pilot" and second.meta["took_over_from"] == ctrl_rec
        # the controller's recording is not a pilot demonstration: training refuses it
        r = client.post("/api/training", json={"recordings": [ctrl_rec]})
        assert r.status_code == 422 and "not a pilot" in r.json()["detail"]


def test_the_baselines_controller_line_is_the_controller_flight() -> None:
    # reproduce --cases baselines flies the controller through the Gymnasium env (its
    # stick path every 0.2 s): with the task given, it flies mission-3d through its boxes
    # (ahead, carry) as sim.controller.fly does, to the same return
    from server.cli.reproduce_baselines import BASELINES, Context

    curve = BASELINES["controller"](Context([], seed=0, quick=False), "mission-3d")
    flight = fly(make_task("mission-3d"))
    assert flight.reached and curve.extra["reached"]
    assert curve.returns[0] == pytest.approx(flight.return_, rel=1e-9)
