"""The live flight service: what ``/api/flight`` and ``/api/replay`` drive (DESIGN.md §5).

One :class:`LiveFlight` holds the real-time flight loop, the pilot's input
sources (sliders, ``api``, the serial RC link and its calibration), the 3D
scene, live autonomy with takeover and the replay of recordings; it decides
which flight runs and refuses what the current state does not allow, before
anything changes. The composition root (:mod:`server.studio`) builds it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from server.live.clock import Clock
from server.live.errors import InputUnavailable, LearnerNotFound, TaskNotFound
from server.live.flight import FlightConflict, FlightLoop, FlightSnapshot, StopSummary
from server.live.inputs.api import ApiSource
from server.live.inputs.base import InputSource, LinkStatus
from server.live.inputs.calibration import Calibration
from server.live.inputs.serial_rc import SerialRCSource
from server.live.inputs.sliders import SliderSource
from server.live.rc_link import RCLink
from server.settings import Settings

if TYPE_CHECKING:
    from learner.airship import AirshipLearner
    from server.live.replay import Replay
    from server.recording.reader import Recording
    from sim import AirshipParams, Task


class LiveFlight:
    """The live flight service: the flight loop, its input sources (the RC link among
    them), the 3D scene, live autonomy and the replay of recordings.

    Args:
        settings: the :class:`~server.settings.Settings`.
        viser_server: the viser server to draw in (``None``: headless, no 3D view).
        clock: the one clock (tests: ``FakeClock``).
        params: ``sim.AirshipParams`` (default ``AirshipParams()``).
        record: record every flight to ``settings.recordings_dir``.
        load_learner: a saved learner by id (``FileNotFoundError`` when there is none,
            ``ValueError`` for a bad id): what live autonomy flies; ``None``, no autonomy.
    """

    def __init__(
        self,
        settings: Settings,
        viser_server: Any = None,
        clock: Clock | None = None,
        params: AirshipParams | None = None,
        record: bool = True,
        load_learner: Callable[[str], AirshipLearner] | None = None,
    ) -> None:
        self.settings = settings
        self.load_learner = load_learner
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
        self.rc = RCLink(
            settings.calibration_path, settings.serial_port, settings.baud, self.clock, params
        )
        self.replay: Replay | None = None  # the running replay (DESIGN.md §5 /api/replay)
        self._replay_lock = threading.Lock()  # one replay start/stop at a time
        self.scene = None
        self.updater = None
        if viser_server is not None:
            from server.live.scene import Scene, SceneUpdater

            self.scene = Scene(viser_server, params)
            self.updater = SceneUpdater(
                self.scene,
                self.loop.snapshot,
                self.link_status,
                clock=self.clock,
                sticks_panel=self.show_sticks,
            )

    def show_sticks(self, snap: FlightSnapshot) -> None:
        """The Sticks panel: while an input other than the sliders flies (and the sliders
        do not watch to take over), the sticks it applies, locked; else the sliders' own."""
        from server.live.inputs.learner import TakeoverSource

        source = self.loop.source
        watching = isinstance(source, TakeoverSource) and source.pilot is self.sliders
        other = snap.mode == "flying" and snap.input != "sliders" and not watching
        sample = snap.sample
        self.sliders.show(snap.input if other else None, sample.pilot.pwm if sample else None)

    @property
    def serial(self) -> SerialRCSource | None:
        """The serial RC input (``None`` until a port is chosen)."""
        return self.rc.serial

    @property
    def calibration(self) -> Calibration:
        return self.rc.calibration

    # -- lifecycle -------------------------------------------------------
    def open(self, wait: bool = True) -> None:
        """Start the physics thread (``wait``: until it has warmed up,
        :meth:`FlightLoop.start_thread`), the serial reader and the display thread."""
        self.loop.start_thread(wait)
        self.api_source.connect()
        self.sliders.connect()
        self.rc.open()
        if self.updater is not None:
            self.updater.start()

    def close(self) -> None:
        """Stop everything (a running flight is stopped and its recording finalised)."""
        self.loop.shutdown()
        if self.updater is not None:
            self.updater.stop()
        self.rc.close()

    # -- flight control --------------------------------------------------
    def source(self, name: str) -> InputSource:
        """The input source called ``name`` (``sliders``, ``serial``, ``api``)."""
        if name == "sliders":
            return self.sliders
        if name == "api":
            return self.api_source
        if name == "serial":
            if self.serial is None:
                raise InputUnavailable(
                    "no serial port configured: start with --serial PORT "
                    "or choose one (PUT /api/flight/serial)"
                )
            return self.serial
        raise InputUnavailable(f"unknown input {name!r}: use sliders, serial or api")

    def start_flight(
        self,
        task_ref: str | dict[str, Any],
        input_name: str,
        pilot: str = "",
        learner: str | None = None,
        takeover: str = "sliders",
    ) -> str | None:
        """Start a flight flown by ``input_name``; ``"learner"`` is live autonomy (the
        learner ``learner`` flies, the pilot's ``takeover`` input takes over,
        :mod:`server.live.autonomy`), ``"controller"`` the tuned controller as a pilot aid
        (:mod:`server.live.inputs.controller`). Raises NotFound (unknown task or learner),
        ValueError (bad spec, no learner id), InputUnavailable or FlightConflict — in every
        case before anything changed."""
        if input_name == "learner":
            if learner is None:
                raise ValueError('input learner needs "learner": a learner id')
            from server.live.autonomy import start_autonomy

            task = self.task(task_ref)
            if self.load_learner is None:
                raise InputUnavailable("this studio has no learner store: no live autonomy")
            try:
                flown = self.load_learner(learner)
            except FileNotFoundError as exc:
                raise LearnerNotFound(str(exc)) from None
            return start_autonomy(self, task, flown, learner, takeover, pilot)
        if input_name == "controller":
            from server.live.inputs.controller import start_controller

            return start_controller(self, self.task(task_ref), takeover, pilot)
        task = self.task(task_ref)
        source = self.source(input_name)
        if isinstance(source, SerialRCSource) and not source.link_ok():
            link = source.link_status()
            raise InputUnavailable(
                f"no signal on the serial link {link.port}"
                f"{f' ({link.error})' if link.error else ''}: check the port and the "
                "transmitter; nothing was started or recorded"
            )
        if self.loop.mode != "idle":
            raise self.loop.conflict("start a flight")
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
        except (ValueError, KeyError) as exc:  # the message names the id or the spec's fault
            if isinstance(task_ref, str):
                raise TaskNotFound(str(exc)) from None
            raise ValueError(str(exc)) from None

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
        return self.rc.link_status() if link is None else link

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
        return self.rc.reconnect(port, baud)

    def set_calibration(self, data: Any) -> Calibration:
        """Validate, save and apply a calibration (ValueError and no change when bad)."""
        return self.rc.set_calibration(data)

    def capture_step(self, step: str) -> dict[str, Any]:
        """One step of the guided min/centre/max capture on the serial link."""
        return self.rc.capture_step(step)

    def capture_progress(self) -> dict[str, Any]:
        """The running capture's extremes so far (``{"capturing": false}`` when none)."""
        return self.rc.capture_progress()

    def view_info(self) -> dict[str, Any]:
        """Where the dashboard embeds the 3D view from, and the loop's rates."""
        port = None if self.viser is None else int(self.viser.get_port())
        return {
            "viser_port": port,
            "viser_path": "/viser/" if self.settings.auth_required else None,
            "physics_hz": 1.0 / self.loop.dt,
            "serial_port": None if self.serial is None else self.serial.port,
            "capturing": self.rc.capturing,
        }
