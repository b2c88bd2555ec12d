"""SessionRecorder: one MCAP file per flight session, crash-safe (DESIGN.md §4).

The flight loop calls :meth:`SessionRecorder.add` every physics step; the call
only puts the sample on a queue (O(1), never blocks). A writer thread turns
samples into messages:

- ``/airship/state`` (with the task error) at ``STATE_RATE_HZ`` (50 Hz) of sim time,
- ``/airship/pose`` and ``/target/pose`` at ``POSE_RATE_HZ`` (33 Hz, DESIGN.md
  allows thinning poses to ≥ 30 Hz to keep files small),
- ``/pilot/input`` on every fresh input and at least at 50 Hz,
- ``/tf`` (Foxglove FrameTransforms) with every pose: the frame tree
  ``world`` (Z-up, the hangar floor) → ``ned`` → ``airship`` (body) and ``target``,
- ``/scene`` (Foxglove SceneUpdate: hull ellipsoid, target box, hangar outline) at
  1 Hz; hull and box are frame-locked to ``airship`` and ``target``, so in Foxglove
  they move at the pose rate; the repeats only let a player that starts mid-file
  find them.

``log_time`` = session-start epoch ns + sim time (integer ns). The file is
written as ``<id>.mcap.part``; a chunk is closed (zstd) and flushed to the OS
at least every ``chunk_interval_s`` (0.5 s, of sim time or wall time, whichever
comes first; the writer also flushes when no sample came for that long) and
``os.fsync`` runs at most once per ``fsync_interval_s``, so a killed process
loses at most about one second. :meth:`finish` writes the
summary and renames the file to ``<id>.mcap``. An ``OSError`` (disk full,
folder unwritable) stops the recording and sets :attr:`error`; the flight goes
on.
"""

from __future__ import annotations

import json
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from server.recording import schemas
from server.recording.store import part_path, recording_path, validate_id
from sim.flight_data import euler_to_quaternion

STATE_RATE_HZ = 50.0  # /airship/state: DESIGN.md §4 (≥ 50 Hz)
POSE_RATE_HZ = 100.0 / 3.0  # /airship/pose, /target/pose: every 3rd 100 Hz step (≥ 30 Hz)
INPUT_RATE_HZ = 50.0  # /pilot/input at least this often (the RC frame rate)
SCENE_RATE_HZ = 1.0  # /scene: static shapes in moving frames, repeated for mid-file starts
FRAME_ID = "ned"
#: the Z-up frame Foxglove displays in: x north, y west, z up, origin on the hangar floor
#: below the NED origin; world = (x, -y, -z) of NED, the viser scene's axes (server/live/frames.py)
WORLD_FRAME = "world"
#: the rotation world → ned, π about x, as (x, y, z, w)
WORLD_TO_NED_Q = (1.0, 0.0, 0.0, 0.0)
#: the body frames (x forward, y right, z down) of the airship and of the target box,
#: origin at the nose point (the body origin, Eq. 5.13)
AIRSHIP_FRAME = "airship"
TARGET_FRAME = "target"
#: recorded floats keep 4 decimals of their SI unit (0.1 mm, 0.1 mrad, 0.1 mm/s, 0.1 mN): below
#: motion-capture noise, and the files are smaller than with full float precision (README)
DECIMALS = 4
_ROW_FIELDS = schemas.STATE_FIELDS + schemas.ERROR_FIELDS
_CHUNK_BYTES = 64 * 2**20  # chunks are closed by time, not by size
_STOP = object()

Opener = Callable[[Path], IO[bytes]]


def library_name() -> str:
    """The MCAP header ``library``: ``airship-studio <version>`` (DESIGN.md §4), the
    version of the code that writes (``server.__version__``), installed or not."""
    from server import __version__

    return f"airship-studio {__version__}"


def _stamp(log_time_ns: int) -> dict[str, int]:
    return {"sec": log_time_ns // 1_000_000_000, "nsec": log_time_ns % 1_000_000_000}


def _r(value: Any) -> float:
    """A recorded number: rounded to ``DECIMALS`` decimals of its SI unit.

    Quaternion components keep twice as many, so a yaw read back is exact to ~1e-8 rad.
    """
    return round(float(value), DECIMALS)


def _pose(x: float, y: float, z: float, q: tuple[float, float, float, float]) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": dict(zip("xyzw", (round(c, 2 * DECIMALS) for c in q), strict=True)),
    }


