"""The recordings folder: ids, paths, listing, upload and delete (DESIGN.md §4, §5).

Ids match ``[A-Za-z0-9_-]{1,64}``; every path is built from a validated id, so
no request can reach a file outside the folder.
"""

from __future__ import annotations

import os
import re
import secrets
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

ID_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")
SUFFIX = ".mcap"
PART_SUFFIX = ".mcap.part"
UPLOAD_SUFFIX = ".upload"

_cache_lock = threading.Lock()
_listing_cache: dict[Path, tuple[tuple[int, int, bool], dict[str, Any]]] = {}


class InvalidRecordingId(ValueError):
    """An id that does not match ``[A-Za-z0-9_-]{1,64}``."""


def validate_id(recording_id: str) -> str:
    """Return ``recording_id`` if it is a valid id, else raise :class:`InvalidRecordingId`."""
    if not isinstance(recording_id, str) or ID_PATTERN.fullmatch(recording_id) is None:
        raise InvalidRecordingId(
            f"invalid recording id {recording_id!r}: use 1-64 characters from A-Z a-z 0-9 _ -"
        )
    return recording_id


def recording_path(folder: Path, recording_id: str) -> Path:
    """``<folder>/<id>.mcap`` for a validated id."""
    return Path(folder) / f"{validate_id(recording_id)}{SUFFIX}"


def part_path(folder: Path, recording_id: str) -> Path:
    """``<folder>/<id>.mcap.part``: the file a live recorder writes to."""
    return Path(folder) / f"{validate_id(recording_id)}{PART_SUFFIX}"


def slug(text: str) -> str:
    """``text`` with every character outside the id alphabet replaced by ``_`` (≤ 40 chars)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", text)[:40] or "x"


def new_id(label: str, when: datetime | None = None) -> str:
    """A fresh id: UTC time, a slug of ``label`` and 4 random hex digits."""
    stamp = (when or datetime.now(tz=UTC)).strftime("%Y%m%dT%H%M%S")
    return validate_id(f"{stamp}-{slug(label)}-{secrets.token_hex(2)}")


def recording_ids(folder: Path) -> list[str]:
    """The ids of the finished recordings in ``folder``, sorted."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    ids = (p.name[: -len(SUFFIX)] for p in folder.iterdir() if p.name.endswith(SUFFIX))
    return sorted(i for i in ids if ID_PATTERN.fullmatch(i))


def describe(folder: Path, recording_id: str, full: bool = False) -> dict[str, Any]:
    """The listing entry of one recording (DESIGN.md §5).

    ``id, task, pilot, source, started_at, duration_s, size_bytes, return,
    recovered, learner_id``; with ``full`` also ``channels`` (topic → schema,
    count, rate_hz) from a full read. Without ``full`` the entry comes from the
    file's metadata index (its ``airship_studio.summary`` record) when there is
    one, else from a full read; cached by file size and mtime. Raises
    ``FileNotFoundError`` or ``RecordingError``.
    """
    from server.recording.reader import read_recording, read_summary

    path = recording_path(folder, recording_id)
    st = path.stat()
    key = (st.st_size, st.st_mtime_ns, full)
    with _cache_lock:
        hit = _listing_cache.get(path)
    if hit is not None and hit[0] == key:
        return dict(hit[1])
    quick = None if full else read_summary(path)
    if quick is not None:
        meta, summary = quick
        duration_s, ret = float(summary["duration_s"]), float(summary["return"])
        channels = None
    else:
        rec = read_recording(path)
        meta, duration_s, ret = rec.meta, rec.duration_s, rec.undiscounted_return
        channels = rec.channel_summary()
    entry = {
        "id": recording_id,
        "task": meta["task"],
        "pilot": meta["pilot"],
        "source": meta["source"],
        "started_at": meta["started_at"],
        "duration_s": duration_s,
        "size_bytes": st.st_size,
        "return": ret,
        "recovered": meta["recovered"],
        "learner_id": meta.get("learner_id"),
    }
    if full:
        entry["channels"] = channels
    with _cache_lock:
        _listing_cache[path] = (key, entry)
    return dict(entry)


def list_recordings(folder: Path) -> list[dict[str, Any]]:
    """Every readable recording of ``folder`` (unreadable files are skipped), by id."""
    from server.recording.reader import RecordingError

    out = []
    for recording_id in recording_ids(folder):
        try:
            out.append(describe(folder, recording_id))
        except (FileNotFoundError, RecordingError):
            continue
    return out


def delete_recording(folder: Path, recording_id: str) -> None:
    """Remove one recording; ``FileNotFoundError`` if there is none with that id."""
    path = recording_path(folder, recording_id)
    path.unlink()
    with _cache_lock:
        _listing_cache.pop(path, None)


def upload_temp_path(folder: Path, recording_id: str) -> Path:
    """A fresh hidden temporary file name in ``folder`` for an upload of ``recording_id``.

    It does not end in ``.mcap``, so listing and recovery never see it.
    """
    validate_id(recording_id)
    return Path(folder) / f".{recording_id}.{secrets.token_hex(4)}{UPLOAD_SUFFIX}"


def commit_upload(folder: Path, recording_id: str, tmp: Path) -> Path:
    """Keep the uploaded file ``tmp`` as ``<id>.mcap`` only if it is a valid studio recording.

    ``tmp`` (from :func:`upload_temp_path`) is validated with
    :func:`server.recording.reader.read_recording`, then renamed; on any
    failure it is removed, so the folder is as before the upload.
    Raises ``FileExistsError`` or ``RecordingError``.
    """
    from server.recording.reader import read_recording

    target = recording_path(folder, recording_id)
    try:
        read_recording(tmp)
        if target.exists():
            raise FileExistsError(f"recording {recording_id!r} already exists")
        os.replace(tmp, target)
        return target
    finally:
        tmp.unlink(missing_ok=True)
