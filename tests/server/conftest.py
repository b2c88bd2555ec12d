"""Fixtures of the studio tests: free ports, the studio started as a user starts it, Chromium."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from tests.server.test_recording_util import fly

#: Debian's Chromium, driven by Playwright without a browser download
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


#: the base URL of TestClient: a loopback Host, as a browser on this machine sends
LOCAL = "http://127.0.0.1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def serving(app: Any) -> Iterator[int]:
    """``app`` under a real uvicorn in a thread on a free loopback port; yields the port."""
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        thread.join(0.02)
    try:
        yield sock.getsockname()[1]
    finally:
        server.should_exit = True
        thread.join(5)
        sock.close()


def port_is_free(port: int) -> bool:
    """Nobody listens on ``port`` and a server could bind it again (as uvicorn and viser
    do, with SO_REUSEADDR: connections closed by the old server may sit in TIME_WAIT)."""
    with socket.socket() as probe:
        if probe.connect_ex(("127.0.0.1", port)) == 0:
            return False
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


@dataclass
class Served:
    """A running ``airship-studio serve`` subprocess."""

    proc: subprocess.Popen[str]
    port: int
    viser_port: int
    url: str
    token: str | None = None
    output: list[str] = field(default_factory=list)
    #: reads the rest of the output into ``output``, so the server log never fills the pipe
    drain: threading.Thread | None = None

    def call(
        self, method: str, path: str, body: Any = None, token: str | None = None
    ) -> tuple[int, Any]:
        """The answer's status and JSON. The 60 s socket timeout is a wait for a loaded
        machine (a stop finalises the flight's recording before it answers), not a claim
        about latency, which is a bench row."""
        headers = {"Content-Type": "application/json"}
        if token or self.token:
            headers["Authorization"] = f"Bearer {token or self.token}"
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(
            f"http://127.0.0.1:{self.port}{path}", data=data, method=method, headers=headers
        )
        try:
            with urllib.request.urlopen(req, timeout=60) as res:
                return res.status, json.loads(res.read() or b"null")
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read() or b"null")

    def stop(self, timeout_s: float = 10.0) -> float:
        """SIGTERM; returns the seconds until the process exited."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout_s)
        took = time.monotonic() - t0
        if self.drain is not None:
            self.drain.join(timeout_s)
        return took


def start_studio(
    tmp_path: Path, *extra: str, host: str = "127.0.0.1", env: dict[str, str] | None = None
) -> Served:
    """Start the studio the way a user does and wait until it is ready to fly."""
    port, viser_port = free_port(), free_port()
    cmd = [
        sys.executable,
        "-m",
        "server.cli",
        "serve",
        "--host",
        host,
        "--port",
        str(port),
        "--viser-port",
        str(viser_port),
        "--recordings",
        str(tmp_path / "recordings"),
        "--calibration",
        str(tmp_path / "calibration.json"),
        *extra,
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, **(env or {})},
    )
    served = Served(proc, port, viser_port, url="")
    # a wait for the setup, not a claim about start-up time: on two cores shared with other
    # work (or the other xdist worker) the imports and the first compiled step took > 60 s,
    # and on a cold numba cache the warm-up compiles every kernel of the live flights
    deadline = time.monotonic() + 300
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError("studio exited:\n" + "".join(served.output))
        served.output.append(line)
        if "bearer token" in line:
            served.token = line.rsplit(" ", 1)[1].strip()
        if "open http" in line:
            served.url = line.split("open ", 1)[1].strip()
            break
    stdout = proc.stdout
    served.drain = threading.Thread(target=lambda: served.output.extend(stdout), daemon=True)
    served.drain.start()
    while time.monotonic() < deadline and proc.poll() is None:  # answering, then ready to fly
        try:
            status, flight = served.call("GET", "/api/flight")
            if status == 200 and flight["state"] != "warming_up":
                return served
        except OSError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError("studio did not get ready to fly:\n" + "".join(served.output))


def sticks_take_over(served: Served, pwm: dict[str, int], within_s: float = 10.0) -> Any:
    """Move the api input's sticks to ``pwm`` while another source flies (the controller,
    a learner, which hand over to a stick that moves) and return ``GET /api/flight`` once
    the api input flies, or after ``within_s`` (a wait, not a claim about latency)."""
    served.call("PUT", "/api/flight/sticks", {"pwm": pwm})
    deadline = time.monotonic() + within_s
    flight = served.call("GET", "/api/flight")[1]
    while time.monotonic() < deadline and flight["input"] != "api":
        time.sleep(0.1)
        flight = served.call("GET", "/api/flight")[1]
    return flight


#: Playwright's wait for a page's element, condition or navigation, ms, where a test
#: names none: a wait for a loaded machine (software WebGL, a cold numba cache, the other
#: xdist worker), not a claim about latency; Playwright's own default is 30 s
PAGE_WAIT_MS = 120_000


class Browser:
    """Chromium whose new pages wait ``PAGE_WAIT_MS`` by default (all else is Chromium's)."""

    def __init__(self, browser: Any) -> None:
        self._browser = browser

    def new_page(self, **kwargs: Any) -> Any:
        pg = self._browser.new_page(**kwargs)
        pg.set_default_timeout(PAGE_WAIT_MS)
        pg.set_default_navigation_timeout(PAGE_WAIT_MS)
        return pg

    def __getattr__(self, name: str) -> Any:
        return getattr(self._browser, name)


@pytest.fixture(scope="module")
def chromium() -> Iterator[Any]:
    # the browser tests are part of the suite: a missing browser fails them, never skips them
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make install` apt-installs it")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield Browser(browser)
        browser.close()


@pytest.fixture(scope="session")
def good_recording(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The bytes of a good recording: 2 s of sim time flown headless (``fly``)."""
    folder = tmp_path_factory.mktemp("good")
    fly(folder, "good", seconds=2.0)
    return (folder / "good.mcap").read_bytes()


def wait_until(check: Callable[[], Any], within_s: float = 120.0, every_s: float = 0.3) -> Any:
    """``check()`` once it is truthy, else its last value after ``within_s`` (a wait for a
    loaded machine, not a claim about latency): the caller asserts on what it returns, so a
    failure shows what was seen last."""
    deadline = time.monotonic() + within_s
    while True:
        got = check()
        if got or time.monotonic() > deadline:
            return got
        time.sleep(every_s)


def dashboard_page(chromium: Any, served: Served, ready: str) -> Any:
    """A 1280 x 900 page of ``served``'s dashboard, once ``ready`` (a selector) is on it,
    without viser's 3D view: its requests are aborted, since software WebGL on a loaded
    machine starves the page's animation frames, which Playwright's clicks wait for."""
    pg = chromium.new_page(viewport={"width": 1280, "height": 900})
    pg.route(viser_url(served), lambda route: route.abort())
    pg.goto(served.url)
    pg.locator(ready).wait_for()
    return pg


def viser_url(served: Served) -> str:
    """What a page asks of ``served``'s 3D view (viser's own port)."""
    return f"http://127.0.0.1:{served.viser_port}/**"
