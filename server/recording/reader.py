"""read_recording: a studio MCAP recording → numpy arrays (ARCHITECTURE.md, recordings seam).

The file is read once, sequentially, with CRCs checked; it must be a complete
MCAP whose ``airship_studio.session`` metadata and channel schemas are the
studio's (DESIGN.md §4), otherwise :class:`RecordingError` names the problem.
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from server.recording import schemas
from sim.flight_data import STATE_COLUMNS, quaternion_yaw, reward_rate

#: topics a studio recording must have, with their schema (name from schemas.TOPICS)
REQUIRED_TOPICS = ("/airship/state", "/pilot/input", "/airship/pose", "/target/pose")
#: the largest uncompressed chunk read, bytes (far above a studio chunk: one every 0.5 s)
MAX_CHUNK_BYTES = 256 * 2**20
#: the largest uncompressed / compressed size of a chunk (far above the studio's JSON)
MAX_CHUNK_RATIO = 1000


class RecordingError(ValueError):
    """The file is not a (complete, undamaged) Airship Studio recording."""


@dataclass(frozen=True)
class ChannelStats:
    """Message count and log_time span (epoch ns) of one topic."""

    topic: str
    schema: str
    count: int
    first_ns: int
    last_ns: int

    @property
    def rate_hz(self) -> float:
        """Mean message rate over the span (0 with fewer than two messages)."""
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass(frozen=True)
class Recording:
    """One flight, as arrays. SI units, NED frame (DESIGN.md §2).

    - ``t`` (N,) s since session start; ``state`` (N, 16) in AirshipState
      field order (``schemas.STATE_FIELDS``); ``error`` (N, 4) the task error
      (dx, dy, dz m in the heading frame, dpsi rad) at the same samples.
    - ``t_cmd`` (M,), ``cmd`` (M, 3) = (thrust_main_cmd N, tilt_cmd rad,
      thrust_tail_cmd N), ``pwm`` M tuples of µs as received, ``link_ok`` (M,).
    - ``t_target`` (K,), ``target`` (K, 4) = target box (x, y, z m, psi rad).
    - ``legs_to_go`` (N,) 1/s: a mission's progress term of the reward at the state
      samples (``sim.TaskRun.legs_to_go``; 0 for other tasks).
    - ``meta``: the session metadata, ``task`` and ``sim_params`` decoded from
      JSON, ``recovered`` a bool; ``undiscounted_return`` see :func:`flight_return`.
    """

    path: Path
    meta: dict[str, Any]
    library: str
    t: np.ndarray
    state: np.ndarray
    error: np.ndarray
    t_cmd: np.ndarray
    cmd: np.ndarray
    pwm: list[tuple[int, ...]]
    link_ok: np.ndarray
    t_target: np.ndarray
    target: np.ndarray
    channels: dict[str, ChannelStats]
    undiscounted_return: float
    legs_to_go: np.ndarray
    input_sources: tuple[str, ...] = field(default=())

    @property
    def task(self) -> dict[str, Any]:
        """The task spec (DESIGN.md §5) the flight was flown on."""
        return dict(self.meta["task"])

    def channel_summary(self) -> dict[str, dict[str, Any]]:
        """topic → ``{"schema", "count", "rate_hz"}``, sorted by topic."""
        return {
            topic: {"schema": c.schema, "count": c.count, "rate_hz": round(c.rate_hz, 3)}
            for topic, c in sorted(self.channels.items())
        }

    @property
    def duration_s(self) -> float:
        """Sim time from the first to the last state sample, s."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def flight_return(t: Sequence[float] | np.ndarray, rewards: Sequence[float] | np.ndarray) -> float:
    """Undiscounted return of a flight, R = Σ_i r_i · (t_{i+1} − t_i) (Eq. 2.1 with γ = 1).

    ``rewards`` are the reward rates (1/s) of ``sim.reward`` at the state
    samples ``t`` (s); the rectangle rule over the sample intervals.
    """
    t_arr = np.asarray(t, dtype=float)
    r_arr = np.asarray(rewards, dtype=float)
    if t_arr.shape != r_arr.shape:
        raise ValueError(f"t and rewards differ in shape: {t_arr.shape} vs {r_arr.shape}")
    if t_arr.size < 2:
        return 0.0
    return float(np.sum(r_arr[:-1] * np.diff(t_arr)))


