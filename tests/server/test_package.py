"""The package as a user gets it: the wheel, a fresh venv, `airship-studio serve` from any
folder (dashboard, bundled demos, offline /docs); where recordings go; the server log."""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import time
import urllib.request
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server import __version__
from server.api.app import create_app
from server.learning.jobs import JobRunner
from server.settings import (
    Settings,
    bundled_recordings_dir,
    default_recordings_dir,
    prepare_recordings_dir,
    static_dir,
    user_recordings_dir,
)
from tests.server.conftest import CHROMIUM, CHROMIUM_ARGS, LOCAL, free_port
from tests.server.test_jobs import failing_job, steps_job

ROOT = Path(__file__).resolve().parents[2]
#: the fixed top-level layout that goes into the wheel (DESIGN.md §1)
SOURCES = ("pyproject.toml", "README.md", "sim", "learner", "server", "static")
DEMOS = sorted(p.name for p in (ROOT / "recordings").glob("demo-*.mcap"))


# ---- paths, from the checkout -------------------------------------------------------------


def test_checkout_finds_the_top_level_static_and_recordings() -> None:
    assert static_dir() == ROOT / "static" and (static_dir() / "index.html").is_file()
    assert bundled_recordings_dir() == ROOT / "recordings" and len(DEMOS) == 24


