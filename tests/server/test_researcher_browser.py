"""A researcher's path through the dashboard in Chromium, without the API: pick the 24
demonstrations (two sloppy flights tagged bad), train, practise a task, compare the two
learners beside the pilot in the learners table, replay the best beside the pilot."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from tests.server.conftest import start_studio
from tests.server.test_recording_util import fly

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
DEMOS = sorted(p.stem for p in BUNDLED.glob("demo-*.mcap"))
TASK, DEMO = "waypoint-psi-45", "demo-waypoint-psi-45"
SLOPPY = ("sloppy-1", "sloppy-2")


def test_pick_24_demonstrations_train_practise_compare_and_replay(
    tmp_path: Path, chromium: Any
) -> None:
    assert len(DEMOS) == 24
    folder = tmp_path / "recordings"
    folder.mkdir()
    for rid in DEMOS:
        shutil.copy(BUNDLED / f"{rid}.mcap", folder)
    for rid in SLOPPY:  # full throttle on the sticks, pilot "tester"
        fly(folder, rid, seconds=3.0)
    served = start_studio(tmp_path)
    try:
        page = chromium.new_page(viewport={"width": 1280, "height": 900})
        page.route(f"http://127.0.0.1:{served.viser_port}/**", lambda route: route.abort())
        page.goto(served.url)
        page.locator('#rec-section tr[data-id="sloppy-2"]').wait_for()

        # pick the demonstrations: the sloppy flights (filtered by their pilot) tagged bad
        page.select_option("#rec-filter-pilot", "tester")
        for rid in SLOPPY:
            page.locator(f'tr[data-id="{rid}"] button.rec-bad').click()
            page.locator(f'tr[data-id="{rid}"] .rec-quality.bad').wait_for()
        page.select_option("#rec-filter-pilot", "")
        page.wait_for_function(
            "document.querySelector('#learn-train').textContent"
            " === 'train on the 24 ticked recordings'"
        )

        page.click("#learn-train")
        page.wait_for_function(
            "document.querySelector('#learn-message').textContent.startsWith('trained')",
            timeout=300_000,
        )
        imitator = page.locator("#learn-learner").input_value()
        assert sorted(served.call("GET", f"/api/learners/{imitator}")[1]["recordings"]) == DEMOS

        # practise a task: a second learner, practised from the first
        page.select_option("#task", TASK)
        page.fill("#learn-flights", "2")
        page.click("#learn-practice")
        page.wait_for_function(
            "document.querySelector('#learn-practice-message').textContent.startsWith('practised')",
            timeout=600_000,
        )
        practised = page.locator("#learn-learner").input_value()
        assert practised != imitator

        # a headless mission of the practised learner: a recording to replay
        page.click("#learn-mission")
        page.wait_for_function(
            "document.querySelector('#learn-message').textContent.startsWith('mission done')",
            timeout=300_000,
        )
        mission = page.locator("#learn-message").inner_text().split(",")[1].split(":")[0].strip()

        # the table: the task with the pilot first, the controller (the reference), then both
        # learners (the practised one by its mission now, no longer by its practice flight)
        page.wait_for_function(
            f"document.querySelector('#learn-table tr[data-who=\"{practised}\"] td.who')"
            "?.textContent.includes('(') === false",
            timeout=180_000,
        )
        who = page.eval_on_selector_all(
            f'#learn-table tr[data-task="{TASK}"]', "rs => rs.map(r => r.dataset.who)"
        )
        assert who[:2] == ["pilot", "controller"] and sorted(who[2:]) == sorted(
            [imitator, practised]
        )
        status, table = served.call("GET", "/api/learners/comparison")
        rows = {
            r["learner_id"] or "pilot": r for t in table if t["task"] == TASK for r in t["rows"]
        }
        assert rows["pilot"]["recording_id"] == DEMO
        assert rows[practised]["recording_id"] == mission
        assert rows[imitator]["flown"] == "before practice"
        shown = page.locator(f'#learn-table tr[data-who="{practised}"] td').all_inner_texts()
        assert shown[1] == f"{rows[practised]['return']:.1f}".replace("-", "−")

        # replay the best beside the pilot
        page.locator("#learn-table .learn-replay-best").first.click()
        page.locator("#rec-replay").wait_for(state="visible")
        replay = served.call("GET", "/api/replay")[1]
        assert [(r["id"], r["role"]) for r in replay["recordings"]] == [
            (DEMO, "pilot"),
            (mission, "ghost"),
        ]
        page.close()
    finally:
        served.stop()
