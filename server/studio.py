"""``airship-studio serve``: the live studio — FastAPI (uvicorn) and viser in one process.

A pilot opens the printed URL and flies the simulated MAE Blimp into the
virtual target box (Ch. 5.3, 6.1) with the RC transmitter (serial link),
a gamepad (browser Gamepad API → ``api`` input) or the on-screen sliders.

Threads: uvicorn (main thread, HTTP), viser (its own event loop), the
physics loop (:class:`server.flight.FlightLoop`, 100 Hz), the display
(:class:`server.scene.SceneUpdater`, 30 Hz) and the serial reader. Ctrl-C /
SIGTERM stops uvicorn (open streams get 1 s), then the loops and viser.

Security (DESIGN.md §5): both servers bind 127.0.0.1 by default. With
``--host`` set to anything else, every endpoint but ``/api/health`` needs
``Authorization: Bearer <token>`` and viser still binds 127.0.0.1 only: the
3D view reaches remote browsers solely through the token-checked proxy at
``/viser/`` of the HTTP server.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.live.clock import Clock
from server.live.flight import FlightConflict, FlightLoop, StopSummary
from server.live.inputs.api import ApiSource
from server.live.inputs.base import InputSource, LinkStatus
from server.live.inputs.calibration import Calibration, CalibrationCapture
from server.live.inputs.serial_rc import SerialRCSource
from server.live.inputs.sliders import SliderSource
from server.logs import LEVELS
from server.settings import TOKEN_ENV, Settings, default_recordings_dir, prepare_recordings_dir

if TYPE_CHECKING:
    from server.live.replay import Replay
    from server.recording.reader import Recording
    from sim import Task

#: how long a stop waits for viser's server thread, s
VISER_STOP_S = 0.5


class NotFound(LookupError):
    """Something a request names does not exist (HTTP 404)."""


class TaskNotFound(NotFound):
    """An unknown catalogue id (HTTP 404)."""


class LearnerNotFound(NotFound):
    """No saved learner has the id (HTTP 404)."""


class InputUnavailable(RuntimeError):
    """The chosen input cannot fly now (e.g. no serial port configured; HTTP 409)."""


class Studio:
    """The composition root: flight loop, input sources, scene, calibration.

    Args:
        settings: the :class:`~server.settings.Settings`.
        viser_server: the viser server to draw in (``None``: headless, no 3D view).
        clock: the one clock (tests: ``FakeClock``).
        params: ``sim.AirshipParams`` (default ``AirshipParams()``).
        record: record every flight to ``settings.recordings_dir``.
    """

    def __init__(self, settings: Settings, viser_server: Any = None, clock: Clock | None = None,
                 params: Any = None, record: bool = True) -> None:
        self.settings = settings
        self.clock = clock or Clock()
        self.params = params
        recorder_factory = None
        if record:
            from server.recording.writer import SessionRecorder

            settings.recordings_dir.mkdir(parents=True, exist_ok=True)
            recorder_factory = SessionRecorder.factory(settings.recordings_dir)
        self.loop = FlightLoop(self.clock, params, recorder_factory=recorder_factory)
        self.viser = viser_server
        self.api_source = ApiSource(params)
        self.sliders = SliderSource(viser_server, params)
        try:
            self.calibration = Calibration.load(settings.calibration_path)
        except ValueError as exc:
            print(f"airship-studio: {exc}; using the default calibration", file=sys.stderr)
            self.calibration = Calibration()
        self.serial: SerialRCSource | None = None
        if settings.serial_port:
            self.serial = self._make_serial(settings.serial_port, settings.baud)
        self._capture: CalibrationCapture | None = None
        self.replay: Replay | None = None  # the running replay (DESIGN.md §5 /api/replay)
        self._replay_lock = threading.Lock()  # one replay start/stop at a time
        self.scene = None
        self.updater = None
        if viser_server is not None:
            from server.live.scene import Scene, SceneUpdater

            self.scene = Scene(viser_server, params)
            self.updater = SceneUpdater(self.scene, self.loop.snapshot, self.link_status,
                                        clock=self.clock)

    def _make_serial(self, port: str, baud: int) -> SerialRCSource:
        return SerialRCSource(port, baud, self.calibration, clock=self.clock, params=self.params)

    # -- lifecycle -------------------------------------------------------
    def open(self) -> None:
        """Start the physics thread, the serial reader and the display thread."""
        self.loop.start_thread()
        self.api_source.connect()
        self.sliders.connect()
        if self.serial is not None:
            self.serial.connect()
        if self.updater is not None:
            self.updater.start()

    def close(self) -> None:
        """Stop everything (a running flight is stopped and its recording finalised)."""
        self.loop.shutdown()
        if self.updater is not None:
            self.updater.stop()
        if self.serial is not None:
            self.serial.disconnect()

    # -- flight control --------------------------------------------------
    def source(self, name: str) -> InputSource:
        """The input source called ``name`` (``sliders``, ``serial``, ``api``)."""
        if name == "sliders":
            return self.sliders
        if name == "api":
            return self.api_source
        if name == "serial":
            if self.serial is None:
                raise InputUnavailable("no serial port configured: start with --serial PORT "
                                       "or choose one (PUT /api/flight/serial)")
            return self.serial
        raise InputUnavailable(f"unknown input {name!r}: use sliders, serial or api")

    def start_flight(self, task_ref: str | dict[str, Any], input_name: str, pilot: str = "",
                     learner: str | None = None, takeover: str = "sliders") -> str | None:
        """Start a flight flown by ``input_name``; ``"learner"`` is live autonomy (the
        learner ``learner`` flies, the pilot's ``takeover`` input takes over,
        :mod:`server.autonomy`). Raises NotFound (unknown task or learner), ValueError
        (bad spec, no learner id), InputUnavailable or FlightConflict — in every case
        before anything changed."""
        if input_name == "learner":
            if learner is None:
                raise ValueError("input learner needs \"learner\": a learner id")
            from server.live.autonomy import start_autonomy

            task = self.task(task_ref)
            try:
                return start_autonomy(self, task, learner, takeover, pilot)
            except FileNotFoundError as exc:
                raise LearnerNotFound(str(exc)) from None
        task = self.task(task_ref)
        source = self.source(input_name)
        if self.loop.mode != "idle":
            raise FlightConflict(f"cannot start a flight while {self.loop.mode}")
        if isinstance(source, (SliderSource, ApiSource)):
            from server.live.inputs.base import NEUTRAL_STICKS_US

            source.set_sticks(*NEUTRAL_STICKS_US)  # every flight starts on neutral sticks
        return self.loop.start(task, source, pilot)

    @staticmethod
    def task(task_ref: str | dict[str, Any]) -> Task:
        """The task of a catalogue id or spec: TaskNotFound (an unknown id), ValueError
        (a bad spec)."""
        from sim import make_task

        try:
            return make_task(task_ref)
        except (ValueError, KeyError) as exc:
            if isinstance(task_ref, str):
                raise TaskNotFound(f"unknown task {task_ref!r}: {exc}") from None
            raise ValueError(f"invalid task spec: {exc}") from None

    def stop_flight(self) -> StopSummary:
        return self.loop.stop()

    def set_sticks(self, main_us: int, tilt_us: int, tail_us: int) -> bool:
        """Sticks of the ``api`` input; returns whether that input is flying now."""
        self.api_source.set_sticks(main_us, tilt_us, tail_us)
        snap = self.loop.snapshot()
        return snap.mode == "flying" and snap.input == "api"

    def link_status(self) -> LinkStatus | None:
        """The flying source's link; when idle, the serial link (if any)."""
        link = self.loop.link_status()
        if link is None and self.serial is not None:
            return self.serial.link_status()
        return link

    # -- replay --------------------------------------------------------
    def start_replay(self, recordings: list[tuple[str, Recording]]) -> Replay:
        """Replay ``(id, recording)`` pairs in sync in the 3D view, replacing a running
        replay; raises FlightConflict (a flight is on) or ReplayError (they cannot be
        replayed; the studio stays idle)."""
        from server.live.replay import Replay, ReplayError

        with self._replay_lock:
            self._stop_replay()
            self.loop.begin_replay()
            try:
                replay = Replay(recordings, scene=self.scene, clock=self.clock)
            except ReplayError:
                self.loop.end_replay()
                raise
            self.replay = replay
            if self.scene is not None:  # headless: time is kept lazily, nothing to draw
                replay.start()
            replay.play()
        return replay

    def stop_replay(self) -> None:
        """End the running replay (if any); the studio goes back to idle."""
        with self._replay_lock:
            self._stop_replay()

    def _stop_replay(self) -> None:
        replay, self.replay = self.replay, None
        if replay is not None:
            replay.close()
            self.loop.end_replay()

    # -- serial link and calibration ------------------------------------
    def configure_serial(self, port: str, baud: int) -> LinkStatus:
        """Switch the serial link to ``port``/``baud`` (not while it flies)."""
        snap = self.loop.snapshot()
        if snap.mode == "flying" and snap.input == "serial":
            raise FlightConflict("stop the flight before changing the serial port")
        new = self._make_serial(port, baud)
        old, self.serial = self.serial, new
        if old is not None:
            old.disconnect()
        new.connect()
        return new.link_status()

    def set_calibration(self, data: Any) -> Calibration:
        """Validate, save and apply a calibration (ValueError and no change when bad)."""
        calibration = Calibration.from_json(data)
        calibration.save(self.settings.calibration_path)
        self._apply_calibration(calibration)
        return calibration

    def _apply_calibration(self, calibration: Calibration) -> None:
        self.calibration = calibration
        if self.serial is not None:
            self.serial.set_calibration(calibration)

    def capture_step(self, step: str) -> dict[str, Any]:
        """One step of the guided min/centre/max capture on the serial link."""
        serial = self.serial
        if serial is None:
            raise InputUnavailable("no serial port configured: calibration needs the RC link")
        if step == "begin":
            self._capture = serial.begin_capture()
            return {"step": "begin", "progress": self._capture.progress()}
        capture = self._capture
        if capture is None:
            raise ValueError("no capture in progress: begin one first")
        if step == "centre":
            capture.capture_centre()
            return {"step": "centre", "progress": capture.progress()}
        if step == "cancel":
            serial.end_capture()
            self._capture = None
            return {"step": "cancel"}
        calibration = capture.result()  # "finish"; ValueError keeps the capture going
        serial.end_capture()
        self._capture = None
        calibration.save(self.settings.calibration_path)
        self._apply_calibration(calibration)
        return {"step": "finish", "calibration": calibration.to_json()}

    def capture_progress(self) -> dict[str, Any]:
        """The running capture's extremes so far (``{"capturing": false}`` when none)."""
        capture = self._capture
        if capture is None:
            return {"capturing": False}
        return {"capturing": True, "progress": capture.progress()}

    def view_info(self) -> dict[str, Any]:
        """Where the dashboard embeds the 3D view from, and the loop's rates."""
        port = None if self.viser is None else int(self.viser.get_port())
        return {
            "viser_port": port,
            "viser_path": "/viser/" if self.settings.auth_required else None,
            "physics_hz": 1.0 / self.loop.dt,
            "serial_port": None if self.serial is None else self.serial.port,
            "capturing": self._capture is not None,
        }