def cumulative_return(t: np.ndarray, rewards: np.ndarray) -> np.ndarray:
    """R(t_i) = Σ_{j<i} r_j · (t_{j+1} − t_j) at each state sample (Eq. 2.1, γ = 1):
    0 at the first sample, :func:`flight_return` (to rounding) at the last."""
    t_arr, r_arr = np.asarray(t, dtype=float), np.asarray(rewards, dtype=float)
    if t_arr.shape != r_arr.shape:
        raise ValueError(f"t and rewards differ in shape: {t_arr.shape} vs {r_arr.shape}")
    return np.concatenate([[0.0], np.cumsum(r_arr[:-1] * np.diff(t_arr))])[: t_arr.size]


def state_rewards(
    state: np.ndarray, error: np.ndarray, legs_to_go: np.ndarray | None = None
) -> np.ndarray:
    """``sim.reward`` (the project's one reward rate, 1/s) at every sample: state rows
    (N, 16), error rows (N, 8), a mission's progress term ``legs_to_go`` (N,) (0 when
    None) → (N,)."""
    rates = np.asarray(reward_rate(state, error), dtype=float)
    return rates if legs_to_go is None else rates - np.asarray(legs_to_go, dtype=float)


def recorded_return(rows: Sequence[Sequence[float]] | np.ndarray) -> float:
    """The return of recorded /airship/state rows (STATE_FIELDS, ERROR_FIELDS, then
    ``legs_to_go`` values)."""
    arr = np.asarray(rows, dtype=float).reshape(-1, len(_STATE_AND_ERROR) + 1)
    n, m = len(schemas.STATE_FIELDS), len(_STATE_AND_ERROR)
    return flight_return(arr[:, 0], state_rewards(arr[:, :n], arr[:, n:m], arr[:, m]))


def decode_session_meta(data: dict[str, str]) -> dict[str, Any]:
    """The session metadata record, ``task`` and ``sim_params`` parsed, ``recovered`` a bool."""
    missing = [k for k in ("task", "pilot", "source", "started_at", "sim_params") if k not in data]
    if missing:
        raise RecordingError(f"session metadata lacks {', '.join(missing)}")
    meta: dict[str, Any] = dict(data)
    try:
        meta["task"] = json.loads(data["task"])
        meta["sim_params"] = json.loads(data["sim_params"])
    except json.JSONDecodeError as exc:
        raise RecordingError(f"session metadata task/sim_params is not JSON: {exc}") from exc
    if not isinstance(meta["task"], dict):
        raise RecordingError("session metadata task is not a task spec object")
    meta["recovered"] = data.get("recovered", "false") == "true"
    return meta


class _SizedFile:
    """A binary file that refuses any read asking for more bytes than remain in it,
    so a record's declared length never becomes an allocation beyond the file's size."""

    def __init__(self, f: io.BufferedReader, name: str) -> None:
        self._f = f
        self._name = name
        self.size = os.fstat(f.fileno()).st_size
        self._pos = f.tell()

    def read(self, n: int = -1) -> bytes:
        left = self.size - self._pos
        if n is None or n < 0:
            n = left
        if n > left:
            raise RecordingError(
                f"{self._name}: a record declares {n} bytes where {left} remain "
                "(truncated or crafted)"
            )
        data = self._f.read(n)
        self._pos += len(data)
        return data

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        self._pos = self._f.seek(offset, whence)
        return self._pos

    def tell(self) -> int:
        return self._pos

    def seekable(self) -> bool:
        return True


def _inflate(chunk: Chunk, name: str) -> bytes:
    """The chunk's records, decompressed into at most its declared ``uncompressed_size``
    bytes, which must be ≤ :data:`MAX_CHUNK_BYTES` and ≤ :data:`MAX_CHUNK_RATIO` × the
    compressed size, and must be exactly what the data holds."""
    n = chunk.uncompressed_size
    bound = min(MAX_CHUNK_BYTES, MAX_CHUNK_RATIO * max(len(chunk.data), 1))
    if n > bound:
        raise RecordingError(
            f"{name}: a chunk declares {n} bytes uncompressed from "
            f"{len(chunk.data)} compressed (at most {bound} are read)"
        )
    if chunk.compression == "zstd":
        import zstandard

        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as z:
            parts, got = [], 0
            while got <= n:
                part = z.read(n + 1 - got)
                if not part:
                    break
                parts.append(part)
                got += len(part)
        data = b"".join(parts)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=n + 1)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise RecordingError(
            f"{name}: a chunk uses unsupported compression "
            f"{chunk.compression!r} (zstd, lz4 or none)"
        )
    if len(data) != n:
        raise RecordingError(
            f"{name}: a chunk declares {n} bytes uncompressed but holds "
            f"{len(data)}{'+' if len(data) > n else ''}"
        )
    return data


