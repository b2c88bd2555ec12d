"""Headless Chromium on the dashboard of `airship-studio serve` (started as a user starts it):
the 3D view renders the airship and the box, a viser slider flies the airship, the physics
keeps real time under load, and SIGTERM stops everything with the browser connected."""

from __future__ import annotations

import io
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from matplotlib import image as mpimg

from tests.server.conftest import Served, port_is_free, start_studio, wait_until


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    s = start_studio(tmp_path_factory.mktemp("browser"))
    yield s
    if s.proc.poll() is None:
        s.proc.kill()
        s.proc.wait(10)


@pytest.fixture(scope="module")
def page(chromium: Any, served: Served) -> Iterator[Any]:
    pg = chromium.new_page(viewport={"width": 1280, "height": 800})
    pg.goto(served.url)
    pg.frame_locator("#viser").locator("canvas").first.wait_for(timeout=30_000)
    yield pg
    pg.close()


def view_pixels(page: Any) -> np.ndarray:
    """RGB pixels (0-255) of the embedded viser view. The screenshot may wait 120 s (a
    wait, not a latency claim): software WebGL on a loaded machine starves the page, and
    locating the view used 29.5 s of Playwright's default 30 s in a CI rehearsal."""
    png = page.locator("#viser").screenshot(timeout=120_000)
    return (mpimg.imread(io.BytesIO(png), format="png")[..., :3] * 255).astype(int)


def coloured(px: np.ndarray, kind: str) -> int:
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    if kind == "box":  # the translucent green box (40, 200, 90) and its edges
        return int(np.count_nonzero((g > r + 25) & (g > b + 15)))
    # the orange ducts and thrusters (240, 128, 40) of the airship
    return int(np.count_nonzero((r > 150) & (r > g + 50) & (g > b + 30)))


def flight(served: Served) -> dict[str, Any]:
    return served.call("GET", "/api/flight")[1]  # type: ignore[no-any-return]


def test_dashboard_shows_airship_and_box_and_a_slider_flies(page: Any, served: Served) -> None:
    frame = page.frame_locator("#viser")
    assert page.locator("#task option").count() == 25 + 1  # the catalogue, a typed spec
    page.select_option("#task", "waypoint-x+7.0")
    page.check("input[value=sliders]")
    page.click("#start")
    page.wait_for_function("document.querySelector('#hud-state').textContent === 'FLYING'")
    # the scene updater moves the nodes, then the renderer catches up (software WebGL on a
    # loaded machine: seconds): the view is shot again until both are drawn
    counts: dict[str, int] = {}

    def drawn() -> bool:
        px = view_pixels(page)
        counts.update(box=coloured(px, "box"), airship=coloured(px, "airship"))
        return counts["box"] > 500 and counts["airship"] > 20

    wait_until(drawn, within_s=180.0, every_s=1.0)
    assert counts["box"] > 500, f"the target box is not rendered: {counts}"
    assert counts["airship"] > 20, f"the airship (its orange ducts) is not rendered: {counts}"

    x0 = flight(served)["sim"]["x"]
    slider = frame.locator(".mantine-Slider-root").first  # "main (throttle)"
    box = slider.bounding_box()
    assert box is not None
    slider.click(position={"x": box["width"] * 0.9, "y": box["height"] / 2})  # ~1900 us

    def forward() -> Any:
        status = flight(served)
        return status if status["sim"]["x"] > x0 + 0.3 else None

    status = wait_until(forward, 60.0, 0.1) or flight(served)
    pwm = status["pilot_input"]["pwm"]
    assert status["input"] == "sliders" and 1800 <= pwm[0] <= 2000 and pwm[1:] == [1500, 1500]
    assert status["sim"]["u"] > 0.05 and status["sim"]["x"] > x0 + 0.3  # it flies forward
    assert page.locator("#hud-u").text_content() not in ("—", "+0.00")


FAKE_GAMEPAD = """
navigator.getGamepads = () => [{id: "Fake RC transmitter (USB joystick)", index: 0,
  connected: true, buttons: [], axes: [0.5, -0.8, 0.0, -0.2]}];
"""