def viser_peer_ok(settings: Settings, viser_port: int, host: str | None,
                  origin: str | None) -> bool:
    """Whether a websocket to viser's own port comes from the studio's pages: a ``Host``
    the studio serves and, from a browser, an ``Origin`` of such a host on the viser
    port (the embedded view) or the studio's port (the dashboard)."""
    from urllib.parse import urlsplit

    from server.api.deps import host_name

    if host is not None and not settings.host_allowed(host_name(host)):
        return False
    if origin is None:
        return True  # not a browser: nothing a foreign page could drive
    try:
        parts = urlsplit(origin)
        port = parts.port
    except ValueError:
        return False
    return (parts.scheme in ("http", "https") and parts.hostname is not None
            and settings.host_allowed(parts.hostname)
            and port in (viser_port, settings.port))


def guard_viser(viser_server: Any, settings: Settings) -> None:
    """Close every websocket of viser's own port that :func:`viser_peer_ok` refuses, before
    viser reads a message from it (a foreign page or a DNS-rebound name could else move the
    sliders). viser has no hook for the handshake; its connect callbacks run first."""
    infra = viser_server._websock_server
    port = int(viser_server.get_port())

    async def check(conn: Any) -> None:
        ws = infra._live_connections.get(conn.client_id)
        if ws is not None and not viser_peer_ok(settings, port, ws.request.headers.get("Host"),
                                                ws.request.headers.get("Origin")):
            await ws.close(1008, "foreign origin")

    infra.on_client_connect(check)