def encode_session_meta(session_meta: Mapping[str, Any], start_ns: int) -> dict[str, str]:
    """The ``airship_studio.session`` metadata record (string values; JSON for task, params).

    Requires ``task`` (spec dict), ``pilot`` and ``source`` (``pilot``/``learner``/
    ``controller``);
    ``sim_params`` (dict) and ``learner_id`` are optional; ``started_at`` is
    taken from ``start_ns`` (ISO 8601, UTC) unless given.
    """
    missing = [k for k in ("task", "pilot", "source") if k not in session_meta]
    if missing:
        raise ValueError(f"session_meta lacks {', '.join(missing)}")
    if session_meta["source"] not in ("pilot", "learner", "controller"):
        raise ValueError(
            "session_meta source must be 'pilot', 'learner' or 'controller', "
            f"not {session_meta['source']!r}"
        )
    started = datetime.fromtimestamp(start_ns / 1e9, tz=UTC).isoformat()
    out = {
        "task": json.dumps(session_meta["task"], sort_keys=True),
        "pilot": str(session_meta["pilot"]),
        "source": str(session_meta["source"]),
        "started_at": str(session_meta.get("started_at", started)),
        "start_ns": str(start_ns),
        "sim_params": json.dumps(
            session_meta.get("sim_params") or _default_params(), sort_keys=True
        ),
    }
    for key, value in session_meta.items():  # the rest (task_id, input, learner_id, ...)
        if key not in out and value is not None:
            out[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return out


def _default_params() -> dict[str, Any]:
    """``sim.AirshipParams()`` as a dict: what a flight without explicit params flies with."""
    from dataclasses import asdict

    from sim import AirshipParams

    return asdict(AirshipParams())


class McapOut:
    """An MCAP writer with the studio's header, schemas, channels and session metadata.

    Shared by the live recorder and by recovery, so both write the same layout.
    """

    def __init__(self, stream: IO[bytes], meta: dict[str, str]) -> None:
        self.stream = stream
        self.writer = Writer(stream, chunk_size=_CHUNK_BYTES, compression=CompressionType.ZSTD)
        self.writer.start(library=library_name())
        self.channels: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, (name, schema) in schemas.TOPICS.items():
            if name not in schema_ids:
                schema_ids[name] = self.writer.register_schema(
                    name=name, encoding=schemas.SCHEMA_ENCODING, data=schemas.schema_bytes(schema)
                )
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding=schemas.MESSAGE_ENCODING, schema_id=schema_ids[name]
            )
        self.writer.add_metadata(schemas.SESSION_METADATA, meta)

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """One message; ``data`` is the JSON payload."""
        self.writer.add_message(self.channels[topic], log_time_ns, data, log_time_ns)

    def close_chunk(self) -> None:
        """End the chunk in progress and flush it to the OS."""
        self.writer.flush()

    def finish(self, summary: dict[str, str]) -> None:
        """Write the ``airship_studio.summary`` metadata (:func:`summary_metadata`),
        the MCAP summary section and the closing magic."""
        self.writer.add_metadata(schemas.SUMMARY_METADATA, summary)
        self.writer.finish()
        self.stream.flush()


def summary_metadata(rows: list[list[float]]) -> dict[str, str]:
    """``duration_s``, ``return`` (Eq. 2.1) and ``state_samples`` of recorded state rows."""
    from server.recording.reader import recorded_return

    duration = (rows[-1][0] - rows[0][0]) if rows else 0.0
    return {
        "duration_s": repr(float(duration)),
        "return": repr(recorded_return(rows)),
        "state_samples": str(len(rows)),
    }


def _in_frame(stamp: dict[str, int], pose: dict[str, Any]) -> dict[str, Any]:
    """A foxglove.PoseInFrame message in the NED frame."""
    return {"timestamp": stamp, "frame_id": FRAME_ID, "pose": pose}


#: the compact JSON encoder of every message, made once (json.dumps builds one per call)
_ENCODER = json.JSONEncoder(separators=(",", ":"))


def _json(obj: Any) -> bytes:
    return _ENCODER.encode(obj).encode()