def test_recordings_go_to_dot_recordings_if_there_else_the_user_data_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    assert default_recordings_dir() == tmp_path / "data" / "airship-studio" / "recordings"
    assert Settings().recordings_dir == user_recordings_dir()
    monkeypatch.delenv("XDG_DATA_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_recordings_dir() == tmp_path / "home/.local/share/airship-studio/recordings"
    (tmp_path / "recordings").mkdir()
    assert default_recordings_dir() == Path("recordings")


@pytest.mark.parametrize("argv", [
    ["train"], ["mission", "L", "waypoint-x+7.0"], ["practice", "L", "waypoint-x+7.0"],
    ["sweep", "spec.toml"],
])  # fmt: skip
def test_every_folder_taking_command_defaults_to_the_studios_folder(
    argv: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Run from any folder (no ./recordings), each command finds what the studio saved."""
    from server.cli.cli import build_parser

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    args = build_parser(argv).parse_args(argv)
    assert args.recordings_dir == tmp_path / "data" / "airship-studio" / "recordings"
    assert getattr(args, "learners_dir", None) is None  # then <recordings-dir>/learners


def test_a_fresh_default_folder_gets_the_demos_once(tmp_path: Path) -> None:
    folder = tmp_path / "a" / "recordings"
    copied = prepare_recordings_dir(folder, with_demos=True)
    assert sorted(f"{c}.mcap" for c in copied) == DEMOS
    assert sorted(p.name for p in folder.iterdir()) == DEMOS
    (folder / DEMOS[0]).unlink()  # the user deleted one: it stays deleted
    assert prepare_recordings_dir(folder, with_demos=True) == []
    assert len(list(folder.iterdir())) == 23
    named = tmp_path / "mine"  # a folder the user named gets no copies
    assert prepare_recordings_dir(named, with_demos=False) == [] and named.is_dir()
    assert list(named.iterdir()) == []


# ---- the server log -------------------------------------------------------------------------


def test_request_lines_method_path_status_time(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    app = create_app(Settings(recordings_dir=tmp_path))
    with (
        caplog.at_level(logging.DEBUG, logger="airship_studio"),
        TestClient(app, base_url=LOCAL) as client,
    ):
        assert client.get("/api/health?token=secret-token").status_code == 200
        assert client.delete("/api/recordings/nope").status_code == 404
    lines = [(r.levelno, r.getMessage()) for r in caplog.records if r.name == "airship_studio.http"]
    assert len(lines) == 2
    (ok_level, ok), (bad_level, bad) = lines
    # a successful GET at DEBUG (the dashboard polls), anything else at INFO; no query string
    assert ok_level == logging.DEBUG and ok.startswith("GET /api/health 200 ")
    assert bad_level == logging.INFO and bad.startswith("DELETE /api/recordings/nope 404 ")
    assert ok.endswith(" ms") and float(ok.split()[3]) >= 0.0 and "secret" not in ok


def test_job_lines_queued_started_every_10_percent_and_the_end(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    runner = JobRunner(tmp_path / "jobs")
    runner.start()
    try:
        with caplog.at_level(logging.INFO, logger="airship_studio.jobs"):
            ok = runner.submit("demo", steps_job, {"values": [0.05, 0.15, 0.18, 0.55]})
            assert runner.wait(ok.id, timeout_s=60).status == "succeeded"
            bad = runner.submit("demo", failing_job, {"why": "no pilot input"})
            assert runner.wait(bad.id, timeout_s=60).status == "failed"
    finally:
        runner.shutdown()
    lines = [r.getMessage() for r in caplog.records if r.name == "airship_studio.jobs"]
    mine = [m.split(" ", 2)[2] for m in lines if m.startswith(f"job {ok.id} ")]
    assert mine[:2] == ["queued", "started"]
    # 0.05 crosses no 10 % step, 0.15 crosses 10 %, 0.18 none, 0.55 crosses 50 %
    assert mine[2:4] == ["10 % step 1", "50 % step 3"]
    assert mine[4].startswith("finished in ") and len(mine) == 5
    assert f"job {bad.id} failed: ValueError: no pilot input" in lines


# ---- the wheel in a fresh venv, served from an empty folder --------------------------------


def _get(port: int, path: str) -> tuple[int, bytes, str]:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as res:
        return res.status, res.read(), res.headers.get("content-type", "")


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Build the wheel from a copy of the layout with the test environment's build backend
    (the test extra's setuptools and wheel: no isolated build environment to download and
    install), install it into a new venv (the test environment's packages visible, so
    nothing is downloaded), and serve it from an empty folder with HOME in a temporary
    folder."""
    base = tmp_path_factory.mktemp("package")
    src = base / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", "*.pyc")
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    (src / "recordings").mkdir()
    for demo in DEMOS:
        shutil.copy2(ROOT / "recordings" / demo, src / "recordings" / demo)
    # no PYTHONPATH: pip must see the environment as a user has it, not this checkout
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "XDG_DATA_HOME")}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(base / "dist"), str(src)],
                   check=True, timeout=600, env=env)  # fmt: skip
    wheel = next((base / "dist").glob("airship_studio-*.whl"))
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True, timeout=300)  # fmt: skip
    # --no-index: every dependency must already be met by what the wheel declares
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-index",
                    str(wheel)], check=True, timeout=600, env=env)  # fmt: skip
    empty, home = base / "empty", base / "home"
    empty.mkdir()
    home.mkdir()
    env["HOME"] = str(home)
    where = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import server, sim, learner; print(server.__file__)"],
        cwd=empty,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    port, viser_port = free_port(), free_port()
    log = base / "serve.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [str(venv / "bin" / "airship-studio"), "serve", "--port", str(port),
             "--viser-port", str(viser_port), "--log-level", "debug"],
            cwd=empty, env=env, stdout=out, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
    try:
        # a wait for the setup, not a claim about start-up time: the installed copy has its
        # own cold numba cache, so the studio's warm-up compiles every live kernel first
        deadline = time.monotonic() + 300
        states: list[str] = []  # GET /api/flight's state, each time it answered
        while True:  # answering, then ready to fly (warmed up)
            try:
                status, body, _ = _get(port, "/api/flight")
                if status == 200:
                    states.append(json.loads(body)["state"])
                    if states[-1] != "warming_up":
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the installed studio did not start:\n" + log.read_text())
            time.sleep(0.2)
        yield {"wheel": wheel, "venv": venv, "port": port, "empty": empty, "home": home,
               "module": Path(where.stdout.strip()), "log": log, "proc": proc,
               "states": states}  # fmt: skip
    finally:
        proc.terminate()
        proc.wait(20)


