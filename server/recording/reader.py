"""read_recording: a studio MCAP recording → numpy arrays (ARCHITECTURE.md, recordings seam).

The file is read once, sequentially, with CRCs checked; it must be a complete
MCAP whose ``airship_studio.session`` metadata and channel schemas are the
studio's (DESIGN.md §4), otherwise :class:`RecordingError` names the problem.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from server.recording import schemas
from server.recording.writer import quaternion_yaw

#: topics a studio recording must have, with their schema (name from schemas.TOPICS)
REQUIRED_TOPICS = ("/airship/state", "/pilot/input", "/airship/pose", "/target/pose")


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


def state_rewards(state: np.ndarray, error: np.ndarray,
                  legs_to_go: np.ndarray | None = None) -> np.ndarray:
    """``sim.reward(err, state, legs_to_go)`` (the project's one reward function) at every
    sample; ``legs_to_go`` (N,) 1/s, a mission's progress term (0 when None)."""
    from sim.airship import AirshipState
    from sim.tasks import TaskError, reward

    legs = np.zeros(len(state)) if legs_to_go is None else np.asarray(legs_to_go, float)
    return np.array(
        [
            reward(TaskError(*map(float, e)), AirshipState(*map(float, s)), float(g))
            for s, e, g in zip(state, error, legs, strict=True)
        ],
        dtype=float,
    )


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


def iter_records(path: Path) -> Any:
    """Every record of the file in order, CRCs checked; damage → :class:`RecordingError`."""
    try:
        with open(path, "rb") as f:
            yield from StreamReader(f, validate_crcs=True).records
    except OSError:
        raise
    except (McapError, struct.error, ValueError, EOFError, KeyError) as exc:
        raise RecordingError(f"{Path(path).name} is damaged or not an MCAP file ({exc})") from exc
    except Exception as exc:  # zstd decompression errors have their own class
        if type(exc).__module__.startswith("zstandard") or "zstd" in type(exc).__name__.lower():
            raise RecordingError(f"{Path(path).name} has a damaged chunk ({exc})") from exc
        raise


def read_recording(path: str | Path) -> Recording:
    """Read a studio recording into arrays; :class:`RecordingError` if it is not one."""
    path = Path(path)
    session: dict[str, str] | None = None
    library = ""
    schema_by_id: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, list[int]] = {}
    state_rows: list[list[float]] = []
    summary: dict[str, str] | None = None
    inputs: list[dict[str, Any]] = []
    targets: list[tuple[int, dict[str, Any]]] = []
    complete = False
    for record in iter_records(path):
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise RecordingError(f"message on unknown channel {record.channel_id}")
            stats = counts.setdefault(record.channel_id, [0, record.log_time, record.log_time])
            stats[0] += 1
            stats[2] = record.log_time
            topic = channel.topic
            if topic == "/airship/state":
                state_rows.append(state_row(record.data))
            elif topic == "/pilot/input":
                inputs.append(_json(record.data, topic))
            elif topic == "/target/pose":
                targets.append((record.log_time, _json(record.data, topic)))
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
    if not complete:  # pragma: no cover - StreamReader raises before this
        raise RecordingError(f"{path.name} ends before its footer (truncated)")
    if session is None:
        raise RecordingError(
            f"{path.name} is not an Airship Studio recording: "
            f"no {schemas.SESSION_METADATA} metadata"
        )
    meta = decode_session_meta(session)
    _check_channels(channels)
    n_state = len(schemas.STATE_FIELDS)
    n_error = len(schemas.ERROR_FIELDS)
    rows = np.array(state_rows, dtype=float).reshape(-1, n_state + n_error + 1)
    state, error = rows[:, :n_state], rows[:, n_state:n_state + n_error]
    t = rows[:, 0].copy()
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
    msg = _json(data, "/airship/state")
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
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            found = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    except (McapError, struct.error, ValueError, EOFError, KeyError):
        return None
    if schemas.SESSION_METADATA not in found or schemas.SUMMARY_METADATA not in found:
        return None
    try:
        return decode_session_meta(found[schemas.SESSION_METADATA]), found[schemas.SUMMARY_METADATA]
    except RecordingError:
        return None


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
