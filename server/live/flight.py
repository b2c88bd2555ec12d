"""Flying the simulated airship: headless stepping and the real-time loop.

:class:`FlightSession` is one flight with no thread and no clock — one call of
:meth:`FlightSession.step` is one physics step (input → ``sim.Command`` →
``Airship.step``, RK4 at 100 Hz, Eqs. (5.7)–(5.17)); ``demos`` and learner
missions run it as fast as the CPU allows.

:class:`FlightLoop` runs a session in real time on its own thread, paced by
one injectable :class:`~server.live.clock.Clock`, and publishes an immutable
:class:`FlightSnapshot` after every step. Readers (HTTP, the scene) take the
snapshot without a lock, so nothing the web side does can stall the
physics; the control calls (start/stop) hold the loop's lock only to swap
references, never across I/O.

Modes (``GET /api/flight`` ``state``): ``warming_up`` (the thread's first seconds:
:meth:`FlightLoop.warm_up`) → ``idle`` → :meth:`FlightLoop.start` →
``flying`` → :meth:`FlightLoop.stop` → ``idle``; ``idle`` →
:meth:`FlightLoop.begin_replay` → ``replaying`` → :meth:`FlightLoop.end_replay`
→ ``idle`` (the replay engineer drives the scene meanwhile).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np

from server.live.clock import Clock, Pacer
from server.live.inputs.base import InputSource, LinkStatus, PilotInput
from server.recording.store import new_id

if TYPE_CHECKING:
    from sim import AirshipParams, AirshipState, Task, TaskError
    from sim.flight_step import Block

Mode = Literal["warming_up", "idle", "flying", "replaying"]


class Recorder(Protocol):
    """The recorder seam (``server/recording/writer.py``, ARCHITECTURE.md)."""

    error: str | None

    def add(self, sample: FlightSample) -> None: ...

    def add_block(
        self, states: np.ndarray, errors: np.ndarray, legs_to_go: np.ndarray, pilot: PilotInput
    ) -> None: ...

    def finish(self) -> dict[str, Any]: ...


#: (recording_id, session_meta) → a started recorder
RecorderFactory = Callable[[str, dict[str, Any]], Recorder]


@dataclass(frozen=True)
class FlightSample:
    """One physics step of a flight (ARCHITECTURE.md "flight loop → recorder").

    Attributes:
        t: sim time after the step, s.
        state: ``sim.AirshipState`` after the step (NED, SI).
        pilot: the :class:`PilotInput` applied during the step.
        target: ``sim.TargetPose`` of the virtual target at ``t``.
        error: ``sim.TaskError`` at ``t`` (heading frame, Δψ wrapped).
        reward: reward rate at ``t``, 1/s (``sim.reward``; return = Σ r·dt, Eq. 2.1).
        legs_to_go: a mission's progress term in ``reward`` at ``t``, 1/s
            (``sim.TaskRun.legs_to_go``; 0 for other tasks).
    """

    t: float
    state: AirshipState
    pilot: PilotInput
    target: Any
    error: TaskError
    reward: float
    legs_to_go: float = 0.0


class FlightSession:
    """One flight, stepped by the caller: no thread, no clock.

    Args:
        task: a ``sim.Task`` (``sim.make_task``).
        source: the :class:`InputSource` that flies; read once per step.
        recorder: optional recorder; ``add`` is called with every sample.
        params: ``sim.AirshipParams`` (default ``AirshipParams()``).
        dt: physics step, s (100 Hz, Ch. 5).
    """

    def __init__(
        self,
        task: Task,
        source: InputSource,
        recorder: Recorder | None = None,
        params: AirshipParams | None = None,
        dt: float = 0.01,
    ) -> None:
        from sim import Airship

        self.task = task
        self.source = source
        self.recorder = recorder
        self.params = params
        self.dt = dt
        self.airship = Airship(params=params, dt=dt)
        self.state = self.airship.reset()
        self.run = task.start(self.state)
        self.target = self.run.update(self.state)
        self.steps = 0
        self.total_return = 0.0
        self.last: FlightSample | None = None

    def step(self) -> FlightSample:
        """One physics step: read the pilot, apply the command, advance the task."""
        from sim import Command, reward

        pilot = self.source.read(self.state.t, self.state, self.target)
        command = Command(
            thrust_main=pilot.thrust_main_cmd,
            tilt=pilot.tilt_cmd,
            thrust_tail=pilot.thrust_tail_cmd,
        )
        self.state = self.airship.step(command)
        self.target = self.run.update(self.state)
        error = self.run.error(self.state)
        legs_to_go = self.run.legs_to_go
        r = float(reward(error, self.state, legs_to_go))
        self.total_return += r * self.dt
        self.steps += 1
        sample = FlightSample(
            t=float(self.state.t),
            state=self.state,
            pilot=pilot,
            target=self.target,
            error=error,
            reward=r,
            legs_to_go=legs_to_go,
        )
        if self.recorder is not None:
            self.recorder.add(sample)
        self.last = sample
        return sample

    def advance(self, pilot: PilotInput, n: int) -> Block:
        """Hold ``pilot``'s command for ``n`` physics steps, fewer where the task ends the
        flight (time up, out of the hangar): what ``n`` calls of :meth:`step` reading this
        input do, in one compiled call of the physics (``Airship.advance``) and one of the
        task and reward (``TaskRun.update_rows``); the recorder gets the steps at once
        (``add_block``, ``pilot.fresh`` on the first). The airship then stands at the
        block's last step (a block the task ends early is flown again to its end from the
        airship's ``mark``). Returns the steps as a ``sim.flight_step.Block``."""
        from sim import Command, TaskError
        from sim.flight_step import Block

        command = Command(
            thrust_main=pilot.thrust_main_cmd,
            tilt=pilot.tilt_cmd,
            thrust_tail=pilot.thrust_tail_cmd,
        )
        airship = self.airship
        mark = airship.mark()
        states = airship.advance(command, n)
        errors, legs, terms, reached = self.run.update_rows(states)
        m = errors.shape[0]
        if m < n:  # the task ended the flight within the block: the airship stops there
            airship.restore(mark)
            states = airship.advance(command, m)
        block = Block(states, errors, legs, terms, reached)
        rewards = block.rewards.tolist()
        total, dt = self.total_return, self.dt
        for r in rewards:
            total += r * dt
        self.total_return = total
        self.steps += m
        self.state = airship.state
        self.target = self.run.pose
        self.last = FlightSample(
            t=float(self.state.t),
            state=self.state,
            pilot=pilot,
            target=self.target,
            error=TaskError(*errors[m - 1].tolist()),
            reward=rewards[-1],
            legs_to_go=float(legs[m - 1]),
        )
        if self.recorder is not None:
            self.recorder.add_block(states, errors, legs, pilot)
        return block