# -- the command ---------------------------------------------------------
def configure(parser: argparse.ArgumentParser) -> None:
    d = Settings()
    parser.add_argument("--host", default=d.host,
                        help="address to listen on (default 127.0.0.1; any other needs the token)")
    parser.add_argument("--port", type=int, default=d.port, help="HTTP port (dashboard, API)")
    parser.add_argument("--viser-port", type=int, default=d.viser_port,
                        help="viser port (always bound to 127.0.0.1)")
    parser.add_argument("--serial", metavar="PORT", default=None,
                        help="the Arduino's serial port, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, default=d.baud, help="serial baud (115200)")
    parser.add_argument("--recordings", metavar="DIR", type=Path, default=None,
                        help="folder of the MCAP recordings (default ./recordings if it "
                             "exists, else the user data folder, created with the bundled "
                             "demonstrations; DESIGN.md §4)")
    parser.add_argument("--calibration", metavar="FILE", type=Path, default=d.calibration_path,
                        help="RC calibration file (JSON; written by the dashboard)")
    parser.add_argument("--token", default=None,
                        help=f"bearer token off localhost (default ${TOKEN_ENV} or generated)")
    parser.add_argument("--allowed-host", metavar="NAME", action="append", default=[],
                        help="a Host name to serve besides 127.0.0.1/localhost and --host "
                             "(repeatable; '*': any), e.g. the machine's name on the LAN")
    parser.add_argument("--log-level", choices=LEVELS, default="info",
                        help="server log on stderr: info = jobs, writes and errors; "
                             "debug = every request too")


def run(args: argparse.Namespace) -> int:
    import uvicorn
    import viser

    from server.api.app import create_app
    from server.learning.jobs import JobRunner
    from server.logs import configure as configure_log

    try:
        settings = Settings(host=args.host, port=args.port, viser_port=args.viser_port,
                            token=args.token,
                            recordings_dir=args.recordings or default_recordings_dir(),
                            serial_port=args.serial, baud=args.baud,
                            calibration_path=args.calibration,
                            allowed_hosts=tuple(args.allowed_host))
    except ValueError as exc:
        print(f"airship-studio serve: {exc}", file=sys.stderr)
        return 2
    if settings.auth_required:
        settings = settings.with_token()
    configure_log(args.log_level)
    copied = prepare_recordings_dir(settings.recordings_dir, with_demos=args.recordings is None)
    print(f"Airship Studio: recordings in {settings.recordings_dir}"
          + (f" ({len(copied)} bundled demonstrations copied in)" if copied else ""), flush=True)
    from server.recording.recovery import recover_folder

    for recovered in recover_folder(settings.recordings_dir):  # crash leftovers (DESIGN.md §4)
        print(f"Airship Studio: recovered {recovered.recording_id}: {recovered.note}", flush=True)
    viser_server = viser.ViserServer(host="127.0.0.1", port=settings.viser_port, verbose=False)
    guard_viser(viser_server, settings)
    studio = Studio(settings, viser_server=viser_server)
    studio.open()
    jobs = JobRunner(settings.jobs_dir)  # training and missions (/api/jobs)
    jobs.start()
    app = create_app(settings, studio, jobs=jobs)
    uvicorn_level = "debug" if args.log_level == "debug" else "warning"
    config = uvicorn.Config(app, host=settings.host, port=settings.port, log_level=uvicorn_level,
                            timeout_graceful_shutdown=1, access_log=False)
    server = uvicorn.Server(config)
    url = f"http://{settings.host}:{settings.port}/"
    if settings.auth_required:
        url += f"?token={settings.token}"
        print(f"Airship Studio: bearer token {settings.token}", flush=True)
    print(f"Airship Studio: open {url}", flush=True)
    # uvicorn catches SIGINT/SIGTERM, shuts down, then re-raises the signal into the
    # handler that was installed before it: this one, so the cleanup below still runs
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: None)
    try:
        server.run()
    finally:
        jobs.shutdown(timeout_s=1.0)
        studio.close()  # stops the flight and finalises its recording
        # viser's stop() waits up to 6 s for its thread, which waits for any client that
        # opened a TCP connection but never finished the websocket handshake; nothing
        # depends on it any more (os._exit below closes its sockets), so it gets a bound
        stopper = threading.Thread(target=viser_server.stop, name="viser-stop", daemon=True)
        stopper.start()
        stopper.join(VISER_STOP_S)
    print("Airship Studio: stopped", flush=True)
    sys.stderr.flush()
    # Every thread is stopped and every file closed; skip the interpreter's teardown,
    # whose C-level part (numba/LLVM, viser) takes 1-3 s on a loaded machine and would
    # break "Ctrl-C stops within 3 s".
    os._exit(0)

