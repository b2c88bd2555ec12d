"""The dashboard's reference and pilot aids in Chromium against `airship-studio serve`: the
learners table measures each learner on the pilot → controller gap, with the tuned
controller's row as the reference; the controller flies the live airship until a stick
takes over; the live and replay plots keep a least span and room for their labels; one
play / scrub / speed control with the 3D view's and a time cursor on its plots; training
progress in proportion to the work."""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.server.conftest import (
    Served,
    dashboard_page,
    start_studio,
    sticks_take_over,
    wait_until,
)

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
DEMO, TASK = "demo-waypoint-psi-45", "waypoint-psi-45"
#: three more short demonstrations (about the size of DEMO): a training on four
OTHERS = ("demo-waypoint-psip45", "demo-waypoint-z-3_5", "demo-waypoint-z-6_5")
#: a learner whose practice on TASK ended with this greedy return (written as training
#: writes a practised learner's record: ``info.practice[].final``)
LEARNER, LEARNER_RETURN = "20260101T000000-learner-crafted", -4.4


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    recordings = tmp_path_factory.mktemp("studio") / "recordings"
    recordings.mkdir()
    for rid in (DEMO, *OTHERS):
        shutil.copy(BUNDLED / f"{rid}.mcap", recordings)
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
    pg = dashboard_page(chromium, served, "#learn-section")
    yield pg
    pg.close()


def cells(page: Any, who: str) -> list[str]:
    return list(page.locator(f'#learn-table tr[data-who="{who}"] td').all_inner_texts())


def test_the_learners_table_measures_learners_on_the_pilot_to_controller_gap(
    page: Any, served: Served
) -> None:
    from sim import CATALOGUE
    from sim.controller import fly

    _, listing = served.call("GET", "/api/recordings")
    pilot = next(r["return"] for r in listing if r["id"] == DEMO)
    page.locator('#learn-table tr[data-who="controller"]').wait_for(timeout=120_000)
    # the reference: the tuned controller flying the same task (sim.controller, in-process),
    # once the studio has flown it: on a cold numba cache the studio's worker compiles the
    # controller's flight, and flying it here at the same time compiled it twice at once
    controller = fly(CATALOGUE[TASK]).return_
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
    try:
        # the controller turns the airship towards ψ = −45° (its sticks, not the pilot's);
        # no sample yet (sim None) until the loop's first step, which on a cold numba cache
        # waits for the controller's kernels
        def turned() -> Any:
            f = served.call("GET", "/api/flight")[1]
            return f if f["sim"] is not None and f["sim"]["psi"] < -0.05 else None

        flight = wait_until(turned) or served.call("GET", "/api/flight")[1]
        assert flight["sim"] is not None and flight["sim"]["psi"] < -0.05, flight
        assert flight["input"] == "controller", flight
        page.locator("#hud-task").filter(has_text="controller").wait_for()
        flight = sticks_take_over(served, {"main": 1000, "tilt": 1500, "tail": 1800})
        assert flight["input"] == "api" and flight["recording_id"] != controller_rec
    finally:
        stopped = served.call("POST", "/api/flight/stop")[0]
    assert stopped == 200


@pytest.fixture(scope="module")
def view(chromium: Any, served: Served) -> Iterator[tuple[Any, Any]]:
    """A dashboard page with its 3D view, and the view's frame (a small window: less for
    software WebGL to draw)."""
    pg = chromium.new_page(viewport={"width": 1000, "height": 700})
    pg.goto(served.url)
    pg.frame_locator("#viser").locator("canvas").first.wait_for(timeout=60_000)
    frame = next(f for f in pg.frames if f"127.0.0.1:{served.viser_port}" in f.url)
    yield pg, frame
    pg.close()


#: in the view's frame: every uPlot chart's title, y range, y labels and the room they get
CHARTS = """() => Object.values(window.__viserTestpoints?.uplots || {}).map(({chart}) => {
  const y = chart.axes[1], ctx = document.createElement("canvas").getContext("2d");
  ctx.font = y.font[0];
  const labels = y._values || [];
  return {title: chart.root.querySelector(".u-title")?.textContent, min: chart.scales.y.min,
    max: chart.scales.y.max, labels, room: y._size - y.ticks.size - y.gap,
    widest: Math.max(0, ...labels.map((l) => ctx.measureText(l).width)),
    data: chart.data.map((c) => Array.from(c))};
})"""


