"""The dashboard's practice action and hangar geofence in Chromium against `airship-studio
serve`: train on one bundled demonstration, practise its task from the learning panel (the
learning curve drawn from the job's progress events as flights come in, then the practised
learner in the list and flying a mission), a practice job that fails shows its message, and
a live flight that leaves the hangar says when."""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.server.conftest import Served, dashboard_page, start_studio, viser_url

ROOT = Path(__file__).resolve().parents[2]
#: where the practice screenshot goes: the README's docs/screenshots only when asked
#: (``AIRSHIP_STUDIO_SCREENSHOTS=1``), so a test run never rewrites the checkout
SCREENSHOTS = os.environ.get("AIRSHIP_STUDIO_SCREENSHOTS") == "1"
TASK = "waypoint-psi-45"
FLIGHTS = 3


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    tmp = tmp_path_factory.mktemp("practice")
    (tmp / "recordings").mkdir()
    shutil.copy(ROOT / "recordings" / "demo-waypoint-psi-45.mcap", tmp / "recordings")
    s = start_studio(tmp)
    yield s
    s.stop()


def practice_jobs(served: Served) -> list[dict[str, Any]]:
    return [j for j in served.call("GET", "/api/jobs")[1] if j["kind"] == "practice"]


@pytest.fixture(scope="module")
def page(chromium: Any, served: Served) -> Iterator[Any]:
    pg = dashboard_page(chromium, served, "#learn-section")  # no 3D view until the screenshot
    yield pg
    pg.close()


def text(page: Any, selector: str) -> str:
    return str(page.locator(selector).inner_text())


def test_practice_plots_the_curve_live_and_adds_the_practised_learner(
    page: Any, served: Served, tmp_path: Path
) -> None:
    page.select_option("#task", TASK)
    page.click("#learn-train")
    page.wait_for_function(
        "document.querySelector('#learn-message').textContent.startsWith('trained')",
        timeout=120_000,
    )
    page.wait_for_function("document.querySelector('#learn-learner').value !== ''")
    parent = page.locator("#learn-learner").input_value()
    assert text(page, "#learn-info") == "trained on 1 recording"

    page.fill("#learn-flights", str(FLIGHTS))
    page.click("#learn-practice")
    # a point drawn while the imitation line is not: it came from a progress event (the
    # imitation return is only in the result), i.e. the curve is drawn live
    page.wait_for_function(
        "document.querySelectorAll('#learn-curve circle.point').length >= 1"
        " && !document.querySelector('#learn-curve line.imitation')",
        timeout=180_000,
    )
    assert page.locator("#learn-practice").is_disabled()
    assert page.locator("#learn-practice-cancel").is_visible()
    page.wait_for_function(
        "document.querySelector('#learn-practice-message').textContent.startsWith('practised')",
        timeout=300_000,
    )

    child = page.locator("#learn-learner").input_value()
    assert child != parent
    status, learner = served.call("GET", f"/api/learners/{child}")
    assert status == 200 and learner["parent_id"] == parent
    result = practice_jobs(served)[-1]["result"]
    assert result["learner_id"] == child and len(result["curve"]) == FLIGHTS

    # one point per flight, each titled with its greedy return; the curve never goes down,
    # so (SVG y grows downwards) no point lies below the one before it
    titles = page.locator("#learn-curve circle.point title").all_text_contents()
    assert titles == [
        f"flight {i + 1}: greedy return {v:.2f}".replace("-", "−")
        for i, v in enumerate(result["curve"])
    ]
    cy = [float(c.get_attribute("cy")) for c in page.locator("#learn-curve circle.point").all()]
    assert all(b <= a + 1e-9 for a, b in zip(cy, cy[1:], strict=False))
    imitation = page.locator("#learn-curve line.imitation")
    assert float(imitation.get_attribute("y1")) >= max(cy) - 1e-9  # below (or at) every point
    label = f"imitation {result['imitation_return']:.1f}".replace("-", "−")
    assert page.locator("#learn-curve .imitation-label").text_content() == label
    assert page.locator("#learn-practice").is_enabled()
    assert not page.locator("#learn-practice-cancel").is_visible()

    option = page.locator(f"#learn-learner option[value='{child}']")
    assert option.inner_text().endswith(f"practised from {parent}")
    assert text(page, "#learn-info").startswith(
        f"practised from {parent} on {TASK}: {FLIGHTS} flights"
    )

    page.unroute(viser_url(served))
    page.evaluate("document.getElementById('viser').src = document.getElementById('viser').src")
    page.frame_locator("#viser").locator("canvas").first.wait_for(timeout=60_000)
    page.locator("#learn-section").evaluate("(e) => e.scrollIntoView()")
    time.sleep(3.0)  # the 3D view has drawn the hangar and the airship
    shot = (ROOT / "docs" / "screenshots" if SCREENSHOTS else tmp_path) / "dashboard-practice.png"
    page.screenshot(path=str(shot), timeout=180_000)  # software WebGL: slow frames
    assert shot.stat().st_size > 10_000  # a drawn page, not an empty frame
    page.route(viser_url(served), lambda route: route.abort())
    page.evaluate("document.getElementById('viser').src = 'about:blank'")

    # the practised learner is selectable for a mission, and flies it
    page.click("#learn-mission")
    page.wait_for_function(
        "document.querySelector('#learn-message').textContent.startsWith('mission done')",
        timeout=180_000,
    )
    missions = [j for j in served.call("GET", "/api/jobs")[1] if j["kind"] == "mission"]
    assert missions[-1]["params"]["learner"] == child

    # a long practice, cancelled from the panel
    page.fill("#learn-flights", "30")
    page.click("#learn-practice")
    page.locator("#learn-practice-cancel").wait_for(state="visible")
    # on the way, the time left: once the job has run 2 s and made 2 % of its progress
    page.wait_for_function(
        "/^practice running.* · about \\d+( min \\d+)? s left$/"
        ".test(document.querySelector('#learn-practice-message').textContent)",
        timeout=120_000,
    )
    page.click("#learn-practice-cancel")
    page.wait_for_function(
        "document.querySelector('#learn-practice-message').textContent === 'practice cancelled'",
        timeout=60_000,
    )
    assert practice_jobs(served)[-1]["status"] == "cancelled"
    assert page.locator("#learn-practice").is_enabled()
    assert page.locator("#learn-learner").input_value() == child  # no new learner


