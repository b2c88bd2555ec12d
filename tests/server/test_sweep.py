"""Sweep specs: a bad spec is refused before anything starts (422/404, CLI exit 2), a good one
maps onto the learner's parameters, and a preset is what /api/training starts from."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from learner.airship import AirshipLearnerParams
from server.api.app import create_app
from server.cli import main
from server.learning.jobs import JobRequestError, JobRunner
from server.learning.ray_reaper import ProcessTable, descendants
from server.learning.sweeps import learner_params, parse_spec
from server.learning.training import check_request
from server.settings import Settings
from tests.server.conftest import LOCAL, wait_until

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
SMALL = ("demo-speed-up0_10", "demo-speed-up0_15")


@pytest.fixture
def rec(tmp_path: Path) -> Path:
    folder = tmp_path / "recordings"
    folder.mkdir()
    for rid in SMALL:
        shutil.copy(BUNDLED / f"{rid}.mcap", folder / f"{rid}.mcap")
    return folder


def good(**changes: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "name": "small",
        "tasks": ["speed-u+0.10"],
        "space": {"lateral.select_radius": {"values": [0.0, 0.01]}},
    }
    spec.update(changes)
    return {k: v for k, v in spec.items() if v is not None}


BAD = [
    (
        good(space={"longitudinal.hh": {"values": [0.1]}}),
        422,
        "unknown parameter 'longitudinal.hh'",
    ),
    (good(space={}), 422, "the search space is empty"),
    (good(space=None), 422, "the search space is empty"),
    (good(space={"longitudinal.h": {"values": []}}), 422, "empty list of values"),
    (good(space={"longitudinal.h": {"uniform": [1.0, 0.5]}}), 422, "need low < high"),
    (good(tasks=["waypoint-x+99"]), 404, "unknown task id 'waypoint-x+99'"),
    (good(tasks=[]), 422, "tasks must be a non-empty list"),
    (good(tasks=[{"kind": "speed", "axis": "q", "value": 0.1}]), 422, "axis"),
    (good(space={"longitudinal.gamma": {"values": [0.9, 1.5]}}), 422, "gamma"),
    (good(space={"longitudinal.h": {"uniform": [0.1, 1.0]}}), 422, "a grid needs listed values"),
    (good(search="bayes"), 422, "search = 'bayes' is not one of"),
    (good(samples=4), 422, "a grid runs each combination once"),
    (good(search="random", samples=0), 422, "samples = 0 is out of range"),
    (good(seeds=[0, 1]), 422, "seeds only change practice"),
    (good(recordings=["nope"]), 404, "unknown recording 'nope'"),
    (good(name="a b"), 422, "name must be"),
    (good(colour="red"), 422, "unknown spec key(s): colour"),
    (good(practice={"flights": 500}), 422, "practice.flights = 500"),
]


@pytest.mark.parametrize(("spec", "status", "message"), BAD)
def test_bad_specs_are_named_before_anything_starts(
    rec: Path, spec: dict[str, Any], status: int, message: str
) -> None:
    with pytest.raises(JobRequestError) as info:
        parse_spec(spec, rec)
    assert info.value.status == status
    assert message in str(info.value)


def test_bad_specs_get_4xx_and_queue_no_job(rec: Path) -> None:
    settings = Settings(recordings_dir=rec, calibration_path=rec / "cal.json")
    runner = JobRunner(settings.jobs_dir)
    runner.start()
    try:
        with TestClient(create_app(settings, None, jobs=runner), base_url=LOCAL) as client:
            for spec, status, message in BAD:
                res = client.post("/api/sweeps", json=spec)
                assert res.status_code == status, (spec, res.text)
                assert message in res.json()["detail"]
            assert runner.jobs() == []
            assert client.get("/api/sweeps/presets").json() == []
            assert not (rec / "sweeps").exists()
    finally:
        runner.shutdown()


def test_cli_exits_2_on_a_bad_spec(rec: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = rec.parent / "bad.json"
    path.write_text(json.dumps(good(space={"lateral.hh": {"values": [1]}})))
    assert main(["sweep", str(path), "--recordings-dir", str(rec)]) == 2
    assert "unknown parameter 'lateral.hh'" in capsys.readouterr().err
    toml = rec.parent / "bad.toml"
    toml.write_text('name = "x"\ntasks = ["speed-u+0.10"]\n[space]\n')
    assert main(["sweep", str(toml), "--recordings-dir", str(rec)]) == 2
    assert "the search space is empty" in capsys.readouterr().err
    assert not (rec / "sweeps").exists()


def test_a_trial_config_maps_onto_the_learner_parameters() -> None:
    config = {
        "longitudinal.state_weights.dx": 4.0,
        "longitudinal.h": 1.0,
        "lateral.trust_region": 0.1,
        "decision_period_s": 0.4,
        "hold_s": 0.4,
        "practice.flights": 3,
    }
    p = AirshipLearnerParams.from_dict(learner_params(config))
    d = AirshipLearnerParams()
    dx = 4  # longitudinal states: u, w, q, theta, dx, dz, 1 - cos dpsi
    assert p.longitudinal.state_weights[dx] == 4.0
    assert p.longitudinal.state_weights[:dx] == d.longitudinal.state_weights[:dx]
    assert p.longitudinal.h == 1.0 and p.lateral.trust_region == 0.1
    assert p.decision_period_s == 0.4 and p.lateral.h == d.lateral.h


def test_training_starts_from_a_preset_that_params_override(rec: Path) -> None:
    presets = rec / "presets"
    presets.mkdir()
    saved = AirshipLearnerParams.from_dict({"lateral": {"select_radius": 0.02, "h": 1.0}})
    (presets / "best.json").write_text(json.dumps({"name": "best", "params": saved.as_dict()}))
    req = check_request(rec, list(SMALL), {"lateral": {"h": 3.0}}, preset="best")
    assert req.params.lateral.select_radius == 0.02 and req.params.lateral.h == 3.0
    with pytest.raises(JobRequestError) as info:
        check_request(rec, list(SMALL), {}, preset="other")
    assert info.value.status == 404 and "no learner preset 'other'" in str(info.value)


def test_the_reapers_process_table_keeps_orphans_below_the_process_that_started_them() -> None:
    # reference: the full scan of /proc (descendants) while the tree is whole; once the
    # shell dies its two children are init's, and only the table still holds them
    shell = subprocess.Popen(["sh", "-c", "sleep 60 & sleep 60 & wait"])
    try:
        assert wait_until(lambda: len(descendants(shell.pid)) == 2, 20, 0.05)
        table = ProcessTable()
        table.refresh()
        children = descendants(shell.pid)
        assert table.descendants(shell.pid) == children
        shell.kill()
        shell.wait(10)
        assert wait_until(lambda: not descendants(shell.pid), 10, 0.05)
        table.refresh()
        assert table.descendants(shell.pid) == children
    finally:
        if shell.poll() is None:
            shell.kill()
        for pid in descendants(shell.pid) | children:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    # a pid gone from /proc (dead and reaped by init) is forgotten
    assert wait_until(lambda: not any(os.path.exists(f"/proc/{p}") for p in children), 20, 0.05)
    table.refresh()
    assert table.descendants(shell.pid) == {}


def test_the_reaper_kills_what_started_after_it_and_spares_what_was_there() -> None:
    """A process of this one from before the reaper (as a studio's upload validator) lives
    on; one started after its ``ready`` is killed when the pipe closes."""
    before = subprocess.Popen(["sleep", "60"])
    after = None
    reaper = subprocess.Popen(
        [sys.executable, "-m", "server.learning.ray_reaper", str(os.getpid()), ""],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        assert reaper.stdout is not None and reaper.stdout.readline() == b"ready\n"
        after = subprocess.Popen(["sleep", "60"])
        assert reaper.stdin is not None
        reaper.stdin.close()
        assert reaper.wait(20) == 0
        assert after.wait(10) == -signal.SIGKILL
        assert before.poll() is None
    finally:
        for p in (before, after, reaper):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)
