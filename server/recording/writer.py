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
import struct
import threading
import time
import zlib
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from operator import attrgetter
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from server.recording import encode, schemas
from server.recording.store import part_path, recording_path, validate_id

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
_STOP = object()

Opener = Callable[[Path], IO[bytes]]


def library_name() -> str:
    """The MCAP header ``library``: ``airship-studio <version>`` (DESIGN.md §4), the
    version of the code that writes (``server.__version__``), installed or not."""
    from server import __version__

    return f"airship-studio {__version__}"


def _stamp(log_time_ns: int) -> dict[str, int]:
    return {"sec": log_time_ns // 1_000_000_000, "nsec": log_time_ns % 1_000_000_000}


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

    Shared by the live recorder and by recovery, so both write the same layout: the
    header and the session metadata, then zstd chunks of message records (the first
    one opens with the schema and channel records), each followed by its message
    indexes; :meth:`finish` writes the summary section (schemas, channels, statistics,
    chunk and metadata indexes, their offsets) and the footer, as the MCAP spec lays
    them out. Messages come one at a time (:meth:`write`) or as records encoded
    elsewhere (:meth:`add_records`, ``server.recording.encode``).
    """

    def __init__(self, stream: IO[bytes], meta: dict[str, str]) -> None:
        self.stream = stream
        self._offset = 0  # bytes written so far: the offsets of the indexes
        self.channels: dict[str, int] = {}
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        schema_ids: dict[str, int] = {}
        head = [Header(profile="", library=library_name())]
        for topic, (name, schema) in schemas.TOPICS.items():
            if name not in schema_ids:
                schema_ids[name] = len(self._schemas) + 1
                self._schemas.append(
                    Schema(
                        schema_ids[name],
                        schemas.schema_bytes(schema),
                        schemas.SCHEMA_ENCODING,
                        name,
                    )  # fmt: skip
                )
            channel = Channel(len(self._channels) + 1, topic, schemas.MESSAGE_ENCODING, {},
                              schema_ids[name])  # fmt: skip
            self._channels.append(channel)
            self.channels[topic] = channel.id
        self._metadata_indexes: list[MetadataIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._put(_MAGIC + _records(head))
        # the session first: a file cut anywhere after it is still a studio session
        self.add_metadata(schemas.SESSION_METADATA, meta)
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts = dict.fromkeys(self.channels.values(), 0)
        self._start_ns: int | None = None
        self._end_ns = 0
        #: the records of the chunk in progress: the first one opens with the schemas and
        #: channels (compressed with it; a chunk is written once it has messages)
        self._chunk = bytearray(_records(self._schemas + self._channels))
        self._index: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # its messages

    def _put(self, data: bytes | bytearray) -> None:
        self.stream.write(data)
        self._offset += len(data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record (and its index) in the data section."""
        record = _records([Metadata(name, data)])
        self._metadata_indexes.append(MetadataIndex(self._offset, len(record), name))
        self._put(record)

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """An attachment record (and its index) in the data section (times 0)."""
        record = _records([Attachment(0, 0, name, media_type, data)])
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._offset, length=len(record), create_time=0, log_time=0,
            data_size=len(data), name=name, media_type=media_type,
        ))  # fmt: skip
        self._put(record)

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """One message; ``data`` is the JSON payload."""
        record = _MESSAGE.pack(0x05, len(data) + 22, self.channels[topic], 0,
                               log_time_ns, log_time_ns) + data  # fmt: skip
        one = np.zeros(1, dtype=np.int64)
        self.add_records(record, one + self.channels[topic], one + log_time_ns, one)

    def add_records(
        self, data: bytes, channel: np.ndarray, log_ns: np.ndarray, offset: np.ndarray
    ) -> None:
        """Message records ``data`` into the chunk in progress: the channel id, log_time
        (ns) and offset in ``data`` of each."""
        if len(channel) == 0:
            return
        self._index.append((channel.copy(), log_ns.copy(), offset + len(self._chunk)))
        self._chunk += data
        first, last = int(log_ns.min()), int(log_ns.max())
        self._start_ns = first if self._start_ns is None else min(self._start_ns, first)
        self._end_ns = max(self._end_ns, last)
        for cid, count in enumerate(np.bincount(channel).tolist()):
            if count:
                self._counts[cid] += count
        if len(self._chunk) > _CHUNK_BYTES:  # e.g. recovery's one pass over a long flight
            self.close_chunk()

    def close_chunk(self) -> None:
        """End the chunk in progress (none without messages) and flush it to the OS."""
        if self._index:
            channel, log_ns, offset = (
                np.concatenate(parts) for parts in zip(*self._index, strict=True)
            )
            records = bytes(self._chunk)
            compressed = zstandard.compress(records)
            chunk = _records([Chunk(
                compression="zstd", data=compressed, message_start_time=int(log_ns.min()),
                message_end_time=int(log_ns.max()), uncompressed_crc=zlib.crc32(records),
                uncompressed_size=len(records),
            )])  # fmt: skip
            start = self._offset
            index = ChunkIndex(
                message_start_time=int(log_ns.min()), message_end_time=int(log_ns.max()),
                chunk_start_offset=start, chunk_length=len(chunk), message_index_offsets={},
                message_index_length=0, compression="zstd", compressed_size=len(compressed),
                uncompressed_size=len(records),
            )  # fmt: skip
            out = np.empty(16 * len(channel) + 15 * len(self.channels), dtype=np.uint8)
            size, where = encode.message_indexes(channel, log_ns, offset, start + len(chunk), out)
            index.message_index_offsets = {
                cid: int(at) for cid, at in enumerate(where.tolist()) if at >= 0
            }
            index.message_index_length = size
            self._put(chunk + out[:size].tobytes())
            self._chunk_indexes.append(index)
            self._chunk = bytearray()
            self._index = []
        self.stream.flush()

    def finish(self, summary: dict[str, str]) -> None:
        """Write the ``airship_studio.summary`` metadata (:func:`summary_metadata`),
        the MCAP summary section and the closing magic."""
        self.close_chunk()
        self.add_metadata(schemas.SUMMARY_METADATA, summary)
        self._put(_records([DataEnd(0)]))
        start = self._offset
        statistics = Statistics(
            attachment_count=len(self._attachment_indexes), channel_count=len(self._channels),
            channel_message_counts={c: n for c, n in self._counts.items() if n},
            chunk_count=len(self._chunk_indexes), message_count=sum(self._counts.values()),
            message_end_time=self._end_ns, message_start_time=self._start_ns or 0,
            metadata_count=len(self._metadata_indexes), schema_count=len(self._schemas),
        )  # fmt: skip
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]  # fmt: skip
        section = bytearray()
        offsets = []
        for opcode, group in groups:
            if group:
                data = _records(group)
                offsets.append(SummaryOffset(opcode, start + len(section), len(data)))
                section += data
        offset_start = start + len(section)
        section += _records(offsets)
        footer_head = _FOOTER_HEAD.pack(Opcode.FOOTER, 20, start, offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(section))
        self._put(section + footer_head + struct.pack("<I", crc) + _MAGIC)
        self.stream.flush()


