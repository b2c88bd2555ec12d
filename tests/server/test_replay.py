"""The replay engine and /api/replay: several recordings in sync, play/pause/scrub/speed."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.live.clock import FakeClock
from server.live.frames import ned_to_scene_position
from server.live.replay import Replay, ReplayError, Track, plot_data
from server.recording.reader import read_recording
from server.settings import Settings
from server.studio import live_flight as Studio
from tests.server.conftest import LOCAL
from tests.server.test_recording_util import fly


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("replay")
    fly(folder, "pilot", seconds=2.0)
    fly(folder, "ghost", seconds=1.0, task_id="waypoint-z-1.0")
    return folder


def _recs(folder: Path, *ids: str):
    return [(rid, read_recording(folder / f"{rid}.mcap")) for rid in ids]


def test_tracks_share_one_clock_and_hold_their_last_pose(folder: Path) -> None:
    clock = FakeClock()
    replay = Replay(_recs(folder, "pilot", "ghost"), clock=clock)
    pilot, ghost = replay.tracks
    assert replay.duration_s == pytest.approx(1.99)  # the longer one (2 s flight, from t = 0.01)
    assert not pilot.ghost and ghost.ghost
    replay.seek(0.5)
    for tr in replay.tracks:  # same τ, each on its own t0: the last sample at or before it
        assert tr.rec.t[0] + 0.5 - 0.02 < tr.state_at(0.5).t <= tr.rec.t[0] + 0.5 + 1e-9
    assert ghost.state_at(1.5).t == pytest.approx(ghost.rec.t[-1])  # past its end: holds
    replay.set_speed(2.0)
    replay.play()
    clock.advance(0.25)  # 0.25 s of wall time at 2× = 0.5 s of replay
    assert replay.t_s == pytest.approx(1.0)
    replay.pause()
    clock.advance(1.0)
    assert replay.t_s == pytest.approx(1.0)  # paused: time stands still
    replay.play()
    clock.advance(10.0)
    status = replay.status()
    assert status["t_s"] == pytest.approx(replay.duration_s) and status["playing"] is False
    with pytest.raises(ReplayError, match="outside"):
        replay.seek(99.0)
    with pytest.raises(ReplayError, match="speed"):
        replay.set_speed(100.0)


def test_cumulative_return_ends_at_the_recording_return(folder: Path) -> None:
    rec = read_recording(folder / "pilot.mcap")
    track = Track.of("pilot", rec, 0)
    assert track.cum_return[0] == 0.0
    assert track.cum_return[-1] == pytest.approx(rec.undiscounted_return, rel=1e-12)
    assert np.all(np.diff(track.cum_return) <= 0.0)  # rewards are ≤ 0 (sim.reward)
    data = plot_data([track, Track.of("ghost", read_recording(folder / "ghost.mcap"), 1)], 1.99)
    grid, pilot_col, ghost_col = data["cumulative return R (Eq. 2.1)"]
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(1.99)
    assert np.isnan(ghost_col[-1]) and not np.isnan(pilot_col[-1])  # the ghost ended at 0.99 s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_replay_draws_pilot_and_ghost_in_the_scene(folder: Path) -> None:
    import viser

    from server.live.scene import Scene

    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    try:
        scene = Scene(server)
        replay = Replay(_recs(folder, "pilot", "ghost"), scene=scene, clock=FakeClock())
        replay.seek(0.8)
        for tr, (ship, box) in zip(replay.tracks, replay._handles, strict=True):
            s = tr.state_at(0.8)
            np.testing.assert_allclose(ship._frame.position, ned_to_scene_position(s.x, s.y, s.z))
            b = tr.target_at(0.8)
            np.testing.assert_allclose(box._frame.position, ned_to_scene_position(b.x, b.y, b.z))
        assert replay._slider.value == pytest.approx(0.8)
        replay.set_speed(4.0)  # as PUT /api/replay from the dashboard: the panel follows
        assert replay._speed_dropdown.value == "4"
        replay.close()
        assert replay._handles == [] and replay._slider is None
    finally:
        server.stop()


@pytest.fixture
def client(folder: Path) -> Iterator[tuple[TestClient, Studio, FakeClock]]:
    clock = FakeClock()
    settings = Settings(recordings_dir=folder)
    studio = Studio(settings, clock=clock, record=False)
    with TestClient(create_app(settings, studio), base_url=LOCAL) as c:
        yield c, studio, clock


def test_replay_api_lifecycle(client) -> None:
    c, studio, clock = client
    r = c.post("/api/replay", json={"recordings": ["pilot", "ghost"]})
    assert r.status_code == 201
    assert [t["role"] for t in r.json()["recordings"]] == ["pilot", "ghost"]
    assert c.get("/api/flight").json()["state"] == "replaying"
    r = c.put("/api/replay", json={"playing": False, "t_s": 1.5, "speed": 4})
    assert r.status_code == 200 and r.json()["t_s"] == pytest.approx(1.5)
    c.put("/api/replay", json={"playing": True})
    clock.advance(0.1)  # × 4
    assert c.get("/api/replay").json()["t_s"] == pytest.approx(1.9)
    # a flight cannot start while replaying
    r = c.post("/api/flight/start", json={"task": "waypoint-x+7.0", "input": "api"})
    assert r.status_code == 409
    assert c.delete("/api/replay").status_code == 204
    assert c.get("/api/flight").json()["state"] == "idle"
    assert c.get("/api/replay").json() == {"state": "idle"}


def test_replay_api_refuses_bad_requests(client) -> None:
    c, studio, _ = client
    assert c.post("/api/replay", json={"recordings": ["nope"]}).status_code == 404
    assert c.post("/api/replay", json={"recordings": ["../x"]}).status_code == 400
    assert c.post("/api/replay", json={"recordings": []}).status_code == 422
    assert c.post("/api/replay", json={"recordings": ["pilot"] * 5}).status_code == 422
    assert c.put("/api/replay", json={"playing": True}).status_code == 409  # none running
    assert c.get("/api/flight").json()["state"] == "idle"  # nothing changed
    c.post("/api/replay", json={"recordings": ["pilot"]})
    assert c.put("/api/replay", json={"t_s": 50.0}).status_code == 422
    assert c.put("/api/replay", json={"speed": 0}).status_code == 422
    c.delete("/api/replay")
    studio.start_flight("waypoint-x+7.0", "api")
    r = c.post("/api/replay", json={"recordings": ["pilot"]})
    assert r.status_code == 409 and "flying" in r.json()["detail"]
    studio.stop_flight()
