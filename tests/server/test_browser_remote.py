"""The studio bound beyond localhost: the token guards the API and the 3D view, viser itself
stays on 127.0.0.1 and reaches the browser only through the token-checked proxy."""

from __future__ import annotations

import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.server.conftest import Served, start_studio, wait_until
from tests.server.test_browser import coloured, view_pixels

TOKEN = "remote-pilot-token-123"


@pytest.fixture(scope="module")
def remote(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    s = start_studio(tmp_path_factory.mktemp("remote"), "--token", TOKEN, host="0.0.0.0")
    yield s
    if s.proc.poll() is None:
        s.proc.kill()
        s.proc.wait(10)


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp) of sockets listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].rsplit(":", 1)
            if int(hex_port, 16) == port and fields[3] == "0A":  # 0A = LISTEN
                found.add(address)
    return found


def test_viser_listens_on_loopback_only(remote: Served) -> None:
    assert listening_addresses(remote.viser_port) == {"0100007F"}  # 127.0.0.1
    assert "00000000" in listening_addresses(remote.port)  # the HTTP server: 0.0.0.0


def test_token_printed_and_required(remote: Served) -> None:
    assert remote.token == TOKEN and remote.url.endswith(f"?token={TOKEN}")
    anonymous = Served(remote.proc, remote.port, remote.viser_port, url="")  # no token
    assert anonymous.call("GET", "/api/health")[0] == 200
    assert anonymous.call("GET", "/api/flight")[0] == 401
    assert anonymous.call("POST", "/api/flight/start", {"task": "waypoint-x+7.0"})[0] == 401
    assert remote.call("GET", "/api/flight")[1]["state"] == "idle"  # nothing started
    for path in ("/viser/", f"/viser/?token=wrong-{TOKEN}"):
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(f"http://127.0.0.1:{remote.port}{path}", timeout=10)
        assert info.value.code == 401
    with urllib.request.urlopen(
        f"http://127.0.0.1:{remote.port}/viser/?token={TOKEN}", timeout=10
    ) as res:
        assert res.status == 200 and b"<html" in res.read(2000).lower()


def test_websocket_refused_without_token(remote: Served) -> None:
    import websockets.exceptions
    import websockets.sync.client

    url = f"ws://127.0.0.1:{remote.port}/viser/ws"
    with pytest.raises(websockets.exceptions.WebSocketException):
        with websockets.sync.client.connect(url, open_timeout=10) as ws:
            ws.recv(timeout=5)  # closed at once with 1008 "token required"


def test_remote_browser_sees_the_view_through_the_proxy(chromium: Any, remote: Served) -> None:
    page = chromium.new_page(viewport={"width": 1280, "height": 800})
    sockets: list[str] = []
    page.on("websocket", lambda ws: sockets.append(ws.url))
    try:
        page.goto(remote.url.replace("0.0.0.0", "127.0.0.1"))
        page.frame_locator("#viser").locator("canvas").first.wait_for()
        page.wait_for_function("document.querySelector('#hud-state').textContent === 'IDLE'")
        proxied = f"ws://127.0.0.1:{remote.port}/viser/ws"
        wait_until(lambda: any(u.startswith(proxied) for u in sockets))
        assert any(u.startswith(proxied) for u in sockets), sockets
        assert not any(f":{remote.viser_port}" in u for u in sockets), sockets  # never viser
        # the scene arrived through the proxy: the view is shot again until the box is
        # drawn (software WebGL on a loaded machine draws it seconds after the socket opens)
        box = [0]

        def drawn() -> bool:
            box[0] = coloured(view_pixels(page), "box")
            return box[0] > 500

        wait_until(drawn, within_s=180.0, every_s=1.0)
        assert box[0] > 500, f"{box[0]} box pixels"
    finally:
        page.close()
