"""The dashboard as a pilot and a researcher use it, in Chromium against `airship-studio
serve`: a curated dataset (tags beside the recordings, filters, ticks; bad ones left out)
trains a learner on exactly what was ticked; the typed spec and the task list are one
control, flown and refused alike by Start, the headless mission and the live learner;
replay roles are chosen, not taken from the list order; the keyboard says when a click
took its keys and gets them back; results and errors read cleanly."""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.server.conftest import Served, dashboard_page, start_studio, wait_until

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
#: two short demonstrations to train on, and a third to tag bad
TURN, CLIMB, BAD = "demo-waypoint-psi-45", "demo-waypoint-z-3_5", "demo-waypoint-xp3_5"


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    recordings = tmp_path_factory.mktemp("dashboard") / "recordings"
    recordings.mkdir()
    for rid in (TURN, CLIMB, BAD):
        shutil.copy(BUNDLED / f"{rid}.mcap", recordings)
    return recordings


@pytest.fixture(scope="module")
def served(folder: Path) -> Iterator[Served]:
    s = start_studio(folder.parent)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def page(chromium: Any, served: Served) -> Iterator[Any]:
    pg = dashboard_page(chromium, served, f'#rec-section tr[data-id="{BAD}"]')
    yield pg
    pg.close()


def row(page: Any, rid: str) -> Any:
    return page.locator(f'#rec-section tr[data-id="{rid}"]')


def shown_ids(page: Any) -> list[str]:
    return list(
        page.eval_on_selector_all("#rec-section tbody tr", "rs => rs.map(r => r.dataset.id)")
    )


def text(page: Any, selector: str) -> str:
    return str(page.locator(selector).inner_text())


def test_a_tagged_filtered_ticked_dataset_trains_the_learner(
    page: Any, served: Served, folder: Path
) -> None:
    assert sorted(shown_ids(page)) == sorted([TURN, CLIMB, BAD])
    assert all(row(page, r).locator("input.rec-use").is_checked() for r in (TURN, CLIMB, BAD))
    mcap = (folder / f"{BAD}.mcap").read_bytes()

    # tag one bad: shown in the list, unticked, left out; stored beside the MCAP
    row(page, BAD).locator("button.rec-bad").click()
    row(page, BAD).locator(".rec-quality.bad").wait_for()
    assert not row(page, BAD).locator("input.rec-use").is_checked()
    assert "1 tagged bad left out" in text(page, "#rec-dataset")
    assert json.loads((folder / f"{BAD}.tags.json").read_text())["quality"] == "bad"
    assert (folder / f"{BAD}.mcap").read_bytes() == mcap
    # a note, typed into the page's prompt
    page.once("dialog", lambda dialog: dialog.accept("steady turn, good trim"))
    row(page, TURN).locator("button.rec-note-btn").click()
    page.wait_for_function(
        f"document.querySelector('tr[data-id=\"{TURN}\"] .rec-note')?.textContent"
        ".includes('steady turn')"
    )

    # filters: by task (the catalogue id), by pilot, by source
    page.select_option("#rec-filter-task", "waypoint-psi-45")
    assert shown_ids(page) == [TURN]
    assert "training uses 1 ticked" in text(page, "#rec-dataset")
    page.select_option("#rec-filter-task", "")
    page.select_option("#rec-filter-pilot", "synthetic (seed 17)")
    assert shown_ids(page) == [CLIMB]
    page.select_option("#rec-filter-pilot", "")
    page.select_option("#rec-filter-source", "learner")
    assert shown_ids(page) == []
    page.select_option("#rec-filter-source", "")

    # train on what is ticked, watching the job's messages
    assert text(page, "#learn-train") == "train on the 2 ticked recordings"
    page.evaluate("""() => { window.said = [];
      new MutationObserver(() => said.push(document.querySelector('#learn-message').textContent))
        .observe(document.querySelector('#learn-message'), {childList: true, characterData: true,
                                                            subtree: true}); }""")
    page.click("#learn-train")
    page.wait_for_function(
        "document.querySelector('#learn-message').textContent.startsWith('trained')",
        timeout=180_000,
    )
    assert text(page, "#learn-message").endswith("on 2 recordings")
    learner_id = page.locator("#learn-learner").input_value()
    status, learner = served.call("GET", f"/api/learners/{learner_id}")
    assert status == 200 and sorted(learner["recordings"]) == sorted([TURN, CLIMB])
    said = page.evaluate("window.said")
    # the job's messages while it ran (its time-left estimate is checked on a practice job
    # long enough to show one: a training's progress can come in one burst, after ~20 s of
    # compiling on a cold cache, which the page's 0.1 s event stream sees as one change)
    assert any(m.startswith("training running") for m in said), said

    # the tags survive a reload
    page.reload()
    row(page, BAD).locator(".rec-quality.bad").wait_for()
    assert "steady turn, good trim" in row(page, TURN).inner_text()


