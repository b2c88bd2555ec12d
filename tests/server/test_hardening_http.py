"""The studio's HTTP edge against a real ``airship-studio serve``, request by raw request:
DNS rebinding (foreign Host), cross-site state changes (Origin, simple content types),
the websockets' Origin, NaN/Infinity in JSON, non-ASCII tokens, methods and the docs."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import viser
import websockets.exceptions
import websockets.sync.client

from server.api.app import create_app
from server.settings import Settings
from tests.server.conftest import Served, serving, start_studio


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    s = start_studio(tmp_path_factory.mktemp("hardening"))
    yield s
    s.stop()


def raw(
    port: int, head: str, body: bytes = b"", host: str | None = None
) -> tuple[int, dict[str, str], Any]:
    """Send ``head`` (request line and headers, no Host unless ``host``) and ``body`` as
    given; (status, headers, JSON body or text)."""
    lines = [head.rstrip("\r\n")]
    lines.append(f"Host: {host if host is not None else f'127.0.0.1:{port}'}")
    lines += [f"Content-Length: {len(body)}", "Connection: close", "", ""]
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall("\r\n".join(lines).encode("latin-1") + body)
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    top, _, payload = data.partition(b"\r\n\r\n")
    status_line, *header_lines = top.decode("latin-1").split("\r\n")
    headers = {k.lower(): v.strip() for k, v in (h.split(":", 1) for h in header_lines)}
    try:
        parsed: Any = json.loads(payload)
    except ValueError:
        parsed = payload.decode("utf-8", "replace")
    return int(status_line.split()[1]), headers, parsed


def state(served: Served) -> str:
    return served.call("GET", "/api/flight")[1]["state"]  # type: ignore[no-any-return]


# -- DNS rebinding ---------------------------------------------------------
@pytest.mark.parametrize("path", ["/api/flight", "/api/health", "/", "/api/recordings"])
def test_foreign_host_is_refused(served: Served, path: str) -> None:
    status, _, body = raw(served.port, f"GET {path} HTTP/1.1", host="attacker.example")
    assert status == 400 and "attacker.example" in body["detail"]
    rebound = f"attacker.example:{served.port}"
    assert raw(served.port, f"GET {path} HTTP/1.1", host=rebound)[0] == 400


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "[::1]", "LOCALHOST:1234"])
def test_loopback_hosts_are_served(served: Served, host: str) -> None:
    assert raw(served.port, "GET /api/health HTTP/1.1", host=host)[0] == 200


def test_allowed_host_is_configurable() -> None:
    assert not Settings().host_allowed("studio.lan")
    assert Settings(allowed_hosts=("Studio.LAN",)).host_allowed("studio.lan")
    assert Settings(allowed_hosts=("*",)).host_allowed("anything.example")
    assert Settings(host="0.0.0.0").host_allowed("192.168.1.20")  # the token guards it
    assert not Settings(host="0.0.0.0", allowed_hosts=("studio.lan",)).host_allowed("x.example")
    assert Settings(host="192.168.1.20").host_allowed("192.168.1.20")
    with pytest.raises(ValueError, match="bare host name"):
        Settings(allowed_hosts=("http://studio.lan",))


# -- cross-site state changes ---------------------------------------------
def test_cross_site_text_plain_stop_is_refused_and_the_flight_goes_on(served: Served) -> None:
    code, _ = served.call("POST", "/api/flight/start", {"task": "waypoint-x+7.0", "input": "api"})
    assert code == 201
    try:
        status, _, body = raw(
            served.port,
            "POST /api/flight/stop HTTP/1.1\r\n"
            "Origin: http://attacker.example\r\nContent-Type: text/plain",
        )
        assert status == 403 and "attacker.example" in body["detail"]
        status, _, body = raw(
            served.port, "POST /api/flight/stop HTTP/1.1\r\nContent-Type: text/plain", b"{}"
        )  # no Origin: still a simple form
        assert status == 415 and "application/json" in body["detail"]
        status, _, _ = raw(
            served.port, "POST /api/flight/stop HTTP/1.1\r\nSec-Fetch-Site: cross-site"
        )
        assert status == 403
        assert state(served) == "flying"
        status, _, _ = raw(
            served.port, f"POST /api/flight/stop HTTP/1.1\r\nOrigin: http://127.0.0.1:{served.port}"
        )  # the dashboard itself
        assert status == 200 and state(served) == "idle"
    finally:
        served.call("POST", "/api/flight/stop")


@pytest.mark.parametrize(
    "extra",
    [
        "Origin: http://attacker.example\r\nContent-Type: application/octet-stream",
        "Content-Type: text/plain",
        "Content-Type: multipart/form-data; boundary=x",
    ],
)
def test_cross_site_upload_is_refused_and_nothing_is_stored(served: Served, extra: str) -> None:
    before = served.call("GET", "/api/recordings")[1]
    status, _, _ = raw(
        served.port,
        f"POST /api/recordings?id=planted HTTP/1.1\r\n{extra}",
        b"\x89MCAP0\r\n" + b"x" * 100,
    )
    assert status in (403, 415)
    assert served.call("GET", "/api/recordings")[1] == before
    assert served.call("GET", "/api/recordings/planted")[0] == 404


def view_socket(url: str, origin: str) -> Any:
    """A websocket as viser's client opens it (its subprotocol), from page ``origin``."""
    return websockets.sync.client.connect(
        url, origin=origin, open_timeout=10, subprotocols=[f"viser-v{viser.__version__}"]
    )


