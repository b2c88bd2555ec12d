"""The dashboard's reference and pilot aids in Chromium against `airship-studio serve`: the
learners table measures each learner on the pilot → controller gap, with the tuned
controller's row as the reference; the controller flies the live airship until a stick
takes over."""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.server.conftest import Served, start_studio

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
DEMO, TASK = "demo-waypoint-psi-45", "waypoint-psi-45"
#: a learner whose practice on TASK ended with this greedy return (written as training
#: writes a practised learner's record: ``info.practice[].final``)
LEARNER, LEARNER_RETURN = "20260101T000000-learner-crafted", -4.4


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    recordings = tmp_path_factory.mktemp("studio") / "recordings"
    recordings.mkdir()
    shutil.copy(BUNDLED / f"{DEMO}.mcap", recordings)
    learner = recordings / "learners" / LEARNER
    learner.mkdir(parents=True)
    final = {"return": LEARNER_RETURN, "reached": True, "time_to_reach_s": 9.0}
    info = {"created_at": "2026-01-01T00:00:00Z", "practice": [{"task": TASK, "final": final}]}
    (learner / "learner.json").write_text(json.dumps({"info": info, "params": {}}))
    return recordings


@pytest.fixture(scope="module")
def served(folder: Path) -> Iterator[Served]:
    s = start_studio(folder.parent)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def page(chromium: Any, served: Served) -> Iterator[Any]:
    pg = chromium.new_page(viewport={"width": 1280, "height": 900})
    # no 3D view: software WebGL on a loaded machine starves the page's frames
    pg.route(f"http://127.0.0.1:{served.viser_port}/**", lambda route: route.abort())
    pg.goto(served.url)
    pg.locator("#learn-section").wait_for()
    yield pg
    pg.close()


def cells(page: Any, who: str) -> list[str]:
    return list(page.locator(f'#learn-table tr[data-who="{who}"] td').all_inner_texts())


def test_the_learners_table_measures_learners_on_the_pilot_to_controller_gap(
    page: Any, served: Served
) -> None:
    from sim import CATALOGUE
    from sim.controller import fly

    # the reference: the tuned controller flying the same task (sim.controller, in-process)
    controller = fly(CATALOGUE[TASK]).return_
    _, listing = served.call("GET", "/api/recordings")
    pilot = next(r["return"] for r in listing if r["id"] == DEMO)
    page.locator('#learn-table tr[data-who="controller"]').wait_for(timeout=120_000)
    who = page.eval_on_selector_all(
        f'#learn-table tr[data-task="{TASK}"]', "rs => rs.map(r => r.dataset.who)"
    )
    assert who == ["pilot", "controller", LEARNER]
    # who, return, gap, at end, reached
    assert cells(page, "controller")[:3] == [
        "controller (reference)",
        f"{controller:.1f}".replace("-", "−"),
        "1.00",
    ]
    assert cells(page, "pilot")[2] == "0.00"
    gap = (LEARNER_RETURN - pilot) / (controller - pilot)  # 0 the pilot, 1 the controller
    assert 0.0 < gap < 1.0  # the crafted learner flies between them
    assert cells(page, LEARNER)[2] == f"{gap:.2f}"
    _, table = served.call("GET", "/api/learners/comparison")
    (entry,) = table
    assert entry["controller"]["return"] == pytest.approx(controller, abs=0.005)
    assert entry["controller"]["reached"] is True and entry["controller"]["flown"] == "controller"
    assert [r["gap_fraction"] for r in entry["rows"]] == pytest.approx([0.0, gap], abs=0.01)


def test_the_controller_flies_live_and_a_stick_takes_over(page: Any, served: Served) -> None:
    page.select_option("#task", TASK)
    page.select_option("#learn-takeover", "api")
    page.click("#learn-controller")
    page.wait_for_function(
        "document.querySelector('#learn-message').textContent.includes('the controller flies')"
    )
    flight = served.call("GET", "/api/flight")[1]
    assert flight["state"] == "flying" and flight["input"] == "controller"
    assert flight["task"]["id"] == TASK
    controller_rec = flight["recording_id"]
    # the controller turns the airship towards ψ = −45° (its sticks, not the pilot's)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and flight["sim"]["psi"] > -0.05:
        time.sleep(0.2)
        flight = served.call("GET", "/api/flight")[1]
    assert flight["sim"]["psi"] < -0.05 and flight["input"] == "controller"
    page.locator("#hud-task").filter(has_text="controller").wait_for()
    served.call("PUT", "/api/flight/sticks", {"pwm": {"main": 1000, "tilt": 1500, "tail": 1800}})
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and flight["input"] != "api":
        time.sleep(0.1)
        flight = served.call("GET", "/api/flight")[1]
    assert flight["input"] == "api" and flight["recording_id"] != controller_rec
    assert served.call("POST", "/api/flight/stop")[0] == 200