def test_the_typed_spec_and_the_list_are_one_choice(page: Any, served: Served) -> None:
    page.locator("#learn-learner option").first.wait_for(state="attached")
    page.select_option("#task", "typed")
    page.fill("#task-spec", '{"kind": "waypoint", "x": 3}')
    page.select_option("#task", "mission-3d")  # the typed spec is put away, not flown
    assert page.locator("#task-spec").is_hidden()
    page.check("input[value=api]")
    page.click("#start")
    page.wait_for_function("document.querySelector('#hud-state').textContent === 'FLYING'")
    status = served.call("GET", "/api/flight")[1]
    assert status["task"]["id"] == "mission-3d"
    time.sleep(1.0)
    assert served.call("POST", "/api/flight/stop")[0] == 200
    page.wait_for_function("!document.querySelector('#start').disabled")
    # the end-of-flight card: the recording's return, where the airship ended
    page.locator("#flight-card").wait_for(state="visible")
    entry = served.call("GET", f"/api/recordings/{status['recording_id']}")[1]
    card = text(page, "#flight-card")
    assert card.startswith("mission-3d: ") and f"return {entry['return']:.1f}" in card
    assert "not in the box at the end · in the box for 0.0 s" in card

    jobs = len(served.call("GET", "/api/jobs")[1])
    for typed, error in (
        ('{"kind": "waypoint", "x": ', "task spec is not JSON"),
        ('{"kind": "warp"}', "task spec: kind must be"),
    ):
        page.select_option("#task", "typed")
        page.fill("#task-spec", typed)
        page.click("#start")
        page.wait_for_function(
            f"document.querySelector('#message').textContent.includes({error!r})"
        )
        start_error = text(page, "#message")
        page.click("#learn-mission")
        page.wait_for_function(
            f"document.querySelector('#learn-message').textContent.includes({error!r})"
        )
        assert text(page, "#learn-message") == f"mission: {start_error}"
        page.click("#learn-fly")
        page.wait_for_function(
            "document.querySelector('#learn-message').textContent.startsWith('learner flight')"
        )
        assert text(page, "#learn-message") == f"learner flight: {start_error}"
        assert start_error.count("task spec") == 1  # no doubled prefix
    assert len(served.call("GET", "/api/jobs")[1]) == jobs  # no mission was queued
    assert served.call("GET", "/api/flight")[1]["state"] == "idle"
    page.select_option("#task", "waypoint-psi-45")


def test_replay_roles_are_chosen_not_taken_from_the_list(page: Any, served: Served) -> None:
    # the list's first row chosen as a ghost, a later one as the pilot
    first, later = shown_ids(page)[0], shown_ids(page)[-1]
    row(page, first).locator("select.rec-role").select_option("ghost")
    row(page, later).locator("select.rec-role").select_option("pilot")
    page.click("#rec-replay-btn")
    page.locator("#rec-replay").wait_for(state="visible")
    replay = served.call("GET", "/api/replay")[1]
    assert [(r["id"], r["role"]) for r in replay["recordings"]] == [
        (later, "pilot"),
        (first, "ghost"),
    ]
    assert "▮▮" in text(page, "#rec-play")  # pause: a glyph the page's fonts have
    page.click("#rec-stop")
    page.locator("#rec-replay").wait_for(state="hidden")


def test_the_keyboard_says_when_a_click_took_its_keys(page: Any, served: Served) -> None:
    page.check("input[value=keyboard]")
    page.click("#start")
    page.wait_for_function("document.querySelector('#hud-state').textContent === 'FLYING'")
    page.click("#panel h1")
    assert page.locator("#kb-capture").is_hidden()
    page.wait_for_function("document.querySelector('#hud-task').textContent.endsWith('· keyboard')")
    left = float(text(page, "#hud-left").removesuffix(" s left"))
    status = served.call("GET", "/api/flight")[1]
    # the countdown: the task's duration less the flight time (read a moment apart)
    assert abs(status["task"]["duration_s"] - left - status["sim"]["t"]) < 3
    page.locator("#viser").click(position={"x": 300, "y": 300})  # into the 3D view's frame
    page.locator("#kb-capture").wait_for(state="visible")
    assert "click the banner" in text(page, "#kb-state")
    page.click("#kb-capture")
    page.locator("#kb-capture").wait_for(state="hidden")
    page.keyboard.down("w")
    time.sleep(1.0)
    page.keyboard.up("w")

    def throttle() -> int:
        """The applied throttle, µs, once above 1050 (else 0)."""
        main = int(served.call("GET", "/api/flight")[1]["pilot_input"]["pwm"][0])
        return main if main > 1050 else 0

    # W reached the page: the throttle rose from 1000 µs (at 500 µs/s while held, sampled
    # at the page's frame rate, which a loaded machine slows); the page's PUT of its sticks
    # reaches the studio when a loaded machine lets it: waited for, not slept on
    main = wait_until(throttle, within_s=60.0, every_s=0.1)
    assert main > 1050, served.call("GET", "/api/flight")[1]["pilot_input"]
    assert served.call("POST", "/api/flight/stop")[0] == 200
    page.check("input[value=sliders]")


def test_results_and_errors_read_cleanly(page: Any, served: Served, tmp_path: Path) -> None:
    assert page.locator("link[rel=icon]").count() == 1
    # the calibration's numbers fit their fields (not cut to "150" of 1500)
    page.click("#serial-section summary")
    clipped = page.eval_on_selector_all(
        "#cal-table input[type=number]",
        "es => es.filter(e => e.scrollWidth > e.clientWidth)"
        ".map(e => e.dataset.stick + '.' + e.dataset.field)",
    )
    assert page.locator("#cal-table input[type=number]").count() == 15 and clipped == []
    page.click("#serial-section summary")
    garbage = tmp_path / "not a flight.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 100)
    page.set_input_files("#rec-upload", str(garbage))
    page.wait_for_function(
        "document.querySelector('#rec-message').textContent.startsWith('upload of')"
    )
    said = text(page, "#rec-message")
    assert said.startswith("upload of not a flight.mcap refused: not kept:")
    assert ".upload" not in said and "the upload" in said