_RECORD_HEAD = struct.Struct("<BQ")  # opcode, content length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size and CRC, compression length


def _chunk(content: bytes, name: str) -> Chunk:
    """A chunk record from its content; a field declaring more bytes than the record
    holds → :class:`RecordingError`."""
    if len(content) < _CHUNK_HEAD.size:
        raise RecordingError(f"{name}: a chunk record is too short (damaged)")
    start, end, size, crc, n_name = _CHUNK_HEAD.unpack_from(content)
    pos = _CHUNK_HEAD.size + n_name
    if pos + 8 > len(content):
        raise RecordingError(f"{name}: a chunk record is too short (damaged)")
    compression = content[_CHUNK_HEAD.size : pos].decode()
    (n_data,) = struct.unpack_from("<Q", content, pos)
    pos += 8
    if n_data > len(content) - pos:
        raise RecordingError(
            f"{name}: a record declares {n_data} bytes where {len(content) - pos} remain "
            "(truncated or crafted)"
        )
    return Chunk(
        compression=compression,
        data=content[pos : pos + n_data],
        message_end_time=end,
        message_start_time=start,
        uncompressed_crc=crc,
        uncompressed_size=size,
    )


#: a message as :func:`_records` yields it: (channel id, sequence, log time, publish
#: time, buffer, start, stop), its payload buffer[start:stop], sliced only when wanted
RawMessage = tuple[int, int, int, int, bytes, int, int]


def _raw_message(buf: bytes, pos: int, length: int, name: str) -> RawMessage:
    """The message record of content buf[pos : pos + length]: its header in one struct call."""
    if length < _MESSAGE_HEAD.size:
        raise RecordingError(f"{name}: a message record is too short (damaged)")
    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(buf, pos)
    return channel_id, sequence, log_time, publish_time, buf, pos + _MESSAGE_HEAD.size, pos + length


def _chunk_records(chunk: Chunk, data: bytes, name: str) -> Iterator[McapRecord | RawMessage]:
    """The records of a chunk's uncompressed ``data``, its CRC checked (what
    mcap's ``breakup_chunk`` yields: messages, channels, schemas; other opcodes
    skipped; messages as :data:`RawMessage`); a record that
    runs past the chunk's end → :class:`RecordingError`."""
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise RecordingError(f"{name}: a chunk fails its CRC check (damaged)")
    pos, end = 0, len(data)
    while pos < end:
        if end - pos < _RECORD_HEAD.size:
            raise RecordingError(f"{name}: a chunk ends inside a record header (damaged)")
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        pos += _RECORD_HEAD.size
        if length > end - pos:
            raise RecordingError(f"{name}: a record runs past the end of its chunk (damaged)")
        if opcode == Opcode.MESSAGE:
            yield _raw_message(data, pos, length, name)
        elif opcode in (Opcode.CHANNEL, Opcode.SCHEMA):
            stream = ReadDataStream(io.BytesIO(data[pos : pos + length]))
            yield Channel.read(stream) if opcode == Opcode.CHANNEL else Schema.read(stream)
        pos += length


#: the records of the data and summary sections by opcode (chunks and message indexes aside)
_RECORD_CLASSES: dict[int, Any] = {
    Opcode.ATTACHMENT: Attachment,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.CHANNEL: Channel,
    Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.DATA_END: DataEnd,
    Opcode.FOOTER: Footer,
    Opcode.HEADER: Header,
    Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex,
    Opcode.SCHEMA: Schema,
    Opcode.STATISTICS: Statistics,
    Opcode.SUMMARY_OFFSET: SummaryOffset,
}
_MAGIC = b"\x89MCAP0\r\n"


def iter_records(path: Path) -> Iterator[McapRecord]:
    """Every record of the file in order (what mcap's ``StreamReader`` yields, chunks
    opened), the chunk and data-section CRCs checked; damage → :class:`RecordingError`.
    No record or chunk may declare more than the file holds."""
    for record in _records(path):
        if isinstance(record, tuple):
            channel_id, sequence, log_time, publish_time, buf, start, stop = record
            yield Message(channel_id=channel_id, log_time=log_time, data=buf[start:stop],
                          publish_time=publish_time, sequence=sequence)  # fmt: skip
        else:
            yield record