def charts(frame: Any) -> dict[str, dict[str, Any]]:
    return {c["title"]: c for c in frame.evaluate(CHARTS)}


def test_live_plots_keep_a_least_span_and_room_for_their_labels(
    view: tuple[Any, Any], served: Served
) -> None:
    """A hovering airship (sticks neutral): its u, w, r are noise about 0, drawn flat on a
    range at least the plot's least span wide, never uPlot's 0-100 of a flat series."""
    _, frame = view
    # the last test's flight, still drawn until this flight's first sample clears it
    before = {t: c["data"] for t, c in charts(frame).items()}
    # started through the API: the page's own buttons are tested without the 3D view
    # (software WebGL on a loaded machine starves the page's frames, so clicks wait)
    assert served.call("POST", "/api/flight/start", {"task": TASK, "input": "sliders"})[0] == 201
    try:
        check_live_plots(frame, before)
    finally:  # the next tests start flights of their own
        served.call("POST", "/api/flight/stop")  # 409 if the task's 120 s have run out


def check_live_plots(frame: Any, before: dict[str, Any]) -> None:
    from server.live.scene import MIN_SPAN

    # This flight's plots are the ones that keep changing: the last flight's, stopped, change
    # once at most, when they reach a page that opened after ``before`` was read (the view's
    # first sync with the studio), and then stay until this flight's first sample clears them
    deadline = time.monotonic() + 120  # a loaded machine draws the view slowly
    last: dict[str, Any] = {}  # the data of the poll before
    while time.monotonic() < deadline:
        live = {t: c for t, c in charts(frame).items() if t in MIN_SPAN}
        if (
            len(live) == len(MIN_SPAN) == len(last)
            and all(c["data"] not in (before.get(t), last[t]) for t, c in live.items())
            and all(len(c["data"][0]) > 5 for c in live.values())
            and all(c["labels"] for c in live.values())  # the axes drawn
        ):
            break
        last = {t: c["data"] for t, c in live.items()}
        time.sleep(0.5)
    assert sorted(live) == sorted(MIN_SPAN), sorted(live)
    for title, c in live.items():
        values = [v for col in c["data"][1:] for v in col if math.isfinite(v)]
        assert c["max"] - c["min"] >= MIN_SPAN[title] - 1e-9, (title, c["min"], c["max"])
        assert c["min"] <= min(values) and max(values) <= c["max"], title  # the data in view
        assert c["labels"] and c["widest"] <= c["room"], (title, c["labels"], c["room"])
    speeds = live["speeds u, w (m/s)"]
    assert max(abs(v) for col in speeds["data"][1:] for v in col) < 0.02  # hovering: noise
    assert speeds["max"] - speeds["min"] <= 0.5  # not a 0-100 axis


#: in the page: every value the training's progress bar shows, in order
WATCH_PROGRESS = """() => {
  window.progressSeen = [];
  const bar = document.querySelector("#learn-progress");
  setInterval(() => {
    const v = bar.hidden ? null : bar.value;
    if (v !== null && v !== window.progressSeen.at(-1)) window.progressSeen.push(v);
  }, 20);
}"""