def test_gamepad_flies_through_the_api_input(chromium: Any, served: Served) -> None:
    """Gamepad API (faked in the page): mode-2 axes -> sticks -> PUT /api/flight/sticks."""
    assert served.call("POST", "/api/flight/stop")[0] == 200
    pg = chromium.new_page()
    pg.add_init_script(FAKE_GAMEPAD)
    # this page needs no 3D view (the first page still has it open): skip loading it
    pg.route(f"http://127.0.0.1:{served.viser_port}/**", lambda route: route.abort())
    try:
        pg.goto(served.url)
        pg.wait_for_function("document.querySelectorAll('#task option').length > 0")
        pg.check("input[value=gamepad]")
        assert pg.locator("#gamepad-section").is_visible()
        pg.click("#start")

        def flown() -> Any:
            status = flight(served)
            ok = status["pilot_input"] and status["pilot_input"]["pwm"] == [1800, 1600, 1750]
            return status if ok else None

        status = wait_until(flown, 60.0, 0.1) or flight(served)
        # spring throttle: 1000 + 1000 * 0.8; tilt 1500 - 500 * (-0.2); tail 1500 + 500 * 0.5
        assert status["input"] == "api" and status["pilot_input"]["pwm"] == [1800, 1600, 1750]
        assert "Fake RC transmitter" in pg.locator("#gamepad-name").text_content()
    finally:
        pg.close()


#: how long the page's animation frames saw W held, ms: the page moves the throttle once
#: a frame, by RATE_US times the time since the frame before, while W is down (app.js
#: ``readKeyboard``), so a loaded machine's rare frames (not the key's wall-clock hold)
#: set the throttle; this frame loop runs in the same frames, after the page's.
#: ``wReleased()``: a frame has run since W went up (the page's sticks are final)
W_HELD_MS = """() => {
  let down = false, t = performance.now(), held = 0, released = false;
  addEventListener("keydown", (e) => { if (e.key === "w") down = true; });
  addEventListener("keyup", (e) => { if (e.key === "w") down = false; });
  const frame = () => {
    const now = performance.now();
    if (down) held += now - t;
    else if (held > 0) released = true;
    t = now;
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
  window.wHeldMs = () => held;
  window.wReleased = () => released;
}"""


def applied(served: Served, ok: Callable[[list[int]], bool], within_s: float = 30.0) -> list[int]:
    """The sticks the studio applies (``pilot_input.pwm``) once ``ok`` holds for them (or
    after ``within_s``, a wait, not a claim); the page's PUTs take their time on a loaded
    machine (latency is a bench row, not a test)."""
    deadline = time.monotonic() + within_s
    while True:
        pwm = flight(served)["pilot_input"]["pwm"]
        if ok(pwm) or time.monotonic() > deadline:
            return pwm
        time.sleep(0.05)


def test_keyboard_flies_through_the_api_input(chromium: Any, served: Served) -> None:
    """W holds the throttle up at 500 µs/s (it stays), ← is full left rudder while held."""
    assert served.call("POST", "/api/flight/stop")[0] == 200
    pg = chromium.new_page()
    pg.route(f"http://127.0.0.1:{served.viser_port}/**", lambda route: route.abort())
    try:
        pg.goto(served.url)
        pg.wait_for_function("document.querySelectorAll('#task option').length > 0")
        pg.check("input[value=keyboard]")
        assert pg.locator("#keyboard-help").is_visible()
        pg.click("#start")
        pg.wait_for_function("document.querySelector('#hud-state').textContent === 'FLYING'")
        pg.click("#panel h1")  # focus this page (not the 3D view's iframe, not a text field)
        pg.evaluate(W_HELD_MS)
        pg.keyboard.down("w")
        pg.keyboard.down("ArrowLeft")
        time.sleep(1.0)
        pg.keyboard.up("w")
        pg.wait_for_function("window.wReleased()")
        # the page's own sticks once W is up: the studio must come to apply exactly these
        shown = int(pg.locator("#gp-main-v").text_content())
        held = applied(served, lambda pwm: pwm[0] == shown)
        assert held[0] == shown, (held, shown)
        pg.keyboard.up("ArrowLeft")
        released = applied(served, lambda pwm: pwm[2] == 1500)
        assert served.call("GET", "/api/flight")[1]["input"] == "api"
        # W moves the throttle at 500 µs/s for as long as the page's frames saw it held
        # (W_HELD_MS; ± the page's own frame callback's time, before this one's)
        expected = 1000 + 500 * pg.evaluate("window.wHeldMs()") / 1000
        assert held[0] > 1000 and abs(held[0] - expected) <= 100, (held, expected)
        assert held[2] == 1000  # rudder full left while ← is held
        assert released[0] == held[0]  # the throttle stays where W left it
        assert released[1] == 1500
    finally:
        pg.close()