def _records(path: Path) -> Iterator[McapRecord | RawMessage]:
    """:func:`iter_records` with messages as :data:`RawMessage`: the file read into
    memory once, its records sliced out of it (message headers by one struct call
    each, the other records by mcap's parsers)."""
    name = Path(path).name
    try:
        with open(path, "rb") as f:
            buf = f.read()
        if buf[: len(_MAGIC)] != _MAGIC:
            raise RecordingError(f"{name} is damaged or not an MCAP file (no MCAP magic)")
        pos, end = len(_MAGIC), len(buf)
        while True:
            if end - pos < _RECORD_HEAD.size:
                raise RecordingError(f"{name} ends before its footer (truncated)")
            start = pos
            opcode, length = _RECORD_HEAD.unpack_from(buf, pos)
            pos += _RECORD_HEAD.size
            if length > end:
                raise RecordingError(
                    f"{name} is damaged or not an MCAP file (a record declares {length} "
                    f"bytes, the file holds {end})"
                )
            if length > end - pos:
                raise RecordingError(
                    f"{name}: a record declares {length} bytes where {end - pos} remain "
                    "(truncated or crafted)"
                )
            content = buf[pos : pos + length]
            pos += length
            if opcode == Opcode.CHUNK:
                chunk = _chunk(content, name)
                yield from _chunk_records(chunk, _inflate(chunk, name), name)
                continue
            if opcode == Opcode.MESSAGE_INDEX:
                channel_id, size = struct.unpack_from("<HI", content)
                entries = list(struct.iter_unpack("<QQ", content[6 : 6 + size]))
                yield MessageIndex(channel_id, entries)
                continue
            if opcode == Opcode.MESSAGE:
                yield _raw_message(content, 0, length, name)
                continue
            cls = _RECORD_CLASSES.get(opcode)
            if cls is None:
                continue  # an unknown record: skipped, as the MCAP spec asks
            record = cls.read(ReadDataStream(io.BytesIO(content)))
            if isinstance(record, DataEnd) and record.data_section_crc not in (
                0,
                zlib.crc32(buf[:start]),
            ):
                raise RecordingError(f"{name}: the data section fails its CRC check (damaged)")
            yield record
            if isinstance(record, Footer):
                if buf[pos : pos + len(_MAGIC)] != _MAGIC:
                    raise RecordingError(f"{name} has no magic after its footer (damaged)")
                return
    except (OSError, RecordingError):
        raise
    except (McapError, struct.error, ValueError, EOFError, KeyError, UnicodeDecodeError) as exc:
        raise RecordingError(f"{name} is damaged or not an MCAP file ({exc})") from exc
    except Exception as exc:  # zstd and lz4 decompression errors have their own classes
        module = type(exc).__module__
        if module.startswith(("zstandard", "lz4")) or "zstd" in type(exc).__name__.lower():
            raise RecordingError(f"{name} has a damaged chunk ({exc})") from exc
        raise