def test_training_progress_moves_in_proportion_to_the_work(
    page: Any, served: Served, folder: Path, tmp_path: Path
) -> None:
    """Four recordings of about one size: reading each and then learning from them fill
    the bar in steps of about a fifth; before, reading took a tenth of the bar and the
    learning none (0.075 → 1.0 at the end). The bar shows the job's progress as its event
    stream samples it (the latest every 0.1 s, which may merge steps, on a quiet machine
    and on a loaded one): the steps are checked on every report of the same training run
    again in this process, and the bar on showing those reports, in order."""
    from server.learning import training

    page.evaluate(WATCH_PROGRESS)
    # exactly the four (the flights of the tests before recorded more, and the last one's
    # recording can reach the list after an untick, ticked as every new one is): the list
    # read again from the server before each try
    four = "document.querySelector('#learn-train').textContent.includes(' 4 ')"
    deadline = time.monotonic() + 60
    while True:
        page.evaluate("window.airshipRecordings.refresh()")
        page.click("#rec-untick-shown")
        for rid in (DEMO, *OTHERS):
            page.locator(f'#rec-section tr[data-id="{rid}"] input.rec-use').check()
        if page.evaluate(four) or time.monotonic() > deadline:
            break
        time.sleep(1.0)
    page.wait_for_function(four)
    page.click("#learn-train")
    page.wait_for_function(
        "document.querySelector('#learn-message').textContent.startsWith('trained')",
        timeout=240_000,
    )
    seen = [0.0, *page.evaluate("window.progressSeen"), 1.0]
    # the job's every report: the same request (its recordings in the page's order, its
    # parameters) trained again here, on the same files
    job = [j for j in served.call("GET", "/api/jobs")[1] if j["kind"] == "training"][-1]
    request = training.check_request(folder, job["params"]["recordings"], job["params"]["params"])
    assert sorted(request.recording_ids or ()) == sorted((DEMO, *OTHERS)), job
    reported = [0.0]
    training.train(folder, tmp_path / "learners", request, lambda f, m: reported.append(f))
    steps = [b - a for a, b in zip(reported, reported[1:], strict=False)]
    assert all(s >= 0 for s in steps), reported
    # no jump: a recording read is ≈ 0.19 of the bar, the learning 0.25; it was 0.925
    assert max(steps) <= 0.5, reported
    assert len([v for v in reported if 0 < v < 1]) >= 2, reported
    # the bar: those reports, never going back, moving while the job ran
    assert set(seen) <= {*reported, 1.0}, (seen, reported)
    assert all(b >= a for a, b in zip(seen, seen[1:], strict=False)), seen
    assert len([v for v in seen if 0 < v < 1]) >= 1, seen


def stick_sliders(frame: Any) -> list[dict[str, Any]]:
    """The Sticks panel's three sliders of the 3D view: value and whether locked."""
    return list(
        frame.evaluate(
            """() => [...document.querySelectorAll('[role=slider]')].slice(-3).map((s) => ({
              value: Number(s.getAttribute('aria-valuenow')),
              locked: s.closest('[data-disabled]') !== null
                || s.getAttribute('aria-disabled') === 'true'}))"""
        )
    )


def test_the_sticks_panel_shows_the_sticks_that_fly(view: tuple[Any, Any], served: Served) -> None:
    """While the api input flies, the 3D view's Sticks panel shows its sticks, locked (it
    showed the sliders' neutral sticks, stale); after the flight, the sliders' own."""
    _, frame = view
    assert served.call("POST", "/api/flight/start", {"task": TASK, "input": "api"})[0] == 201
    pwm = {"main": 1200, "tilt": 1600, "tail": 1400}
    assert served.call("PUT", "/api/flight/sticks", {"pwm": pwm})[0] == 200
    shown = wait_until(
        lambda: (
            [s["value"] for s in stick_sliders(frame)] == [1200, 1600, 1400]
            and stick_sliders(frame)
        )
    )
    assert [s["value"] for s in shown] == [1200, 1600, 1400], shown
    assert all(s["locked"] for s in shown), shown
    assert served.call("POST", "/api/flight/stop")[0] == 200
    free = wait_until(lambda: not any(s["locked"] for s in stick_sliders(frame)))
    assert free and [s["value"] for s in stick_sliders(frame)] == [1000, 1500, 1500]


def test_a_chase_camera_follows_the_airship(view: tuple[Any, Any], served: Served) -> None:
    """Ticked in the 3D view, the camera sits 5 m behind and 1.8 m above the airship
    (5.3 m from it); unticked, the framing of the airship and its target (≥ 11.5 m)."""
    _, frame = view
    distance = "() => window.__viserMutable.cameraControl.distance"
    assert served.call("POST", "/api/flight/start", {"task": TASK, "input": "api"})[0] == 201
    assert wait_until(lambda: frame.evaluate(distance) > 10.0)
    frame.get_by_text("chase camera").click(force=True)
    assert wait_until(lambda: abs(frame.evaluate(distance) - 5.31) < 0.3), frame.evaluate(distance)
    frame.get_by_text("chase camera").click(force=True)
    assert wait_until(lambda: frame.evaluate(distance) > 10.0), frame.evaluate(distance)
    assert served.call("POST", "/api/flight/stop")[0] == 200