def test_the_wheel_holds_every_module_the_dashboard_and_the_demos(installed) -> None:
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    modules = {str(p.relative_to(ROOT)) for d in ("sim", "learner", "server")
               for p in (ROOT / d).rglob("*.py")}  # fmt: skip
    assert modules - names == set()  # pyproject's package list misses none
    assert {f"server/_static/{p.name}" for p in (ROOT / "static").iterdir()} <= names
    assert {f"server/_recordings/{d}" for d in DEMOS} <= names
    assert {"server/arduino/rc_reader.ino", "server/recording/foxglove/SceneUpdate.json",
            "server/recording/foxglove/LICENSE", "sim/controller_gains.json"} <= names  # fmt: skip
    # the venv runs the installed copy, not this checkout
    assert installed["module"].is_relative_to(installed["venv"])


def test_installed_serve_from_an_empty_folder(installed) -> None:
    port = installed["port"]
    # the installed copy's numba cache is cold: the studio answered while its flight code
    # compiled (seconds), then was ready to fly
    assert installed["states"][0] == "warming_up" and installed["states"][-1] == "idle"
    assert "ready to fly (flight code warmed up in" in installed["log"].read_text()
    status, body, kind = _get(port, "/")
    assert status == 200 and "text/html" in kind
    assert body == (ROOT / "static" / "index.html").read_bytes()
    status, body, _ = _get(port, "/api/health")
    assert json.loads(body) == {"status": "ok", "version": __version__}
    status, body, _ = _get(port, "/api/recordings")
    assert sorted(f"{r['id']}.mcap" for r in json.loads(body)) == DEMOS
    # recorded to the user data folder, with the demos copied in; the empty folder stays empty
    data = installed["home"] / ".local/share/airship-studio/recordings"
    assert sorted(p.name for p in data.glob("*.mcap")) == DEMOS
    assert list(installed["empty"].iterdir()) == []
    # /docs and /redoc load their assets from the studio itself, not from a CDN
    for page, asset in (("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")):
        html = _get(port, page)[1].decode()
        assert f"/static-offline-docs/{asset}" in html and "cdn" not in html.lower()
        status, js, _ = _get(port, f"/static-offline-docs/{asset}")
        assert status == 200 and len(js) > 100_000
    log = installed["log"].read_text()
    assert f"recordings in {data} (24 bundled demonstrations copied in)" in log
    assert "GET /api/recordings 200 " in log  # the request lines (debug: every request)


def test_installed_docs_render_their_operations_with_the_network_cut_off(installed) -> None:
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make install` apt-installs it")
    base = f"http://127.0.0.1:{installed['port']}"
    blocked: list[str] = []

    def only_the_studio(route: Any) -> None:
        if route.request.url.startswith(base):
            route.continue_()
        else:
            blocked.append(f"{route.request.resource_type} {route.request.url}")
            route.abort()

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page()
            page.route("**/*", only_the_studio)
            page.goto(f"{base}/docs")
            page.wait_for_selector(".opblock", timeout=30_000)
            assert page.locator(".opblock").count() >= 20  # every /api operation
            page.goto(f"{base}/redoc")
            operations = '[data-section-id^="operation/"]'  # ReDoc's operation sections
            page.wait_for_selector(operations, timeout=30_000)
            assert page.locator(operations).count() >= 20
            # nothing they need comes from outside the studio: ReDoc asks for its
            # maker's logo, an image, and renders without it
            assert [b for b in blocked if not b.startswith("image ")] == []
            page.goto(f"{base}/")  # the dashboard (its 3D view is viser's, on another port)
            page.wait_for_function(
                "document.querySelectorAll('.rec-list tbody tr').length === 24", timeout=30_000
            )
        finally:
            browser.close()
