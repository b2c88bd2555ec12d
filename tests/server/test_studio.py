"""The HTTP API of the flight (DESIGN.md §5) on a headless studio: happy paths, 4xx, auth."""

from __future__ import annotations

import shutil
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.settings import Settings
from server.studio import live_flight as Studio
from sim.flight_data import STATE_FIELDS
from tests.server.conftest import LOCAL, wait_until

TOKEN = "correct-horse-battery"


def make_client(tmp_path: Path, host: str = "127.0.0.1") -> tuple[TestClient, Studio]:
    settings = Settings(
        host=host,
        token=TOKEN,
        recordings_dir=tmp_path / "rec",
        calibration_path=tmp_path / "cal.json",
    )
    studio = Studio(settings)
    studio.open()
    return TestClient(create_app(settings, studio), base_url=LOCAL), studio


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    c, studio = make_client(tmp_path)
    with c:
        yield c
    studio.close()


def flight(client: TestClient) -> dict[str, Any]:
    res = client.get("/api/flight")
    assert res.status_code == 200
    return res.json()  # type: ignore[no-any-return]


def test_health_and_tasks(client: TestClient) -> None:
    assert client.get("/api/health").json()["status"] == "ok"
    tasks = client.get("/api/tasks").json()
    ids = [t["id"] for t in tasks]
    assert len(ids) == 25  # 12 speed + 12 waypoint commands (Ch. 6.1) + mission-3d (Ch. 6.3)
    assert {"waypoint-x+7.0", "speed-u+0.10", "mission-3d"} <= set(ids)
    assert all(set(t) >= {"id", "spec", "description"} for t in tasks)
    assert client.get("/").status_code == 200 and "Airship Studio" in client.get("/").text
    assert client.get("/docs").status_code == 200
    paths = client.get("/openapi.json").json()["paths"]
    assert {
        "/api/health",
        "/api/tasks",
        "/api/flight",
        "/api/flight/start",
        "/api/flight/sticks",
        "/api/flight/stop",
    } <= set(paths)


def test_fly_with_api_sticks_then_stop(client: TestClient, tmp_path: Path) -> None:
    assert flight(client)["state"] == "idle"
    res = client.post(
        "/api/flight/start", json={"task": "waypoint-x+7.0", "input": "api", "pilot": "ada"}
    )
    assert res.status_code == 201
    recording_id = res.json()["recording_id"]
    assert client.put(
        "/api/flight/sticks", json={"pwm": {"main": 1900, "tilt": 1500, "tail": 1500}}
    ).json() == {"applied": True}

    # one second of the flight's own (sim) time: a loaded machine may take longer to fly it
    # (the 120 s deadline is a wait, not a claim)
    def flown_1_s() -> dict[str, Any] | None:
        status = flight(client)
        return status if status["sim"] is not None and status["sim"]["t"] >= 1.0 else None

    status = wait_until(flown_1_s, 120, 0.05) or flight(client)
    assert status["state"] == "flying" and status["input"] == "api"
    assert status["recording_id"] == recording_id and status["task"]["id"] == "waypoint-x+7.0"
    assert status["pilot_input"]["pwm"] == [1900, 1500, 1500]
    assert status["sim"]["u"] > 0.0 and status["target"]["x"] == 7.0
    assert status["recorder_error"] is None
    assert set(status["sim"]) == set(STATE_FIELDS)
    stop = client.post("/api/flight/stop").json()
    assert stop["recording_id"] == recording_id and stop["duration_s"] > 0.5
    from server.recording.reader import read_recording

    rec = read_recording(tmp_path / "rec" / f"{recording_id}.mcap")
    assert rec.meta["pilot"] == "ada" and rec.meta["source"] == "pilot"
    assert rec.meta["task"] == {"kind": "waypoint", "x": 7.0}
    # /airship/state at 50 Hz (DESIGN.md §4) over the flight: duration * 50 samples
    assert abs(len(rec.t) - stop["duration_s"] * 50) <= 2
    assert flight(client)["state"] == "idle"


def test_start_with_a_typed_spec(client: TestClient) -> None:
    res = client.post(
        "/api/flight/start", json={"task": {"kind": "waypoint", "x": 3.0, "psi_deg": 20}}
    )
    assert res.status_code == 201
    assert flight(client)["input"] == "sliders"  # the default input
    client.post("/api/flight/stop")


