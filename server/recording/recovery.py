"""Crash recovery: leftover ``<id>.mcap.part`` files → valid ``<id>.mcap`` (DESIGN.md §4).

A recorder killed without warning leaves a ``.part`` file that ends in the
middle of a chunk. Recovery reads it sequentially up to the last complete,
CRC-valid chunk, writes those messages into a fresh MCAP with the same
session metadata plus ``recovered = "true"`` and a summary record of what was
kept, and removes the ``.part``.
A ``.part`` without session metadata (killed before its first chunk) holds no
flight and is renamed to ``<id>.mcap.damaged``; so is one that cannot be read
at all (garbage, a crafted record): it is logged and the studio starts.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Metadata

from server.recording import schemas
from server.recording.reader import RecordingError, decode_session_meta, iter_records, state_row
from server.recording.store import ID_PATTERN, PART_SUFFIX, UPLOAD_SUFFIX, recording_path
from server.recording.writer import McapOut, summary_metadata


@dataclass(frozen=True)
class Recovered:
    """What recovery did with one ``.part`` file."""

    recording_id: str
    path: Path | None  # the recovered .mcap, None when nothing could be kept
    messages: int
    last_log_time_ns: int | None
    note: str


def recover_part(part: Path) -> Recovered:
    """Recover one ``<id>.mcap.part`` file (see the module docstring)."""
    part = Path(part)
    recording_id = part.name[: -len(PART_SUFFIX)]
    channels: dict[int, Channel] = {}
    session: dict[str, str] | None = None
    messages: list[tuple[str, int, bytes]] = []
    state_rows: list[list[float]] = []
    note = "complete"
    try:
        for record in iter_records(part):
            if isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is not None and channel.topic in schemas.TOPICS:
                    if channel.topic == "/airship/state":  # a malformed one cuts the file
                        state_rows.append(state_row(record.data))
                    messages.append((channel.topic, record.log_time, record.data))
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Metadata) and record.name == schemas.SESSION_METADATA:
                session = dict(record.metadata)
    except RecordingError as exc:
        note = f"cut off: {exc}"
    if session is None:
        return _set_aside(part, "no session metadata")
    decode_session_meta(session)  # RecordingError: not the studio's session record
    target = recording_path(part.parent, recording_id)
    tmp = part.with_name(f".{recording_id}.recovering")
    session["recovered"] = "true"
    try:
        with open(tmp, "wb") as f:
            out = McapOut(f, session)
            for topic, log_time, data in messages:
                out.write(topic, log_time, data)
            out.finish(summary_metadata(state_rows))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    part.unlink()
    last = messages[-1][1] if messages else None
    return Recovered(recording_id, target, len(messages), last, note)


def _set_aside(part: Path, why: str) -> Recovered:
    """Rename an unrecoverable ``<id>.mcap.part`` to ``<id>.mcap.damaged``."""
    recording_id = part.name[: -len(PART_SUFFIX)]
    damaged = part.with_name(f"{recording_id}.mcap.damaged")
    os.replace(part, damaged)
    return Recovered(recording_id, None, 0, None, f"{why}; kept as {damaged.name}")


def recover_folder(folder: Path) -> list[Recovered]:
    """Recover every leftover ``.part`` file of ``folder`` (run at server start) and
    remove the temporary files of interrupted uploads and recoveries."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    for pattern in (f".*{UPLOAD_SUFFIX}", ".*.recovering"):
        for stale in folder.glob(pattern):
            stale.unlink(missing_ok=True)
    results = []
    for part in sorted(folder.glob(f"*{PART_SUFFIX}")):
        if ID_PATTERN.fullmatch(part.name[: -len(PART_SUFFIX)]) is None:
            continue
        if recording_path(folder, part.name[: -len(PART_SUFFIX)]).exists():
            print(f"recovery: {part.name} left alone, its .mcap exists", file=sys.stderr)
            continue
        try:
            results.append(recover_part(part))
        except (RecordingError, OSError) as exc:  # e.g. session metadata that is not JSON
            results.append(_set_aside(part, f"unrecoverable: {exc}"))
    return results
