"""The dashboard's learning panel in Chromium against `airship-studio serve`: train from
the pilot recordings (job followed over server-sent events), a headless mission, then the
learner flies the live airship until the pilot's sticks take over."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from tests.server.conftest import start_studio, sticks_take_over

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"


def test_learning_panel_trains_flies_a_mission_and_hands_over(
    tmp_path: Path, chromium: Any
) -> None:
    folder = tmp_path / "recordings"
    folder.mkdir()
    shutil.copy(BUNDLED / "demo-waypoint-psi-45.mcap", folder)
    served = start_studio(tmp_path)
    try:
        page = chromium.new_page()
        # no 3D view: software WebGL on a loaded machine starves the page, and a click
        # waits for the frame's pending navigation (test_browser covers the view)
        page.route(f"http://127.0.0.1:{served.viser_port}/**", lambda route: route.abort())
        page.goto(served.url)
        page.locator("#learn-section").wait_for()
        page.select_option("#task", "waypoint-psi-45")
        page.click("#learn-train")
        page.wait_for_function(
            "document.querySelector('#learn-message').textContent.startsWith('trained')",
            timeout=120_000,
        )
        page.wait_for_function("document.querySelector('#learn-learner').value !== ''")
        learner_id = page.locator("#learn-learner").input_value()
        status, learner = served.call("GET", f"/api/learners/{learner_id}")
        assert status == 200 and learner["recordings"] == ["demo-waypoint-psi-45"]

        page.click("#learn-mission")
        page.wait_for_function(
            "document.querySelector('#learn-message').textContent.startsWith('mission done')",
            timeout=120_000,
        )
        # the demonstrated turn is reached (the 16 s demonstration tells nothing of the
        # 120 s that follow: where the airship ends is not asserted)
        assert " s" in page.locator("#learn-message").inner_text().split("reached")[1]

        page.select_option("#learn-takeover", "api")
        page.click("#learn-fly")
        page.wait_for_function(
            "document.querySelector('#learn-message').textContent.includes('the learner flies')"
        )
        status, flight = served.call("GET", "/api/flight")
        assert flight["state"] == "flying" and flight["input"] == "learner"
        learner_rec = flight["recording_id"]
        flight = sticks_take_over(served, {"main": 1000, "tilt": 1500, "tail": 1700})
        assert flight["input"] == "api" and flight["recording_id"] != learner_rec
        assert served.call("POST", "/api/flight/stop")[0] == 200
        page.close()
    finally:
        served.stop()
