"""Regenerate the README screenshots: the studio flying a waypoint task.

A program pilot (``sim.SyntheticPilot``, seed 0) flies ``waypoint-x+7.0`` through
``PUT /api/flight/sticks`` — the ``api`` input the dashboard's gamepad mode uses —
while headless Chromium shows the dashboard. Run from the repository root:

    python docs/screenshots/take.py

``dashboard-practice.png`` comes from the practice browser test instead:
``AIRSHIP_STUDIO_SCREENSHOTS=1 python -m pytest tests/server/test_practice_browser.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from playwright.sync_api import sync_playwright

from sim import AirshipState, SyntheticPilot, TargetPose, make_task

OUT = Path(__file__).resolve().parent
PORT, VISER_PORT = 8791, 8792
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


def call(method: str, path: str, body: object = None) -> dict:
    req = urllib.request.Request(
        f"http://127.0.0.1:{PORT}{path}",
        method=method,
        data=None if body is None else json.dumps(body).encode(),
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=10) as res:
        return json.loads(res.read())


def started(within_s: float) -> None:
    """Wait for the studio's /api/health (a loaded machine starts it slowly)."""
    deadline = time.monotonic() + within_s
    while True:
        try:
            call("GET", "/api/health")
            return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def fly(seconds: float, pilot: SyntheticPilot) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        f = call("GET", "/api/flight")
        if f["sim"] is None:  # the first step has not run yet
            time.sleep(0.02)
            continue
        state = AirshipState(**f["sim"])
        pose = TargetPose(**f["target"])
        main, tilt, tail = pilot.act(state, pose)
        call(
            "PUT",
            "/api/flight/sticks",
            {"pwm": {"main": int(main), "tilt": int(tilt), "tail": int(tail)}},
        )
        time.sleep(0.02)


def shrink(path: Path) -> None:
    """Keep the committed PNGs small: 1100 px wide, 256-colour palette."""
    from PIL import Image

    img = Image.open(path).convert("RGB")
    img = img.resize((1100, round(img.height * 1100 / img.width)), Image.LANCZOS)
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)


def main() -> int:
    task_id = sys.argv[1] if len(sys.argv) > 1 else "waypoint-x+7.0"
    with tempfile.TemporaryDirectory() as tmp:
        server = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "server.cli",
                "serve",
                "--port",
                str(PORT),
                "--viser-port",
                str(VISER_PORT),
                "--recordings",
                tmp,
                "--calibration",
                f"{tmp}/cal.json",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            started(120.0)
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
                page = browser.new_page(viewport={"width": 1440, "height": 860})
                page.goto(f"http://127.0.0.1:{PORT}/")
                page.frame_locator("#viser").locator("canvas").first.wait_for(timeout=120_000)
                time.sleep(2)
                # dismiss viser's "software WebGL" notice (headless Chromium has no GPU)
                page.frames[1].evaluate("""() => {
                  for (const el of document.querySelectorAll('div')) {
                    if (el.textContent.startsWith('Software WebGL') && el.querySelector('button')) {
                      el.querySelector('button').click(); return;
                    }
                  }
                }""")
                # the form set and the flight started without Playwright's actionability
                # waits: software WebGL on a loaded machine starves the page's frames
                page.evaluate(
                    """(task) => {
                      document.querySelector("#task").value = task;
                      document.querySelector("#task").dispatchEvent(new Event("change"));
                      document.querySelector("#pilot").value = "synthetic pilot (seed 0)";
                      document.querySelector("input[value=api]").click();
                      document.querySelector("#start").click();
                    }""",
                    task_id,
                )
                fly(14.0, SyntheticPilot(make_task(task_id), seed=0))
                page.screenshot(path=str(OUT / "dashboard-flying.png"), timeout=180_000)
                fly(26.0, SyntheticPilot(make_task(task_id), seed=0))
                page.screenshot(path=str(OUT / "dashboard-arriving.png"), timeout=180_000)
                browser.close()
            for name in ("dashboard-flying.png", "dashboard-arriving.png"):
                shrink(OUT / name)
        finally:
            server.terminate()
            server.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