def test_one_play_scrub_speed_control_and_a_time_cursor(
    page: Any, view: tuple[Any, Any], served: Served
) -> None:
    """The dashboard's and the 3D view's replay controls are one: play, pause, scrub and
    speed set in either show in both; every replay plot draws its time cursor at τ. (The
    dashboard without its 3D view is clicked, the 3D view of the other page is watched and
    clicked: software WebGL on a loaded machine starves the page it runs in.)"""
    from server.live.replay import MIN_SPAN

    _, frame = view
    page.locator(f'#rec-section tr[data-id="{OTHERS[1]}"]').wait_for(timeout=120_000)
    page.locator(f'#rec-section tr[data-id="{DEMO}"] select.rec-role').select_option("pilot")
    page.locator(f'#rec-section tr[data-id="{OTHERS[1]}"] select.rec-role').select_option("ghost")
    page.click("#rec-replay-btn")
    page.locator("#rec-replay").wait_for(state="visible", timeout=60_000)
    label = {True: ("Pause", "▮▮"), False: ("Play", "▶")}  # (3D view's, dashboard's)

    def shows(playing: bool) -> bool:
        view_label, dash_label = label[playing]
        return bool(
            frame.get_by_role("button", name=view_label, exact=True).count() == 1
            and page.locator("#rec-play").text_content() == dash_label
        )

    # from the dashboard: a quarter speed (the replay plays long enough to be watched),
    # paused, near the start
    page.select_option("#rec-speed", "0.25")
    assert wait_until(lambda: served.call("GET", "/api/replay")[1]["speed"] == 0.25)
    if served.call("GET", "/api/replay")[1]["playing"]:
        # the button toggles what it shows: once it shows the replay playing (the page polls
        # the replay 4 times a second), a click pauses it
        assert wait_until(lambda: page.locator("#rec-play").text_content() == "▮▮")
        page.click("#rec-play")
    page.locator("#rec-scrub").fill("2")
    assert wait_until(lambda: shows(False))
    # play in the 3D view: the dashboard's button follows
    # (a click event: a starved frame never settles for Playwright's actionability checks)
    frame.get_by_role("button", name="Play", exact=True).dispatch_event("click")
    assert wait_until(lambda: shows(True))
    # pause from the dashboard: the 3D view's button follows
    page.click("#rec-play")
    assert wait_until(lambda: shows(False))
    # scrub in the dashboard: the 3D view's slider and every plot's cursor follow
    page.locator("#rec-scrub").fill("5")  # a range input: set as a drag leaves it
    assert wait_until(lambda: served.call("GET", "/api/replay")[1]["t_s"] == 5.0)
    t_slider = "() => Number(document.querySelector('[role=slider]').getAttribute('aria-valuenow'))"
    assert wait_until(lambda: frame.evaluate(t_slider) == 5.0), frame.evaluate(t_slider)

    def cursors() -> dict[str, Any]:
        # the replay's plots: τ, the two recordings, the cursor (a live plot has a title too)
        plots = {
            c["title"]: c
            for c in frame.evaluate(CHARTS)
            if c["title"] in MIN_SPAN and len(c["data"]) == 4
        }
        out = {}
        for title, c in plots.items():
            x, cursor = c["data"][0], c["data"][-1]
            at = [x[i] for i, v in enumerate(cursor) if math.isfinite(v)]  # NaN elsewhere
            out[title] = (at, [v for v in cursor if math.isfinite(v)], c["min"], c["max"])
        return (
            out
            if len(out) == len(MIN_SPAN) and all(v[0] == [5.0, 5.0] for v in out.values())
            else {}
        )

    drawn = wait_until(cursors)
    assert sorted(drawn) == sorted(MIN_SPAN), drawn
    for title, (_, ends, lo, hi) in drawn.items():
        assert ends == [lo, hi], title  # a vertical line across the plot
        assert hi - lo >= MIN_SPAN[title] - 1e-9, title
    # speed chosen in the 3D view shows in the dashboard
    frame.get_by_label("speed ×").click(force=True)
    frame.get_by_role("option", name="4", exact=True).click(force=True)
    page.wait_for_function("document.querySelector('#rec-speed').value === '4'", timeout=60_000)
    assert served.call("GET", "/api/replay")[1]["speed"] == 4.0
    assert served.call("DELETE", "/api/replay")[0] == 204