def test_physics_keeps_real_time_with_browser_and_hard_polling(page: Any, served: Served) -> None:
    """sim time / wall time within 2 % over 12 s while 4 threads poll the API flat out.
    The client's ratio also counts a stall of the loop just before the first sample, which
    the loop then catches up (the CI of 2cd1ef3 read 1.0235 over 6 s, server clock 1.0000,
    no step skipped: a 0.14 s stall while the suite ran beside it); 12 s halves its share."""
    assert flight(served)["state"] == "flying"
    stop = threading.Event()
    calls = [0]

    def hammer() -> None:
        while not stop.is_set():
            flight(served)
            calls[0] += 1

    def sample() -> tuple[float, dict[str, Any], float]:
        """(wall time at the middle of the request, status, the request's round trip),
        taken while nobody else polls: the quickest of five requests, as NTP takes the
        quickest exchange, whose midpoint is the closest to when the server read its
        snapshot (a loaded machine delays one request now and then by tenths of a second,
        which over the window would read as a percent)."""
        best: tuple[float, dict[str, Any], float] | None = None
        for _ in range(5):
            before = time.monotonic()
            status = flight(served)
            after = time.monotonic()
            if best is None or after - before < best[2]:
                best = ((before + after) / 2, status, after - before)
        assert best is not None
        return best

    threads = [threading.Thread(target=hammer, daemon=True) for _ in range(4)]
    w0, f0, rtt0 = sample()
    for t in threads:
        t.start()
    try:
        time.sleep(12.0)
    finally:
        stop.set()
        for t in threads:
            t.join(5)
    w1, f1, rtt1 = sample()
    ratio = (f1["sim"]["t"] - f0["sim"]["t"]) / (w1 - w0)
    # the same from the server's own clock: when each snapshot was published
    server_ratio = (f1["sim"]["t"] - f0["sim"]["t"]) / (f1["flight_wall_s"] - f0["flight_wall_s"])
    print(
        f"sim/wall = {ratio:.4f} (server clock {server_ratio:.4f}) with {calls[0]} polls; "
        f"skipped steps {f1['skipped_steps'] - f0['skipped_steps']} (since the studio started "
        f"{f1['skipped_steps']}); sample round trips {rtt0:.3f}, {rtt1:.3f} s"
    )
    assert calls[0] > 100  # the API was really being hammered
    assert abs(ratio - 1.0) < 0.02, f"sim/wall = {ratio:.4f} (round trips {rtt0:.3f}, {rtt1:.3f} s)"
    assert abs(server_ratio - 1.0) < 0.02, f"sim/wall (server clock) = {server_ratio:.4f}"
    # none skipped in these 12 s (the count is the studio's since it started: the flights of
    # the tests before, on a loaded machine, may have dropped steps of their own)
    skipped = (f0["skipped_steps"], f1["skipped_steps"])
    assert skipped[1] - skipped[0] == 0, f"skipped steps before, after: {skipped}"


def test_sigterm_stops_within_3_s_with_browser_and_event_stream(page: Any, served: Served) -> None:
    # an event stream: a training job on the first flight's recording, followed by SSE
    code, listing = served.call("GET", "/api/recordings")
    assert code == 200 and listing, listing
    code, job = served.call("POST", "/api/training", {"recordings": [listing[0]["id"]]})
    assert code == 202, job
    stream = socket.create_connection(("127.0.0.1", served.port))
    stream.sendall(
        f"GET /api/jobs/{job['job_id']}/events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode()
    )
    head = stream.recv(4096)
    assert b"200" in head.split(b"\r\n", 1)[0] and b"text/event-stream" in head
    # a slow client that never finishes its request, plus the browser's open websocket
    slow = socket.create_connection(("127.0.0.1", served.port))
    slow.sendall(b"GET /api/flight HTTP/1.1\r\nHost: 127.0.0.1\r\n")
    assert flight(served)["state"] == "flying"
    took = served.stop(timeout_s=10)
    slow.close()
    stream.close()
    assert served.proc.returncode == 0
    assert took < 3.0, f"took {took:.2f} s"
    assert port_is_free(served.port) and port_is_free(served.viser_port)