_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_BYTES = 64 * 2**20  # a chunk that grows past this is closed (they close by time first)
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log and publish time
_FOOTER_HEAD = struct.Struct("<BQQQ")  # opcode, length, summary start, summary offsets start


def _records(records: list[Any]) -> bytes:
    """mcap's records serialised one after the other."""
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return bytes(builder.end())


def summary_metadata(rows: list[list[float]] | np.ndarray) -> dict[str, str]:
    """``duration_s``, ``return`` (Eq. 2.1) and ``state_samples`` of recorded state rows."""
    from server.recording.reader import recorded_return

    duration = (rows[-1][0] - rows[0][0]) if len(rows) else 0.0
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


#: the topic of each message kind of ``server.recording.encode`` (its kind order)
_KIND_TOPICS = ("/airship/state", "/airship/state", "/airship/pose", "/target/pose", "/tf",
                "/scene", "/pilot/input")  # fmt: skip
#: state, pose, scene and least input rates (Hz), as ``encode.encode_steps`` reads them
_RATES = np.array([STATE_RATE_HZ, POSE_RATE_HZ, SCENE_RATE_HZ, INPUT_RATE_HZ])
_state_fields = attrgetter(*schemas.STATE_FIELDS)
_error_fields = attrgetter(*schemas.ERROR_FIELDS)