def read_recording(path: str | Path) -> Recording:
    """Read a studio recording into arrays; :class:`RecordingError` if it is not one."""
    path = Path(path)
    session: dict[str, str] | None = None
    library = ""
    schema_by_id: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, list[int]] = {}
    state_data: list[bytes] = []
    summary: dict[str, str] | None = None
    input_data: list[bytes] = []
    target_data: list[bytes] = []
    target_ns: list[int] = []
    complete = False
    for record in _records(path):
        if isinstance(record, tuple):
            channel_id, _, log_time, _, buf, start, stop = record
            channel = channels.get(channel_id)
            if channel is None:
                raise RecordingError(f"message on unknown channel {channel_id}")
            stats = counts.setdefault(channel_id, [0, log_time, log_time])
            stats[0] += 1
            stats[2] = log_time
            topic = channel.topic
            if topic == "/airship/state":
                state_data.append(buf[start:stop])
            elif topic == "/pilot/input":
                input_data.append(buf[start:stop])
            elif topic == "/target/pose":
                target_data.append(buf[start:stop])
                target_ns.append(log_time)
        elif isinstance(record, Channel):
            if record.topic in schemas.TOPICS:
                _check_channel(record, schema_by_id.get(record.schema_id))
            channels[record.id] = record
        elif isinstance(record, Schema):
            schema_by_id[record.id] = record
        elif isinstance(record, Metadata) and record.name == schemas.SESSION_METADATA:
            session = dict(record.metadata)
        elif isinstance(record, Metadata) and record.name == schemas.SUMMARY_METADATA:
            summary = dict(record.metadata)
        elif isinstance(record, Header):
            library = record.library
        elif isinstance(record, Footer):
            complete = True
    if not complete:  # pragma: no cover - iter_records raises before this
        raise RecordingError(f"{path.name} ends before its footer (truncated)")
    if session is None:
        raise RecordingError(
            f"{path.name} is not an Airship Studio recording: "
            f"no {schemas.SESSION_METADATA} metadata"
        )
    meta = decode_session_meta(session)
    _check_channels(channels)
    state_rows = [_state_values(m) for m in _json_many(state_data, "/airship/state")]
    inputs = _json_many(input_data, "/pilot/input")
    targets = list(zip(target_ns, _json_many(target_data, "/target/pose"), strict=True))
    n_state = len(schemas.STATE_FIELDS)
    n_error = len(schemas.ERROR_FIELDS)
    rows = np.array(state_rows, dtype=float).reshape(-1, n_state + n_error + 1)
    state, error = rows[:, :n_state], rows[:, n_state : n_state + n_error]
    t = STATE_COLUMNS(state, "t").copy()
    try:
        cmd = np.array([[float(m[k]) for k in schemas.COMMAND_FIELDS] for m in inputs], dtype=float)
        t_cmd = np.array([float(m["t"]) for m in inputs], dtype=float)
        pwm = [tuple(int(v) for v in m["pwm"]) for m in inputs]
        link_ok = np.array([bool(m["link_ok"]) for m in inputs], dtype=bool)
        sources = tuple(sorted({str(m["source"]) for m in inputs}))
        start_ns = int(meta.get("start_ns", targets[0][0] if targets else 0))
        t_target = np.array([(ns - start_ns) / 1e9 for ns, _ in targets], dtype=float)
        target = np.array([_target_row(m) for _, m in targets], dtype=float).reshape(-1, 4)
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"a /pilot/input or /target/pose message is malformed: {exc}") from exc
    channel_stats = {
        channels[cid].topic: ChannelStats(
            channels[cid].topic, schema_by_id[channels[cid].schema_id].name, c[0], c[1], c[2]
        )
        for cid, c in counts.items()
    }
    return Recording(
        path=path,
        meta=meta,
        library=library,
        t=t,
        state=state,
        error=error,
        t_cmd=t_cmd,
        cmd=cmd.reshape(-1, 3),
        pwm=pwm,
        link_ok=link_ok,
        t_target=t_target,
        target=target,
        channels=channel_stats,
        undiscounted_return=_checked_return(rows, summary),
        legs_to_go=rows[:, -1].copy(),
        input_sources=sources,
    )


_STATE_AND_ERROR = schemas.STATE_FIELDS + schemas.ERROR_FIELDS


def state_row(data: bytes) -> list[float]:
    """One /airship/state message → its STATE_FIELDS, ERROR_FIELDS and ``legs_to_go``
    values (0 when the message has none)."""
    return _state_values(_json(data, "/airship/state"))


def _state_values(msg: dict[str, Any]) -> list[float]:
    """:func:`state_row` of a decoded /airship/state message."""
    try:
        return [float(msg[k]) for k in _STATE_AND_ERROR] + [float(msg.get(schemas.LEGS_TO_GO, 0))]
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"/airship/state message lacks a number field: {exc}") from exc


def _checked_return(rows: np.ndarray, summary: dict[str, str] | None) -> float:
    """The return of the state rows; it must agree with the file's summary record."""
    value = recorded_return(rows)
    if summary is not None:
        try:
            claimed = float(summary["return"])
            samples = int(summary["state_samples"])
        except (KeyError, ValueError) as exc:
            raise RecordingError(
                f"{schemas.SUMMARY_METADATA} metadata is malformed: {exc}"
            ) from exc
        if samples != len(rows) or not math.isclose(claimed, value, rel_tol=1e-9, abs_tol=1e-9):
            raise RecordingError(
                f"{schemas.SUMMARY_METADATA} metadata (return {claimed}, {samples} samples) "
                f"does not match the messages (return {value}, {len(rows)} samples)"
            )
    return value