class SessionRecorder:
    """Records one flight session; see the module docstring.

    Use :meth:`start`; then :meth:`add` each FlightSample (server/live/flight.py) and
    :meth:`finish` once. ``error`` is ``None`` while recording works.
    """

    def __init__(
        self,
        folder: Path,
        recording_id: str,
        meta: dict[str, str],
        start_ns: int,
        chunk_interval_s: float,
        fsync_interval_s: float,
        wall_clock_chunks: bool,
        opener: Opener,
    ) -> None:
        self.recording_id = recording_id
        self.folder = folder
        self.start_ns = start_ns
        self.path = recording_path(folder, recording_id)
        self.part = part_path(folder, recording_id)
        self.error: str | None = None
        self._chunk_interval_s = chunk_interval_s
        self._fsync_interval_s = fsync_interval_s
        self._wall_clock_chunks = wall_clock_chunks
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._out: McapOut | None = None
        self._stream: IO[bytes] | None = None
        self._rows: list[list[float]] = []  # the recorded /airship/state values, for the return
        self._last_tick = {"state": -1, "pose": -1, "scene": -1}
        self._input_t = -math.inf  # sim time of the last /pilot/input message
        self._chunk_t = 0.0
        self._chunk_wall = time.monotonic()
        self._fsync_wall = time.monotonic()
        self._pending = False
        self._finished = False
        self._summary: dict[str, str] = {}  # summary_metadata of the rows, set by finish()
        try:
            self._stream = opener(self.part)
            self._out = McapOut(self._stream, meta)
            self._out.close_chunk()
            self._sync()
        except OSError as exc:
            self._fail(exc)
        self._thread = threading.Thread(
            target=self._run, name=f"recorder-{recording_id}", daemon=True
        )
        self._thread.start()

    @classmethod
    def start(
        cls,
        folder: str | os.PathLike[str],
        recording_id: str,
        session_meta: Mapping[str, Any],
        *,
        start_ns: int | None = None,
        chunk_interval_s: float = 0.5,
        fsync_interval_s: float = 1.0,
        wall_clock_chunks: bool = True,
        opener: Opener | None = None,
    ) -> SessionRecorder:
        """Open ``<folder>/<recording_id>.mcap.part`` and start the writer thread.

        The header, schemas, channels and session metadata are written and
        synced here, on the caller's thread, before the flight starts; from
        then on only the writer thread touches the file.

        ``start_ns``: session start, epoch ns (default: now; demos pass a fixed
        one so files are reproducible). ``wall_clock_chunks=False`` closes chunks
        by sim time only (headless runs faster than real time: the file then
        depends only on the flight, bit for bit). A bad id or incomplete ``session_meta``
        raise ``ValueError``; an unwritable folder does not raise but sets
        :attr:`error`, so the flight can go on.
        """
        validate_id(recording_id)
        if not (0 < chunk_interval_s <= 60 and 0 <= fsync_interval_s <= 60):
            raise ValueError(
                "chunk_interval_s must be in (0, 60] s and fsync_interval_s in [0, 60] s"
            )
        start = time.time_ns() if start_ns is None else int(start_ns)
        meta = encode_session_meta(session_meta, start)
        path = Path(folder)
        if recording_path(path, recording_id).exists():
            raise ValueError(f"recording {recording_id!r} already exists in {path}")
        return cls(path, recording_id, meta, start, chunk_interval_s, fsync_interval_s,
                   wall_clock_chunks, opener or _open_part)  # fmt: skip

    @classmethod
    def factory(
        cls, folder: str | os.PathLike[str]
    ) -> Callable[[str, dict[str, Any]], SessionRecorder]:
        """A ``RecorderFactory`` (server/live/flight.py):
        ``(recording_id, session_meta) → recorder``."""
        return lambda recording_id, session_meta: cls.start(folder, recording_id, session_meta)

    # -- the physics thread's side -------------------------------------------------
    def add(self, sample: Any) -> None:
        """Queue one FlightSample (O(1), never blocks; ignored after an error or finish)."""
        if self.error is None and not self._finished:
            self._queue.put(sample)

    def finish(self) -> dict[str, Any]:
        """Drain the queue, close the file and rename it; returns the summary.

        ``{"recording_id", "duration_s", "path", "return", "error"}``; after an
        error ``path`` is the unfinished ``.part`` file (recovered at next start).
        """
        if not self._finished:
            self._finished = True
            self._queue.put(_STOP)
            self._thread.join()
            self._summary = summary_metadata(self._rows)
            try:
                if self._out is not None and self.error is None:
                    self._out.finish(self._summary)
                    self._sync()
            except OSError as exc:
                self._fail(exc)
            finally:
                if self._stream is not None:
                    try:
                        self._stream.close()
                    except OSError as exc:
                        self._fail(exc)
            if self.error is None:
                os.replace(self.part, self.path)
        return {
            "recording_id": self.recording_id,
            "duration_s": float(self._summary["duration_s"]),
            "path": str(self.path if self.error is None else self.part),
            "return": float(self._summary["return"]),
            "error": self.error,
        }

    # -- the writer thread ---------------------------------------------------------
    def _run(self) -> None:
        while True:
            try:
                timeout = self._chunk_interval_s if self._wall_clock_chunks else None
                item = self._queue.get(timeout=timeout)
            except queue.Empty:
                item = None
            if item is _STOP:
                return
            if self.error is not None or self._out is None:
                continue
            try:
                if item is not None:
                    self._write_sample(item)
                self._maybe_close_chunk(None if item is None else float(item.t))
            except OSError as exc:
                self._fail(exc)

    def _write_sample(self, sample: Any) -> None:
        assert self._out is not None
        t = _r(sample.t)
        log_ns = self.start_ns + round(t * 1e9)
        stamp = _stamp(log_ns)
        state = sample.state
        pilot = sample.pilot
        state_due = self._tick("state", t, STATE_RATE_HZ)
        pose_due = self._tick("pose", t, POSE_RATE_HZ)
        if state_due or pose_due:
            values = {name: _r(getattr(state, name)) for name in schemas.STATE_FIELDS}
            for name in schemas.ERROR_FIELDS:
                values[name] = _r(getattr(sample.error, name))
            if sample.legs_to_go:
                values[schemas.LEGS_TO_GO] = _r(sample.legs_to_go)
        if state_due:
            self._out.write("/airship/state", log_ns, _json(values))
            self._rows.append(
                [values[k] for k in _ROW_FIELDS] + [values.get(schemas.LEGS_TO_GO, 0.0)]
            )
        if pose_due:
            q = euler_to_quaternion(values["phi"], values["theta"], values["psi"])
            pose = _pose(values["x"], values["y"], values["z"], q)
            self._out.write("/airship/pose", log_ns, _json(_in_frame(stamp, pose)))
            target = sample.target
            tq = euler_to_quaternion(0.0, 0.0, float(target.psi))
            tpose = _pose(_r(target.x), _r(target.y), _r(target.z), tq)
            self._out.write("/target/pose", log_ns, _json(_in_frame(stamp, tpose)))
            self._out.write("/tf", log_ns, _json(_transforms(stamp, pose, tpose)))
            if self._tick("scene", t, SCENE_RATE_HZ):
                self._out.write("/scene", log_ns, _json(_scene(stamp)))
        if getattr(pilot, "fresh", False) or t - self._input_t >= 1.0 / INPUT_RATE_HZ - 1e-6:
            self._input_t = t
            msg = {
                "t": t,
                "source": str(pilot.source),
                "pwm": [int(v) for v in pilot.pwm],
                "thrust_main_cmd": _r(pilot.thrust_main_cmd),
                "tilt_cmd": _r(pilot.tilt_cmd),
                "thrust_tail_cmd": _r(pilot.thrust_tail_cmd),
                "link_ok": bool(pilot.link_ok),
            }
            self._out.write("/pilot/input", log_ns, _json(msg))
        self._pending = True

    def _tick(self, channel: str, t: float, rate_hz: float) -> bool:
        """True once per period 1/rate_hz of sim time (the first sample always)."""
        k = math.floor(t * rate_hz + 1e-6)
        if k > self._last_tick[channel]:
            self._last_tick[channel] = k
            return True
        return False

    def _maybe_close_chunk(self, t: float | None) -> None:
        assert self._out is not None
        now = time.monotonic()
        due_sim = t is not None and t - self._chunk_t >= self._chunk_interval_s
        due_wall = self._wall_clock_chunks and now - self._chunk_wall >= self._chunk_interval_s
        if self._pending and (due_sim or due_wall):
            self._out.close_chunk()
            self._pending = False
            self._chunk_wall = now
            if t is not None:
                self._chunk_t = t
            if now - self._fsync_wall >= self._fsync_interval_s:
                self._sync()
                self._fsync_wall = now

    def _sync(self) -> None:
        if self._stream is not None:
            self._stream.flush()
            os.fsync(self._stream.fileno())

    def _fail(self, exc: OSError) -> None:
        if self.error is None:
            reason = exc.strerror or str(exc)
            self.error = (
                f"recording {self.recording_id} stopped: cannot write {self.part}: {reason}"
            )