@dataclass(frozen=True)
class FlightSnapshot:
    """What readers see of the loop; replaced (never mutated) after each step.

    ``sample`` is the latest :class:`FlightSample` (``None`` before the first
    step of the first flight); ``flight_wall_s`` is the clock time from the
    flight's start to this snapshot, s; ``left_hangar_s`` when the flight left
    the hangar geofence, which ended it (``sim.TaskRun.left_hangar_s``), s; ``seq``
    counts snapshots and ``flight`` flights (1 for the first one).
    """

    mode: Mode
    task: Task | None = None
    input: str | None = None
    pilot: str | None = None
    recording_id: str | None = None
    sample: FlightSample | None = None
    flight_wall_s: float = 0.0
    reached: bool = False
    finished: bool = False
    left_hangar_s: float | None = None
    recorder_error: str | None = None
    seq: int = 0
    flight: int = 0


class FlightConflict(RuntimeError):
    """A control call that the current mode does not allow (HTTP 409)."""


@dataclass(frozen=True)
class StopSummary:
    """What :meth:`FlightLoop.stop` returns (``POST /api/flight/stop``)."""

    recording_id: str | None
    duration_s: float
    summary: dict[str, Any] = field(default_factory=dict)


class FlightLoop:
    """The real-time flight thread (physics at ``1/dt`` Hz on ``clock``).

    Args:
        clock: the one clock (a :class:`~server.live.clock.FakeClock` in tests).
        params: ``sim.AirshipParams`` for every flight.
        dt: physics step, s.
        recorder_factory: starts a recorder for each flight (``None``: no recording).
        idle_period_s: how often the thread looks for work while idle, s.
        max_catch_up: steps run at once after a stall (the process starved of CPU)
            before the loop gives up on the lost time (100: one second).
    """

    def __init__(
        self,
        clock: Clock | None = None,
        params: AirshipParams | None = None,
        dt: float = 0.01,
        recorder_factory: RecorderFactory | None = None,
        idle_period_s: float = 0.01,
        max_catch_up: int = 100,
    ) -> None:
        self.clock = clock or Clock()
        self.params = params
        self.dt = dt
        self.recorder_factory = recorder_factory
        self.idle_period_s = idle_period_s
        self.pacer = Pacer(self.clock, dt, max_catch_up=max_catch_up)
        self._lock = threading.Lock()
        self._session: FlightSession | None = None
        self._mode: Mode = "idle"
        self._meta: dict[str, Any] = {}
        self._recording_id: str | None = None
        self._t_start = 0.0
        self._snapshot = FlightSnapshot(mode="idle")
        self._seq = 0
        self._flights = 0
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake = threading.Event()
        self._ready = threading.Event()
        self._finishers: list[threading.Thread] = []
        #: the summary of the last flight that ended (by stop() or by the task's time)
        self.last_stop: StopSummary | None = None

    def _params(self) -> Any:
        from sim import AirshipParams

        return self.params if self.params is not None else AirshipParams()

    # -- readers ---------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self._mode

    def snapshot(self) -> FlightSnapshot:
        """The latest snapshot (lock-free: one reference read)."""
        return self._snapshot

    def link_status(self) -> LinkStatus | None:
        session = self._session
        return None if session is None else session.source.link_status()

    # -- control ---------------------------------------------------------
    def start(
        self, task: Task, source: InputSource, pilot: str = "", meta: dict[str, Any] | None = None
    ) -> str | None:
        """Start a flight of ``task`` flown by ``source``; returns the recording id.

        Raises :class:`FlightConflict` unless idle. The recorder (if any) is
        started here, on the caller's thread, before the loop sees the session.
        ``meta`` adds session metadata (e.g. ``learner_id``, DESIGN.md §4).
        """
        with self._lock:
            if self._mode != "idle":
                raise self.conflict("start a flight")
            self._mode = "flying"  # reserve; reverted below on failure
        try:
            source.connect()
            recording_id: str | None = None
            recorder: Recorder | None = None
            meta = {
                "task": dict(task.spec),
                "task_id": task.id,
                "pilot": pilot,
                "source": source.name if source.name in ("learner", "controller") else "pilot",
                "input": source.name,
                "sim_params": asdict(self._params()),
                "started_at": datetime.now(UTC).isoformat(),
                **(meta or {}),
            }
            if self.recorder_factory is not None:
                recording_id = new_id(task.id)
                recorder = self.recorder_factory(recording_id, meta)
            session = FlightSession(task, source, recorder, self.params, self.dt)
        except BaseException:
            with self._lock:
                self._mode = "idle"
            raise
        with self._lock:
            self._flights += 1
            self._session = session
            self._meta = meta
            self._recording_id = recording_id
            self._t_start = self.clock.now()
            self.pacer.start()
            self._publish(session)
        self._wake.set()
        return recording_id

    @property
    def source(self) -> InputSource | None:
        """The input the flight in progress reads (``None`` while idle)."""
        session = self._session
        return None if session is None else session.source

    def stop(self) -> StopSummary:
        """End the flight and finalise its recording; :class:`FlightConflict` unless flying."""
        with self._lock:
            if self._mode != "flying" or self._session is None:
                raise FlightConflict(f"no flight to stop (state is {self._mode})")
            session, recording_id = self._detach()
        return self._finish(session, recording_id)

    def _detach(self) -> tuple[FlightSession, str | None]:
        """Take the session off the loop (caller holds the lock): idle from now on."""
        session = self._session
        assert session is not None
        self._session = None
        self._mode = "idle"
        last = self._snapshot
        self._seq += 1
        self._snapshot = FlightSnapshot(
            mode="idle",
            task=last.task,
            input=last.input,
            pilot=last.pilot,
            recording_id=self._recording_id,
            sample=last.sample,
            flight_wall_s=last.flight_wall_s,
            reached=last.reached,
            finished=last.finished,
            left_hangar_s=last.left_hangar_s,
            recorder_error=last.recorder_error,
            seq=self._seq,
            flight=self._flights,
        )
        return session, self._recording_id

    def _finish(self, session: FlightSession, recording_id: str | None) -> StopSummary:
        """Finalise the recording (file I/O: never on the physics thread, never locked)."""
        written: dict[str, Any] = {}
        if session.recorder is not None:
            written = session.recorder.finish()
        summary = StopSummary(
            recording_id=recording_id, duration_s=session.steps * session.dt, summary=written
        )
        self.last_stop = summary
        return summary

    def handover(self, input_name: str, pilot: str) -> str | None:
        """The pilot took the airship over from the learner: end the flight's
        recording here and record the rest of the flight as a new pilot demonstration;
        returns its id. Called by the flying source during a step, on the physics
        thread (which holds the loop's lock: none is taken here); the learner's
        recording is finalised on another thread so the physics never waits."""
        session = self._session
        if session is None or self.recorder_factory is None:
            return None
        old = session.recorder
        meta = {k: v for k, v in self._meta.items() if k != "learner_id"}
        meta.update(
            source="pilot",
            input=input_name,
            pilot=pilot,
            started_at=datetime.now(UTC).isoformat(),
            took_over_from=self._recording_id,
        )
        recording_id = new_id(session.task.id)
        session.recorder = self.recorder_factory(recording_id, meta)
        self._meta, self._recording_id = meta, recording_id
        if old is not None:
            threading.Thread(target=old.finish, name="recorder-finish", daemon=True).start()
        return recording_id

    def begin_replay(self) -> None:
        """Enter ``replaying`` (the replay owns the scene); :class:`FlightConflict` unless idle."""
        with self._lock:
            if self._mode != "idle":
                raise self.conflict("replay")
            self._enter("replaying")

    def _enter(self, mode: Mode) -> None:
        """Switch to ``mode`` with no flight on and publish it (caller holds the lock)."""
        self._mode = mode
        self._seq += 1
        self._snapshot = FlightSnapshot(mode=mode, seq=self._seq)

    def end_replay(self) -> None:
        """Leave ``replaying`` (no-op when not replaying)."""
        with self._lock:
            if self._mode == "replaying":
                self._enter("idle")

    # -- the thread ------------------------------------------------------
    def tick(self) -> int:
        """Run the physics steps due now; returns how many ran (thread body, testable)."""
        session = self._session
        if session is None:
            return 0
        ended: tuple[FlightSession, str | None] | None = None
        with self._lock:
            if self._session is not session:  # stopped (or restarted) meanwhile
                return 0
            n = self.pacer.due()  # under the lock: start() re-anchors the pacer
            for _ in range(n):
                session.step()
                if session.run.finished:  # the task's time is up: the flight ends
                    break
            self._publish(session)
            if session.run.finished:
                ended = self._detach()
        if ended is not None:  # finalise the recording off the physics thread
            finisher = threading.Thread(target=self._finish, args=ended, name="flight-finish")
            finisher.start()
            self._finishers.append(finisher)
        return n

    def _publish(self, session: FlightSession) -> None:
        now = self.clock.now()
        self._seq += 1
        recorder = session.recorder
        self._snapshot = FlightSnapshot(
            mode=self._mode,
            task=session.task,
            input=session.source.name,
            pilot=self._meta.get("pilot"),
            recording_id=self._recording_id,
            sample=session.last,
            flight_wall_s=now - self._t_start,
            reached=bool(session.run.reached),
            finished=bool(session.run.finished),
            left_hangar_s=session.run.left_hangar_s,
            recorder_error=None if recorder is None else recorder.error,
            seq=self._seq,
            flight=self._flights,
        )

    def _run(self) -> None:
        self._warm_up_then_idle()
        while self._running.is_set():
            if self._session is None:
                self._wake.wait(self.idle_period_s)
                self._wake.clear()
                continue
            self.tick()
            self.pacer.wait()

    def warm_up(self) -> None:
        """Throwaway flying, so that no real flight pays for compiling or loading the
        compiled (numba) code it runs: compiling holds the GIL and would stall the physics
        thread (seconds on a cold cache, the first flight's first second otherwise). One
        step of a pilot's flight and one of the controller's (a pilot watching for the
        takeover), of a mission (the controller's way to the next box); the learner's stick
        map; and, when flights are recorded, a recording of the pilot's step in a
        throwaway folder (``SessionRecorder.warm_up``)."""
        from server.live.inputs.api import ApiSource
        from server.live.inputs.controller import ControllerSource
        from server.live.inputs.learner import TakeoverSource
        from sim import CATALOGUE
        from sim.thrusters import stick_tables, to_sticks

        task = next(t for t in CATALOGUE.values() if t.spec["kind"] == "mission")
        pilot = FlightSession(task, ApiSource(self.params), None, self.params, self.dt)
        sample = pilot.step()
        controller = TakeoverSource(ControllerSource(task, self.params), ApiSource(self.params))
        FlightSession(task, controller, None, self.params, self.dt).step()
        to_sticks(0.0, 0.0, 0.0, *stick_tables(self.params))
        if self.recorder_factory is not None:
            from server.recording.writer import SessionRecorder

            meta = {"task": dict(task.spec), "pilot": "warm-up", "source": "pilot"}
            failed = SessionRecorder.warm_up(sample, meta)
            if failed is not None:
                logging.getLogger("airship_studio.flight").warning("warm-up: %s", failed)

    def start_thread(self, wait: bool = True) -> None:
        """Start the physics thread (idempotent): it warms up first, in state
        ``warming_up`` (no flight or replay starts: :meth:`conflict`), then is ``idle``;
        ``wait``: return once it is (else at once, :meth:`wait_ready`)."""
        if self._thread is not None:
            return
        with self._lock:
            self._enter("warming_up")
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="flight-loop", daemon=True)
        self._thread.start()
        if wait:
            self.wait_ready()

    def wait_ready(self, timeout_s: float | None = None) -> bool:
        """Wait until the thread has warmed up; whether it has."""
        return self._ready.wait(timeout_s)

    def _warm_up_then_idle(self) -> None:
        log = logging.getLogger("airship_studio.flight")
        t0 = time.monotonic()
        try:
            self.warm_up()
        except Exception:  # flights still fly: each compiles what it runs on first use
            log.exception("warm-up failed")
        with self._lock:
            self._enter("idle")
        self._ready.set()
        log.info("ready to fly (flight code warmed up in %.1f s)", time.monotonic() - t0)

    def conflict(self, action: str) -> FlightConflict:
        """The error for an ``action`` the current state does not allow (HTTP 409)."""
        if self._mode == "warming_up":
            return FlightConflict(
                f"cannot {action} yet: the studio is warming up its flight code (compiled "
                "once per machine, up to a minute on a first start); try again shortly"
            )
        return FlightConflict(f"cannot {action} while {self._mode}")

    def join_finishers(self, timeout_s: float = 5.0) -> None:
        """Wait for recordings of flights that ended by themselves to be finalised."""
        for finisher in self._finishers:
            finisher.join(timeout_s)
        self._finishers = [f for f in self._finishers if f.is_alive()]

    def shutdown(self, timeout_s: float = 1.0) -> None:
        """Stop a running flight (finalising its recording) and the thread."""
        if self._mode == "flying":
            try:
                self.stop()
            except FlightConflict:
                pass  # it ended by itself meanwhile
        self.join_finishers()
        self._running.clear()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
