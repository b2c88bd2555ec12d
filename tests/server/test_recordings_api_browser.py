"""The dashboard's recordings panel in Chromium against `airship-studio serve`:
crash recovery at start, list, replay side by side, delete, upload."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from tests.server.conftest import start_studio

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
PILOT, GHOST = "demo-waypoint-xp7_0", "demo-waypoint-xp3_5"


def test_recordings_panel_lists_replays_deletes_and_uploads(tmp_path: Path, chromium: Any) -> None:
    folder = tmp_path / "recordings"
    folder.mkdir()
    for rid in (PILOT, GHOST):
        shutil.copy(BUNDLED / f"{rid}.mcap", folder)
    data = (BUNDLED / "demo-speed-up0_10.mcap").read_bytes()
    (folder / "crashed.mcap.part").write_bytes(data[: len(data) * 2 // 3])  # a killed flight
    served = start_studio(tmp_path)
    try:
        assert any("recovered crashed" in line for line in served.output)
        page = chromium.new_page()
        # no 3D view: software WebGL on a loaded machine starves the page, and a click
        # waits for the frame's pending navigation (test_browser covers the view)
        page.route(f"http://127.0.0.1:{served.viser_port}/**", lambda route: route.abort())
        page.goto(served.url)
        rows = page.locator("#rec-section tbody tr")
        rows.nth(2).wait_for()
        assert rows.count() == 3
        assert "recovered" in page.locator('tr[data-id="crashed"]').inner_text()

        page.locator(f'tr[data-id="{PILOT}"] select.rec-role').select_option("pilot")
        page.locator(f'tr[data-id="{GHOST}"] select.rec-role').select_option("ghost")
        page.click("#rec-replay-btn")
        page.locator("#rec-replay").wait_for(state="visible")
        status, flight = served.call("GET", "/api/flight")
        assert status == 200 and flight["state"] == "replaying"
        status, replay = served.call("GET", "/api/replay")
        assert [r["role"] for r in replay["recordings"]] == ["pilot", "ghost"]
        page.click("#rec-stop")
        page.locator("#rec-replay").wait_for(state="hidden")
        assert served.call("GET", "/api/flight")[1]["state"] == "idle"

        page.once("dialog", lambda dialog: dialog.accept())
        page.locator(f'tr[data-id="{GHOST}"] button[title=delete]').click()
        page.locator(f'tr[data-id="{GHOST}"]').wait_for(state="detached")
        assert not (folder / f"{GHOST}.mcap").exists()

        upload = tmp_path / "my flight.mcap"
        shutil.copy(BUNDLED / f"{GHOST}.mcap", upload)
        page.set_input_files("#rec-upload", str(upload))
        page.locator('tr[data-id="my_flight"]').wait_for()
        assert (folder / "my_flight.mcap").read_bytes() == upload.read_bytes()
        page.close()
    finally:
        served.stop()