def _marked(obj: Any, markers: dict[str, str]) -> str:
    """The compact JSON of ``obj`` with each sentinel number's text replaced by its
    ``encode`` marker: a template made by the same builders as the messages."""
    text = _ENCODER.encode(obj)
    for sentinel, marker in markers.items():
        assert sentinel in text, sentinel
        text = text.replace(sentinel, marker)
    return text


def _message_templates() -> tuple[np.ndarray, ...]:
    """The templates of the state (without and with ``legs_to_go``), pose, target pose,
    /tf and /scene messages (``encode``'s kinds), from this module's message builders."""
    f4, f8, i = "\x01", "\x02", "\x03"
    stamp = {"sec": 7000000001, "nsec": 7000000002}
    stamp_marks = {"7000000001": i, "7000000002": i}
    fields = schemas.STATE_FIELDS + schemas.ERROR_FIELDS
    state = "{" + ",".join(f'"{k}":{f4}' for k in fields) + "}"
    legs = state[:-1] + f',"{schemas.LEGS_TO_GO}":{f4}' + "}"
    pose = _pose(90001.5, 90002.5, 90003.5, (80001.5, 80002.5, 80003.5, 80004.5))
    target = _pose(90011.5, 90012.5, 90013.5, (80011.5, 80012.5, 80013.5, 80014.5))
    marks = {f"9000{k}.5": f4 for k in (1, 2, 3)} | {f"8000{k}.5": f8 for k in (1, 2, 3, 4)}
    target_marks = {f"9001{k}.5": f4 for k in (1, 2, 3)}
    target_marks |= {f"8001{k}.5": f8 for k in (1, 2, 3, 4)}
    texts = (
        state,
        legs,
        _marked(_in_frame(stamp, pose), stamp_marks | marks),
        _marked(_in_frame(stamp, target), stamp_marks | target_marks),
        _marked(_transforms(stamp, pose, target), stamp_marks | marks | target_marks),
        _marked(_scene(stamp), stamp_marks),
    )
    return tuple(encode.template(text) for text in texts)


def _input_template(source: str, width: int) -> str:
    """The /pilot/input template of a source name and ``width`` pwm values."""
    pwm = ",".join(["\x03"] * width)
    return (f'{{"t":\x01,"source":{json.dumps(source)},"pwm":[{pwm}],"thrust_main_cmd":\x01,'
            '"tilt_cmd":\x01,"thrust_tail_cmd":\x01,"link_ok":\x04}')  # fmt: skip


def _step_bytes(templates: tuple[np.ndarray, ...]) -> int:
    """An upper bound of one step's encoded bytes: every message, each number at 40
    characters (``encode``'s numbers are below 1e11), record headers of 31 bytes."""
    return sum(len(t) + 31 + 40 * int(np.count_nonzero((t > 0) & (t < 5))) for t in templates)


def _sample_rows(sample: Any) -> tuple[Any, ...]:
    """One FlightSample as the encoder's state, error, legs_to_go, target and pilot rows."""
    pilot = sample.pilot
    t = sample.target
    return (
        _state_fields(sample.state), _error_fields(sample.error), sample.legs_to_go,
        (t.x, t.y, t.z, t.psi),
        (*pilot.pwm, pilot.thrust_main_cmd, pilot.tilt_cmd, pilot.thrust_tail_cmd,
         float(bool(pilot.fresh)), float(bool(pilot.link_ok))),
    )  # fmt: skip