def _open_part(path: Path) -> IO[bytes]:
    return open(path, "xb")


def _transform(
    stamp: dict[str, int], parent: str, child: str, pose: dict[str, Any]
) -> dict[str, Any]:
    """A foxglove.FrameTransform: the child frame's origin and axes in the parent frame,
    p_parent = R p_child + t."""
    return {"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": child,
            "translation": pose["position"], "rotation": pose["orientation"]}  # fmt: skip


def _transforms(
    stamp: dict[str, int], airship: dict[str, Any], target: dict[str, Any]
) -> dict[str, Any]:
    """The /tf foxglove.FrameTransforms: world → ned, ned → airship, ned → target.

    ``airship`` and ``target`` are their NED poses (as in /airship/pose, /target/pose);
    world → ned is constant and sent every time, so a seek anywhere finds the whole tree.
    """
    world = _pose(0.0, 0.0, 0.0, WORLD_TO_NED_Q)
    return {"transforms": [
        _transform(stamp, WORLD_FRAME, FRAME_ID, world),
        _transform(stamp, FRAME_ID, AIRSHIP_FRAME, airship),
        _transform(stamp, FRAME_ID, TARGET_FRAME, target),
    ]}  # fmt: skip


def _entity(stamp: dict[str, int], frame: str, eid: str, **primitives: Any) -> dict[str, Any]:
    """A foxglove.SceneEntity with every array the schema requires (empty unless given),
    frame-locked unless it is drawn in the world frame."""
    entity: dict[str, Any] = {
        "timestamp": stamp, "frame_id": frame, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame != WORLD_FRAME, "metadata": [],
    }  # fmt: skip
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):  # fmt: skip
        entity[kind] = primitives.pop(kind, [])
    if primitives:
        raise ValueError(f"not SceneEntity primitives: {', '.join(primitives)}")
    return entity