@pytest.mark.parametrize(
    "method,path,body,code,words",
    [
        ("post", "/api/flight/start", {"task": "waypoint-x+99"}, 404, "unknown task"),
        ("post", "/api/flight/start", {"task": {"kind": "warp"}}, 422, "task spec: kind"),
        (
            "post",
            "/api/flight/start",
            {"task": "waypoint-x+7.0", "input": "joystick"},
            422,
            "input",
        ),
        ("post", "/api/flight/start", {"input": "api"}, 422, "task"),
        (
            "post",
            "/api/flight/start",
            {"task": "waypoint-x+7.0", "input": "serial"},
            409,
            "no serial port configured",
        ),
        ("post", "/api/flight/stop", None, 409, "no flight to stop"),
        (
            "put",
            "/api/flight/sticks",
            {"pwm": {"main": 2500, "tilt": 1500, "tail": 1500}},
            422,
            "main",
        ),
        ("put", "/api/flight/sticks", {"pwm": {"main": 1500, "tilt": 1500}}, 422, "tail"),
        ("put", "/api/flight/sticks", {"main": 1500}, 422, "pwm"),
        ("put", "/api/flight/calibration", {"main": {"channel": 3}}, 422, "exactly the sticks"),
        ("post", "/api/flight/calibration/capture", {"step": "begin"}, 409, "no serial port"),
        ("post", "/api/flight/calibration/capture", {"step": "jump"}, 422, "step"),
    ],
)
def test_bad_input_is_4xx_naming_the_problem_and_changes_nothing(
    client: TestClient, method: str, path: str, body: Any, code: int, words: str
) -> None:
    before = flight(client)
    calibration = client.get("/api/flight/calibration").json()
    res = (
        getattr(client, method)(path, json=body)
        if body is not None
        else getattr(client, method)(path)
    )
    assert res.status_code == code, res.text
    assert words in res.text
    after = flight(client)
    assert (after["state"], after["task"], after["recording_id"]) == (
        before["state"],
        before["task"],
        before["recording_id"],
    )
    assert client.get("/api/flight/calibration").json() == calibration


def test_conflicts_while_flying(client: TestClient) -> None:
    assert client.post("/api/flight/start", json={"task": "waypoint-z-1.0"}).status_code == 201
    res = client.post("/api/flight/start", json={"task": "waypoint-x+7.0"})
    assert res.status_code == 409 and "flying" in res.text
    assert flight(client)["task"]["id"] == "waypoint-z-1.0"
    # sticks for the api input while sliders fly: stored, not applied
    assert client.put(
        "/api/flight/sticks", json={"pwm": {"main": 1500, "tilt": 1500, "tail": 1500}}
    ).json() == {"applied": False}
    client.post("/api/flight/stop")