def read_summary(path: str | Path) -> tuple[dict[str, Any], dict[str, str]] | None:
    """The session and summary metadata from the file's index, without reading the
    messages; ``None`` when the file has no summary record or no usable index."""
    from mcap.reader import SeekingReader

    name = Path(path).name
    try:
        with open(path, "rb") as f:
            sized = _SizedFile(f, name)
            reader = SeekingReader(sized, record_size_limit=sized.size)  # type: ignore[arg-type]
            summary = reader.get_summary()
            if summary is None or not _chunks_match_index(sized, summary.chunk_indexes):
                return None  # no usable index: the caller reads the messages
            found = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except (McapError, struct.error, ValueError, EOFError, KeyError, UnicodeDecodeError):
        return None
    if schemas.SESSION_METADATA not in found or schemas.SUMMARY_METADATA not in found:
        return None
    try:
        return decode_session_meta(found[schemas.SESSION_METADATA]), found[schemas.SUMMARY_METADATA]
    except RecordingError:
        return None


def _chunks_match_index(f: _SizedFile, indexes: list[ChunkIndex]) -> bool:
    """Every chunk record's header agrees with its index entry and within the limits of
    :func:`_inflate` (a few bytes read per chunk: the listing trusts no index blindly)."""
    head = struct.Struct("<BQQQQII")  # opcode, length, start, end, size, crc, compression
    for index in indexes:
        if index.uncompressed_size > min(
            MAX_CHUNK_BYTES, MAX_CHUNK_RATIO * max(index.compressed_size, 1)
        ):
            return False
        f.seek(index.chunk_start_offset)
        opcode, length, _, _, size, _, clen = head.unpack(f.read(head.size))
        f.seek(clen, io.SEEK_CUR)
        (records_length,) = struct.unpack("<Q", f.read(8))
        if (opcode, length + 9, size, records_length) != (
            Opcode.CHUNK,
            index.chunk_length,
            index.uncompressed_size,
            index.compressed_size,
        ):
            return False
    return True


def _json_many(data: list[bytes], topic: str) -> list[dict[str, Any]]:
    """The messages ``data`` of one topic decoded as :func:`_json` does, in one
    ``json.loads`` of them joined into an array; unless that gives one JSON
    object per message, each is decoded on its own (and the first bad one named)."""
    try:
        msgs = json.loads(b"[" + b",".join(data) + b"]")
    except (json.JSONDecodeError, UnicodeDecodeError):
        msgs = None
    if (
        not isinstance(msgs, list)
        or len(msgs) != len(data)
        or not all(isinstance(m, dict) for m in msgs)
    ):
        msgs = [_json(d, topic) for d in data]
    return msgs


def _json(data: bytes, topic: str) -> dict[str, Any]:
    try:
        msg = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RecordingError(f"a {topic} message is not JSON: {exc}") from exc
    if not isinstance(msg, dict):
        raise RecordingError(f"a {topic} message is not a JSON object")
    return msg


def _target_row(msg: dict[str, Any]) -> tuple[float, float, float, float]:
    p, q = msg["pose"]["position"], msg["pose"]["orientation"]
    yaw = quaternion_yaw(float(q["x"]), float(q["y"]), float(q["z"]), float(q["w"]))
    return float(p["x"]), float(p["y"]), float(p["z"]), yaw


def _check_channel(channel: Channel, schema: Schema | None) -> None:
    """A studio topic must carry its studio schema (name, jsonschema) and json messages."""
    expected = schemas.TOPICS[channel.topic][0]
    if (
        schema is None
        or schema.name != expected
        or schema.encoding != schemas.SCHEMA_ENCODING
        or channel.message_encoding != schemas.MESSAGE_ENCODING
    ):
        found = "none" if schema is None else f"{schema.name!r} ({schema.encoding})"
        raise RecordingError(
            f"{channel.topic} has schema {found} / encoding {channel.message_encoding!r}; "
            f"expected {expected!r} (jsonschema) / 'json'"
        )


def _check_channels(channels: dict[int, Channel]) -> None:
    topics = {c.topic for c in channels.values()}
    for topic in REQUIRED_TOPICS:
        if topic not in topics:
            raise RecordingError(f"not an Airship Studio recording: no {topic} channel")