def test_relay_websocket_refuses_a_foreign_origin(served: Served) -> None:
    url = f"ws://127.0.0.1:{served.port}/viser/ws"
    with pytest.raises(websockets.exceptions.InvalidStatus) as info:
        view_socket(url, "http://attacker.example")
    assert info.value.response.status_code == 403
    with view_socket(url, f"http://127.0.0.1:{served.port}") as ws:
        assert ws.recv(timeout=10)  # viser's scene comes through


def test_viser_port_closes_a_foreign_origin_and_serves_the_view(served: Served) -> None:
    url = f"ws://127.0.0.1:{served.viser_port}/"
    with view_socket(url, "http://attacker.example") as ws:
        with pytest.raises(websockets.exceptions.ConnectionClosed) as info:
            while True:
                ws.recv(timeout=10)
    assert info.value.rcvd is not None and info.value.rcvd.code == 1008
    with view_socket(url, f"http://127.0.0.1:{served.viser_port}") as ws:
        assert ws.recv(timeout=10)
        ws.ping().wait(10)  # still open after the scene arrived


# -- NaN / Infinity ---------------------------------------------------------
NAN_CASES = [
    ("PUT", "/api/flight/sticks", b'{"pwm": {"main": NaN, "tilt": 1500, "tail": 1500}}'),
    ("PUT", "/api/replay", b'{"t_s": NaN}'),
    ("POST", "/api/flight/start", b'{"task": NaN}'),
    ("POST", "/api/flight/start", b'{"task": {"kind": "waypoint", "x": Infinity}}'),
    ("POST", "/api/missions", b'{"learner": NaN, "task": "mission-3d"}'),
    ("PUT", "/api/flight/serial", b'{"port": "/dev/null", "baud": NaN}'),
    ("PUT", "/api/flight/calibration", b'{"main": {"min_us": -Infinity}}'),
    ("POST", "/api/training", b'{"params": {"decision_period_s": 1e999}}'),
]


@pytest.mark.parametrize("method,path,body", NAN_CASES)
def test_non_finite_json_gets_a_serialisable_422(
    served: Served, method: str, path: str, body: bytes
) -> None:
    status, headers, detail = raw(
        served.port, f"{method} {path} HTTP/1.1\r\nContent-Type: application/json", body
    )
    assert status == 422 and headers["content-type"] == "application/json"
    assert "non-finite number" in detail["detail"]
    assert state(served) == "idle" and served.call("GET", "/api/jobs")[1] == []


def test_a_422_echoing_a_nan_query_value_serialises() -> None:
    """pydantic parses ``nan`` from a query string too; the 422 prints it as text."""
    from fastapi import FastAPI
    from fastapi.testclient import TestClient

    from server.api.app import validation_error

    app = FastAPI()
    app.add_exception_handler(
        __import__("fastapi").exceptions.RequestValidationError, validation_error
    )

    @app.get("/x")
    def x(v: float, n: int) -> float:
        return v

    r = TestClient(app).get("/x?v=nan&n=nan")
    assert r.status_code == 422 and r.json()["detail"][0]["input"] == "nan"


# -- tokens, methods, docs --------------------------------------------------
@pytest.fixture(scope="module")
def remote_app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[int]:
    """The API as it runs off localhost (token required), on a loopback socket."""
    folder: Path = tmp_path_factory.mktemp("remote")
    settings = Settings(host="0.0.0.0", token="s3cret-token", recordings_dir=folder)
    with serving(create_app(settings)) as port:
        yield port