def _rgba(r: float, g: float, b: float, a: float) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _scene(stamp: dict[str, int]) -> dict[str, Any]:
    """A foxglove.SceneUpdate: the hull (ellipsoid) in the airship frame, the target box
    (cube) in the target frame, the hangar floor outline and a north label in the world frame.

    Sizes from ``sim``: the hull ``AirshipParams`` length × diameter (Table 5.1), the
    box ``BOX_SIZE_M`` (Ch. 5.3.1); the hangar floor the geofence's (``sim.hangar``), as in
    the studio's view. Both frames' origins are the nose point, so both shapes are centred
    L/2 behind it on their x axis.
    """
    from sim.hangar import HANGAR_HALF_WIDTH_M
    from sim.params import AirshipParams
    from sim.tasks import BOX_SIZE_M

    params = AirshipParams()
    length, diameter = float(params.length_m), float(params.diameter_m)
    behind = _pose(-length / 2, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0))
    hull = {"pose": behind, "size": {"x": length, "y": diameter, "z": diameter},
            "color": _rgba(0.85, 0.85, 0.9, 1.0)}  # fmt: skip
    box = {"pose": behind, "size": dict(zip("xyz", map(float, BOX_SIZE_M), strict=True)),
           "color": _rgba(0.2, 0.8, 0.3, 0.35)}  # fmt: skip
    half = HANGAR_HALF_WIDTH_M
    origin = _pose(0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0))
    outline = {
        "type": 1, "pose": origin, "thickness": 0.05, "scale_invariant": False,
        "points": [{"x": sx * half, "y": sy * half, "z": 0.0}
                   for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))],
        "color": _rgba(0.45, 0.5, 0.55, 1.0), "colors": [], "indices": [],
    }  # fmt: skip
    north = {
        "pose": _pose(half, 0.0, 0.1, (0.0, 0.0, 0.0, 1.0)), "billboard": True,
        "font_size": 0.8, "scale_invariant": False, "color": _rgba(0.2, 0.2, 0.25, 1.0),
        "text": "N (+x)",
    }  # fmt: skip
    return {
        "deletions": [],
        "entities": [
            _entity(stamp, AIRSHIP_FRAME, "airship", spheres=[hull]),
            _entity(stamp, TARGET_FRAME, "target", cubes=[box]),
            _entity(stamp, WORLD_FRAME, "hangar", lines=[outline], texts=[north]),
        ],
    }
