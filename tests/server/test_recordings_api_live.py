"""A flight recorded through the live (headless) studio reads back with the mcap library."""

from __future__ import annotations

import json
import time
from pathlib import Path

import jsonschema
import numpy as np
from fastapi.testclient import TestClient
from mcap.reader import make_reader

from server.api.app import create_app
from server.recording import schemas
from server.settings import Settings
from server.studio import live_flight as Studio
from tests.server.conftest import LOCAL


def test_live_flight_is_recorded_with_every_channel_at_its_rate(tmp_path: Path) -> None:
    settings = Settings(recordings_dir=tmp_path / "rec", calibration_path=tmp_path / "cal.json")
    studio = Studio(settings)  # records every flight (SessionRecorder.factory)
    studio.open()
    try:
        with TestClient(create_app(settings, studio), base_url=LOCAL) as client:
            start = {"task": "waypoint-x+7.0", "input": "api", "pilot": "ada"}
            r = client.post("/api/flight/start", json=start)
            assert r.status_code == 201
            rid = r.json()["recording_id"]
            # a short real-time flight, sticks moving: 1.5 s of its own (sim) time, which a
            # loaded machine can take longer than 1.5 s of wall time to fly (the deadline
            # is a wait, not a claim)
            deadline = time.monotonic() + 120
            main = 1500

            def flown_s() -> float:
                sim = client.get("/api/flight").json()["sim"]
                return 0.0 if sim is None else float(sim["t"])

            while time.monotonic() < deadline and flown_s() < 1.5:
                main = 1500 + (main - 1490) % 300
                client.put("/api/flight/sticks", json={"pwm": {"main": main, "tilt": 1600,
                                                               "tail": 1500}})  # fmt: skip
                time.sleep(0.05)
            assert flown_s() >= 1.5, client.get("/api/flight").json()
            stop = client.post("/api/flight/stop").json()
            listed = {row["id"]: row for row in client.get("/api/recordings").json()}
    finally:
        studio.close()
    path = settings.recordings_dir / f"{rid}.mcap"
    assert stop["recording_id"] == rid and listed[rid]["pilot"] == "ada"
    with open(path, "rb") as f:
        reader = make_reader(f)
        session = {m.name: m.metadata for m in reader.iter_metadata()}[schemas.SESSION_METADATA]
        msgs = [(c.topic, m) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert json.loads(session["task"]) == {"kind": "waypoint", "x": 7.0}
    assert session["source"] == "pilot" and session["input"] == "api"
    log_times = [m.log_time for _, m in msgs]
    assert log_times == sorted(log_times)  # never decreasing, in file order
    minimum_hz = {"/airship/state": 50, "/pilot/input": 50, "/airship/pose": 30,
                  "/target/pose": 30}  # DESIGN.md §4  # fmt: skip
    for topic, rate in minimum_hz.items():
        ns = np.array([m.log_time for t, m in msgs if t == topic], dtype=np.int64)
        assert len(ns) > 30, topic  # ≥ 1 s of flight
        assert (len(ns) - 1) / ((ns[-1] - ns[0]) / 1e9) >= rate - 1e-6, topic
    poses = [json.loads(m.data) for t, m in msgs if t == "/airship/pose"]
    for pose in poses:
        jsonschema.validate(pose, schemas.POSE_IN_FRAME)  # Foxglove's PoseInFrame
    inputs = [json.loads(m.data) for t, m in msgs if t == "/pilot/input"]
    assert {i["source"] for i in inputs} == {"api"}
    assert {tuple(i["pwm"]) for i in inputs} >= {(1510, 1600, 1500)}  # the raw PWM as received