def test_while_warming_up_the_studio_answers_and_refuses_flights_and_replays(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``open(wait=False)`` (as ``serve``): the API answers at once; flights and replays
    get 409 naming the warm-up and change nothing, until the warm-up is done."""
    settings = Settings(recordings_dir=tmp_path / "rec", calibration_path=tmp_path / "cal.json")
    settings.recordings_dir.mkdir()
    demo = Path(__file__).resolve().parents[2] / "recordings" / "demo-waypoint-psi-45.mcap"
    shutil.copy(demo, settings.recordings_dir)
    studio = Studio(settings)
    done = threading.Event()
    monkeypatch.setattr(studio.loop, "warm_up", lambda: done.wait(60))  # a slow compile
    studio.open(wait=False)
    try:
        with TestClient(create_app(settings, studio), base_url=LOCAL) as client:
            assert flight(client)["state"] == "warming_up"
            for path, body in (
                ("/api/flight/start", {"task": "waypoint-x+7.0", "input": "api"}),
                ("/api/replay", {"recordings": ["demo-waypoint-psi-45"]}),
            ):
                res = client.post(path, json=body)
                assert res.status_code == 409 and "warming up" in res.text, res.text
            assert flight(client)["state"] == "warming_up"
            assert [p.name for p in settings.recordings_dir.iterdir()] == [demo.name]
            done.set()
            assert studio.loop.wait_ready(10)
            assert flight(client)["state"] == "idle"
            res = client.post("/api/flight/start", json={"task": "waypoint-x+7.0", "input": "api"})
            assert res.status_code == 201
            assert client.post("/api/flight/stop").status_code == 200
    finally:
        done.set()
        studio.close()


def test_calibration_saved_and_reused(client: TestClient, tmp_path: Path) -> None:
    cal = client.get("/api/flight/calibration").json()
    cal["tilt"]["reverse"] = True
    cal["tail"]["deadband_us"] = 25
    assert client.put("/api/flight/calibration", json=cal).json() == cal
    settings = Settings(recordings_dir=tmp_path / "rec", calibration_path=tmp_path / "cal.json")
    assert Studio(settings, record=False).calibration.to_json() == cal  # next start reuses it


def test_token_required_off_localhost(tmp_path: Path) -> None:
    c, studio = make_client(tmp_path, host="0.0.0.0")
    try:
        with c:
            assert c.get("/api/health").status_code == 200  # always open
            for method, path in [
                ("get", "/api/tasks"),
                ("get", "/api/flight"),
                ("post", "/api/flight/stop"),
                ("get", "/api/flight/view"),
            ]:
                res = getattr(c, method)(path)
                assert res.status_code == 401 and "Bearer" in res.text
                wrong = getattr(c, method)(path, headers={"Authorization": "Bearer nope-nope"})
                assert wrong.status_code == 401
            ok = c.get("/api/flight", headers={"Authorization": f"Bearer {TOKEN}"})
            assert ok.status_code == 200
            res = c.post("/api/flight/start", json={"task": "waypoint-x+7.0"})
            assert res.status_code == 401
            assert (
                c.get("/api/flight", headers={"Authorization": f"Bearer {TOKEN}"}).json()["state"]
                == "idle"
            )
    finally:
        studio.close()


def test_token_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AIRSHIP_STUDIO_TOKEN", "from-the-environment")
    assert Settings(host="0.0.0.0").with_token().token == "from-the-environment"
    assert Settings(host="0.0.0.0", token="given-on-cli").with_token().token == "given-on-cli"
    monkeypatch.delenv("AIRSHIP_STUDIO_TOKEN")
    generated = {Settings(host="0.0.0.0").with_token().token for _ in range(3)}
    assert len(generated) == 3 and all(t and len(t) >= 24 for t in generated)


def test_settings_validate() -> None:
    with pytest.raises(ValueError, match="port"):
        Settings(port=70000)
    with pytest.raises(ValueError, match="differ"):
        Settings(port=9000, viser_port=9000)
    with pytest.raises(ValueError, match="token"):
        Settings(token="short")
    assert not Settings().auth_required and Settings(host="0.0.0.0").auth_required
    assert Settings(host="0.0.0.0").with_token().token


def test_stick_range_is_the_rc_constants_and_bounds_the_api_sticks(client: TestClient) -> None:
    # reference: DESIGN.md §3 (sticks 1000-2000 µs, neutral 1000/1500/1500, frames 800-2200 µs)
    r = client.get("/api/flight/sticks/range").json()
    assert r == {
        "stick_min_us": 1000,
        "stick_centre_us": 1500,
        "stick_max_us": 2000,
        "neutral_us": {"main": 1000, "tilt": 1500, "tail": 1500},
        "frame_min_us": 800,
        "frame_max_us": 2200,
    }
    for main in (r["frame_min_us"] - 1, r["frame_max_us"] + 1):
        res = client.put(
            "/api/flight/sticks", json={"pwm": {"main": main, "tilt": 1500, "tail": 1500}}
        )
        assert res.status_code == 422
    for main in (r["frame_min_us"], r["frame_max_us"]):
        res = client.put(
            "/api/flight/sticks", json={"pwm": {"main": main, "tilt": 1500, "tail": 1500}}
        )
        assert res.status_code == 200


def test_a_serial_flight_without_signal_starts_nothing(client: TestClient, tmp_path: Path) -> None:
    """A dead port: Start says so (409), flies and records nothing."""
    res = client.put(
        "/api/flight/serial", json={"port": str(tmp_path / "no-such-tty"), "baud": 115200}
    )
    assert res.status_code == 200, res.text
    res = client.post("/api/flight/start", json={"task": "waypoint-x+7.0", "input": "serial"})
    assert res.status_code == 409 and "no signal on the serial link" in res.json()["detail"]
    assert flight(client)["state"] == "idle"
    assert not list((tmp_path / "rec").glob("*.mcap*"))