@pytest.mark.parametrize(
    "head",
    [
        "GET /api/flight HTTP/1.1\r\nAuthorization: Bearer s3cr\xe9t-token",
        "GET /api/flight?token=s3cr%C3%A9t HTTP/1.1",
        "GET /viser/ HTTP/1.1\r\nAuthorization: Bearer \xff\xfe",
        "GET /viser/?token=%C3%A9%C3%A9%C3%A9%C3%A9%C3%A9 HTTP/1.1",
    ],
)
def test_non_ascii_token_gets_401(remote_app: int, head: str) -> None:
    status, headers, _ = raw(remote_app, head)
    assert status == 401 and headers["www-authenticate"] == "Bearer"


def test_non_ascii_token_on_the_view_websocket_is_refused(remote_app: int) -> None:
    with pytest.raises(websockets.exceptions.InvalidStatus) as info:
        websockets.sync.client.connect(
            f"ws://127.0.0.1:{remote_app}/viser/ws?token=%C3%A9%C3%A9%C3%A9%C3%A9", open_timeout=10
        )
    assert info.value.response.status_code == 403  # closed before the handshake, no 500


def test_docs_need_the_token_off_localhost(remote_app: int) -> None:
    for path in ("/docs", "/redoc", "/openapi.json"):
        assert raw(remote_app, f"GET {path} HTTP/1.1")[0] == 401
    assert raw(remote_app, "GET /openapi.json?token=s3cret-token HTTP/1.1")[0] == 200
    for page_path in ("/docs", "/redoc"):
        status, _, page = raw(remote_app, f"GET {page_path}?token=s3cret-token HTTP/1.1")
        assert status == 200 and "/openapi.json?token=s3cret-token" in page
        assert "/static-offline-docs/" in page  # the offline assets, off localhost too
    # the pages' scripts are code like the dashboard's, loaded without the token
    assert raw(remote_app, "GET /static-offline-docs/swagger-ui-bundle.js HTTP/1.1")[0] == 200
    assert raw(remote_app, "GET / HTTP/1.1")[0] == 200  # the dashboard's code: open
    assert raw(remote_app, "GET /api/health HTTP/1.1")[0] == 200


def test_wrong_method_gets_405_with_allow_and_unknown_api_path_404(served: Served) -> None:
    status, headers, _ = raw(served.port, "POST /api/flight HTTP/1.1")
    assert status == 405 and headers["allow"] == "GET"
    status, headers, _ = raw(served.port, "DELETE /api/tasks HTTP/1.1")
    assert status == 405 and headers["allow"] == "GET"
    status, _, body = raw(served.port, "GET /api/no-such-thing HTTP/1.1")
    assert status == 404 and body == {"detail": "Not Found"}
    assert raw(served.port, "GET /app.js HTTP/1.1")[0] == 200


def test_openapi_names_every_response_the_upload_and_the_id_rule(served: Served) -> None:
    status, doc = served.call("GET", "/openapi.json")
    assert status == 200
    paths = doc["paths"]
    upload = paths["/api/recordings"]["post"]
    assert set(upload["responses"]) >= {"201", "400", "401", "403", "409", "413", "415", "422"}
    assert upload["requestBody"]["content"]["application/octet-stream"]["schema"] == {
        "type": "string",
        "format": "binary",
    }
    one = paths["/api/recordings/{recording_id}"]
    assert {p["schema"].get("pattern") for p in one["get"]["parameters"]} == {
        "^[A-Za-z0-9_-]{1,64}$"
    }
    assert set(one["delete"]["responses"]) >= {"204", "400", "401", "404"}
    assert set(paths["/api/flight/stop"]["post"]["responses"]) >= {"200", "409", "403", "415"}
    error = doc["components"]["schemas"]["ErrorOut"]["properties"]["detail"]
    assert {t.get("type") for t in error["anyOf"]} == {"string", "array"}
    for path, operations in paths.items():
        for method, op in operations.items():
            assert "400" in op["responses"], (method, path)  # the Host guard
            for code, response in op["responses"].items():
                if int(code) >= 400:
                    ref = response["content"]["application/json"]["schema"]["$ref"]
                    assert ref.endswith("/ErrorOut"), (method, path, code)
    assert paths["/api/jobs/{job_id}"]["get"]["responses"]["200"]["content"]["application/json"][
        "schema"
    ]["$ref"].endswith("/JobOut")