def _pilot_rows(pilot: Any, n: int) -> np.ndarray:
    """A block's pilot rows: its held input at each of ``n`` steps, ``fresh`` on the first."""
    row = [*pilot.pwm, pilot.thrust_main_cmd, pilot.tilt_cmd, pilot.thrust_tail_cmd, 0.0,
           float(bool(pilot.link_ok))]  # fmt: skip
    rows = np.empty((n, len(row)))
    rows[:] = row
    rows[0, -2] = float(bool(pilot.fresh))
    return rows


#: a run of steps for the encoder: states, errors, legs_to_go, target ((0, 4): from the
#: errors), pilot rows, the source's name
Batch = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]
_NO_TARGET = np.empty((0, 4))


def _batches(items: list[Any]) -> list[Batch]:
    """Queued samples and blocks as runs of steps of one kind (samples or blocks), one
    source and one pwm width."""
    out: list[Batch] = []
    run: list[Any] = []
    key: tuple[str, int, bool] | None = None

    def close() -> None:
        if not run or key is None:
            return
        if key[2]:  # blocks: (states, errors, legs_to_go, pilot)
            states = np.concatenate([b[0] for b in run])
            errors = np.concatenate([b[1] for b in run])
            legs = np.concatenate([b[2] for b in run])
            pilots = np.concatenate([_pilot_rows(b[3], len(b[0])) for b in run])
            out.append((states, errors, legs, _NO_TARGET, pilots, key[0]))
        else:
            states, errors, legs, target, pilots = (
                np.array(c, dtype=np.float64) for c in zip(*map(_sample_rows, run), strict=True)
            )
            out.append((states, errors, legs, target, pilots, key[0]))
        run.clear()

    for item in items:
        block = isinstance(item, tuple)
        pilot = item[3] if block else item.pilot
        now = (str(pilot.source), len(pilot.pwm), block)
        if now != key:
            close()
            key = now
        run.append(item)
    close()
    return out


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
        #: the recorded /airship/state values (their 25 numbers), for the return
        self._rows: list[np.ndarray] = []
        #: the encoder's last state, pose and scene periods and the last /pilot/input time
        self._ticks = np.array([-1.0, -1.0, -1.0, -math.inf])
        #: per (source, pwm width): the message templates and their step's byte bound
        self._templates: dict[tuple[str, int], tuple[tuple[np.ndarray, ...], int]] = {}
        #: blocks not queued yet: held to the sim-time chunk boundary (headless flights),
        #: where the writer closes the chunk they make (one wake-up of the writer a chunk);
        #: ``_held_t`` the step where the last chunk ended (``_write_batch``'s rule)
        self._held: list[Any] = []
        self._held_t = 0.0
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
            self._channel_ids = np.array(
                [self._out.channels[topic] for topic in _KIND_TOPICS], dtype=np.int64
            )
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

    @classmethod
    def warm_up(cls, sample: Any, session_meta: Mapping[str, Any]) -> str | None:
        """Record ``sample`` (a FlightSample) once as a sample and once as a one-step block
        to a throwaway folder, then delete it: the writer's compiled kernels (``encode``)
        are compiled, or loaded from numba's cache, here rather than by the first real
        recording's writer thread, whose compiling would hold the GIL from the physics.
        Returns why it could not write (the first recording then compiles them), or None."""
        import tempfile

        state = np.array([_state_fields(sample.state)], dtype=np.float64)
        error = np.array([_error_fields(sample.error)], dtype=np.float64)
        legs = np.array([sample.legs_to_go], dtype=np.float64)
        try:
            with tempfile.TemporaryDirectory(prefix="warm-up-") as folder:
                recorder = cls.start(folder, "warm-up", session_meta)
                recorder.add(sample)
                recorder.add_block(state, error, legs, sample.pilot)
                return recorder.finish()["error"]  # type: ignore[no-any-return]
        except OSError as exc:
            return f"cannot write a throwaway recording: {exc}"

    # -- the physics thread's side -------------------------------------------------
    def add(self, sample: Any) -> None:
        """Queue one FlightSample (O(1), never blocks; ignored after an error or finish)."""
        if self.error is None and not self._finished:
            self._release()
            self._queue.put(sample)

    def add_block(
        self, states: np.ndarray, errors: np.ndarray, legs_to_go: np.ndarray, pilot: Any
    ) -> None:
        """Queue the steps of a block flown with one held input (O(1), never blocks): the
        AirshipState rows (n, 16), TaskError rows (n, 8) and ``legs_to_go`` (n,) after
        each step, the ``PilotInput`` applied (``fresh`` on the first step only); as
        ``n`` :meth:`add` calls of those samples. With sim-time chunks the blocks are
        queued once they reach the end of a chunk (nothing is written before it closes)."""
        if self.error is None and not self._finished:
            self._held.append((states, errors, legs_to_go, pilot))
            if self._wall_clock_chunks:
                self._release()
                return
            t, interval = states[:, 0], self._chunk_interval_s
            if t[-1] - self._held_t >= interval:  # a chunk ends in this block: the writer's rule
                while t[-1] - self._held_t >= interval:
                    self._held_t = float(t[np.argmax(t - self._held_t >= interval)])
                self._release()

    def _release(self) -> None:
        """Queue the held blocks."""
        for block in self._held:
            self._queue.put(block)
        self._held.clear()

    def finish(self) -> dict[str, Any]:
        """Drain the queue, close the file and rename it; returns the summary.

        ``{"recording_id", "duration_s", "path", "return", "error"}``; after an
        error ``path`` is the unfinished ``.part`` file (recovered at next start).
        """
        if not self._finished:
            self._release()
            self._finished = True
            self._queue.put(_STOP)
            self._thread.join()
            rows = np.concatenate(self._rows) if self._rows else np.empty((0, 25))
            self._summary = summary_metadata(rows)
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
                items = [self._queue.get(timeout=timeout)]
            except queue.Empty:
                items = []
            while items and items[-1] is not _STOP and len(items) < 1000:
                try:  # what else is waiting: encoded together
                    items.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            stop = bool(items) and items[-1] is _STOP
            if stop:
                items.pop()
            if self.error is None and self._out is not None:
                try:
                    for batch in _batches(items):
                        self._write_batch(*batch)
                    if not items:
                        self._maybe_close_chunk(None)
                except OSError as exc:
                    self._fail(exc)
                except ValueError as exc:  # a number the encoder cannot write
                    self._fail(OSError(str(exc)))
            if stop:
                return

    def _write_batch(
        self,
        states: np.ndarray,
        errors: np.ndarray,
        legs: np.ndarray,
        target: np.ndarray,
        pilot: np.ndarray,
        source: str,
    ) -> None:
        """The messages of a :data:`Batch` of steps, a chunk closed after each step where
        one is due (as after every step: ``_maybe_close_chunk``)."""
        assert self._out is not None
        width = pilot.shape[1] - 5
        entry = self._templates.get((source, width))
        if entry is None:
            made = (*_TEMPLATES, encode.template(_input_template(source, width)))
            entry = self._templates[(source, width)] = (made, _step_bytes(made))
        templates, step_bytes = entry
        start = 0
        n = states.shape[0]
        while start < n:
            # the step after which the sim-time chunk interval is up (or the last)
            due = np.flatnonzero(states[start:, 0] - self._chunk_t >= self._chunk_interval_s)
            stop = start + int(due[0]) + 1 if due.size else n
            part = slice(start, stop)
            size = stop - start
            buf = np.empty(size * step_bytes, dtype=np.uint8)
            channel, log_ns, offset = (np.empty(6 * size, dtype=np.int64) for _ in range(3))
            rows = np.empty((size, 25))
            end, m, r = encode.encode_steps(
                states[part], errors[part], legs[part], target[part], pilot[part],
                self.start_ns, _RATES, self._ticks, templates, self._channel_ids, buf,
                channel, log_ns, offset, rows,
            )  # fmt: skip
            self._out.add_records(buf[:end].tobytes(), channel[:m], log_ns[:m], offset[:m])
            if r:
                self._rows.append(rows[:r])
            self._pending = True
            self._maybe_close_chunk(float(states[stop - 1, 0]))
            start = stop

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


_TEMPLATES = _message_templates()