def test_a_failed_practice_job_shows_why(page: Any, served: Served) -> None:
    # a learner whose datasets are missing: listed (its learner.json reads), and the
    # request is accepted, but the job cannot load it
    before = len(practice_jobs(served))
    learners_dir = Path(served.proc.args[served.proc.args.index("--recordings") + 1]) / "learners"
    damaged = learners_dir / "20200101T000000-learner-dead"
    damaged.mkdir(parents=True)
    (damaged / "learner.json").write_text(
        json.dumps(
            {
                "format": "airship-studio-airship-learner",
                "version": 3,
                "params": {},
                "info": {"created_at": "2020-01-01T00:00:00Z", "recordings": []},
            }
        )
    )
    page.reload()
    page.wait_for_function(
        "[...document.querySelectorAll('#learn-learner option')]"
        ".some((o) => o.value === '20200101T000000-learner-dead')"
    )
    page.select_option("#learn-learner", "20200101T000000-learner-dead")
    page.select_option("#task", TASK)
    page.fill("#learn-flights", "2")
    page.click("#learn-practice")
    page.wait_for_function(
        "document.querySelector('#learn-practice-message').textContent"
        ".startsWith('practice failed')",
        timeout=60_000,
    )
    job = practice_jobs(served)[-1]
    assert job["status"] == "failed" and job["message"]
    assert text(page, "#learn-practice-message") == f"practice failed: {job['message']}"
    assert page.locator("#learn-practice").is_enabled()

    # bad input from the page: the API's 422 is shown, nothing starts
    page.fill("#learn-flights", "0")
    page.click("#learn-practice")
    assert text(page, "#learn-practice-message") == "flights: a whole number from 1 to 200"
    page.select_option("#task", "typed")
    page.fill("#task-spec", '{"kind": "waypoint", "x": 999}')
    page.fill("#learn-flights", "2")
    page.click("#learn-practice")
    page.wait_for_function(
        "document.querySelector('#learn-practice-message').textContent.startsWith('practice: ')"
    )
    assert len(practice_jobs(served)) == before + 1  # the failed one, no other
    page.fill("#task-spec", "")
    page.select_option("#task", TASK)


def test_a_flight_that_leaves_the_hangar_says_when(page: Any, served: Served) -> None:
    """Full thrust with the ducts tilted fully down drives the airship, which starts 5 m
    above the floor (z = -5 m NED), through the floor z = 0 (``sim.hangar``) in ~21 s."""
    page.select_option("#task", "waypoint-x+7.0")
    page.check("input[value=api]")
    page.click("#start")
    page.wait_for_function("document.querySelector('#hud-state').textContent === 'FLYING'")
    assert served.call(
        "PUT", "/api/flight/sticks", {"pwm": {"main": 2000, "tilt": 1000, "tail": 1500}}
    )[1]["applied"]
    page.wait_for_function(
        "document.querySelector('#message').textContent.startsWith('left the hangar')",
        timeout=120_000,
    )
    flight = served.call("GET", "/api/flight")[1]
    assert flight["state"] == "idle" and flight["finished"]
    left = flight["left_hangar_s"]
    assert left is not None and flight["sim"]["t"] == pytest.approx(left, abs=1e-9)
    assert flight["sim"]["z"] > 0.0  # through the floor
    message = text(page, "#message")
    assert re.fullmatch(
        rf"left the hangar at t = {left:.1f} s: flight ended · saved \S+", message
    ), message
    assert page.locator("#hud-hangar").is_visible()
    assert text(page, "#hud-hangar") == f"⚠ left the hangar at t = {left:.1f} s"
