"""The recordings folder: ids, paths, listing, upload and delete (DESIGN.md §4, §5).

Ids match ``[A-Za-z0-9_-]{1,64}``; every path is built from a validated id, so
no request can reach a file outside the folder.
"""

from __future__ import annotations

import os
import re
import secrets
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

ID_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")
SUFFIX = ".mcap"
PART_SUFFIX = ".mcap.part"
UPLOAD_SUFFIX = ".upload"

_cache_lock = threading.Lock()
#: path → (size, mtime, full) and the entry or the reason the file is damaged
_listing_cache: dict[Path, tuple[tuple[int, int, bool], dict[str, Any] | Exception]] = {}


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
    recovered, learner_id, tags`` (:mod:`server.recording.tags`, read each time);
    with ``full`` also ``channels`` (topic → schema, count, rate_hz) from a full
    read. Without ``full`` the entry comes from the file's metadata index (its
    ``airship_studio.summary`` record) when there is one, else from a full read;
    cached by file size and mtime, and so is the reason a damaged file was
    refused. Raises ``FileNotFoundError`` or
    ``RecordingError``.
    """
    from server.recording.reader import RecordingError
    from server.recording.tags import read_tags

    path = recording_path(folder, recording_id)
    st = path.stat()
    key = (st.st_size, st.st_mtime_ns, full)
    with _cache_lock:
        hit = _listing_cache.get(path)
    if hit is not None and hit[0] == key:
        if isinstance(hit[1], Exception):
            raise hit[1]
        return {**hit[1], "tags": read_tags(folder, recording_id)}
    try:
        entry = _read_entry(path, recording_id, st.st_size, full)
    except RecordingError as exc:
        with _cache_lock:
            _listing_cache[path] = (key, exc)
        raise
    with _cache_lock:
        _listing_cache[path] = (key, entry)
    return {**entry, "tags": read_tags(folder, recording_id)}


def _read_entry(path: Path, recording_id: str, size_bytes: int, full: bool) -> dict[str, Any]:
    from server.recording.reader import read_recording, read_summary

    quick = None if full else read_summary(path)
    if quick is None:
        return _entry(read_recording(path), recording_id, size_bytes, full)
    meta, summary = quick
    return _fields(
        meta, recording_id, size_bytes, float(summary["duration_s"]), float(summary["return"])
    )


def _entry(rec: Any, recording_id: str, size_bytes: int, full: bool) -> dict[str, Any]:
    """The listing entry of a read :class:`~server.recording.reader.Recording`."""
    entry = _fields(rec.meta, recording_id, size_bytes, rec.duration_s, rec.undiscounted_return)
    if full:
        entry["channels"] = rec.channel_summary()
    return entry


def _fields(
    meta: dict[str, Any], recording_id: str, size_bytes: int, duration_s: float, ret: float
) -> dict[str, Any]:
    return {
        "id": recording_id,
        "task": meta["task"],
        "pilot": meta["pilot"],
        "source": meta["source"],
        "started_at": meta["started_at"],
        "duration_s": duration_s,
        "size_bytes": size_bytes,
        "return": ret,
        "recovered": meta["recovered"],
        "learner_id": meta.get("learner_id"),
    }


def list_recordings(folder: Path) -> list[dict[str, Any]]:
    """Every readable recording of ``folder``, by id; a damaged file is skipped, and
    the reason is printed once per version of the file (``GET /api/recordings/{id}``
    answers it with 422)."""
    from server.recording.reader import RecordingError

    out: list[dict[str, Any]] = []
    for recording_id in recording_ids(folder):
        path = recording_path(folder, recording_id)
        with _cache_lock:
            known = _listing_cache.get(path)
        try:
            out.append(describe(folder, recording_id))
        except FileNotFoundError:
            continue
        except RecordingError as exc:
            if known is None or not isinstance(known[1], Exception):
                print(f"recordings: skipped {path.name}: {exc}", file=sys.stderr, flush=True)
    return out


def delete_recording(folder: Path, recording_id: str) -> None:
    """Remove one recording and its tags; ``FileNotFoundError`` if there is none."""
    from server.recording.tags import delete_tags

    path = recording_path(folder, recording_id)
    path.unlink()
    delete_tags(folder, recording_id)
    with _cache_lock:
        _listing_cache.pop(path, None)


def check_free(folder: Path, recording_id: str) -> None:
    """``FileExistsError`` when ``recording_id`` names a recording, or a flight being
    recorded right now (its ``.mcap.part``)."""
    if recording_path(folder, recording_id).exists():
        raise FileExistsError(f"recording {recording_id!r} already exists")
    if part_path(folder, recording_id).exists():
        raise FileExistsError(f"recording {recording_id!r} is being recorded right now")


def upload_temp_path(folder: Path, recording_id: str) -> Path:
    """A fresh hidden temporary file name in ``folder`` for an upload of ``recording_id``.

    It does not end in ``.mcap``, so listing and recovery never see it.
    """
    validate_id(recording_id)
    return Path(folder) / f".{recording_id}.{secrets.token_hex(4)}{UPLOAD_SUFFIX}"


def validated_entry(tmp: Path, recording_id: str) -> dict[str, Any]:
    """Read the uploaded file ``tmp`` as a studio recording → its full listing entry
    (``size_bytes`` 0: the caller's file); ``RecordingError`` if it is not one. Runs in
    the upload validator's process (``server.api.routes.recordings``)."""
    from server.recording.reader import read_recording

    return _entry(read_recording(tmp), recording_id, 0, True)


def commit_upload(folder: Path, recording_id: str, tmp: Path, entry: dict[str, Any]) -> Path:
    """Keep the validated upload ``tmp`` (from :func:`upload_temp_path`; ``entry`` from
    :func:`validated_entry`) as ``<id>.mcap``: linked in place (a link never replaces a
    file that appeared meanwhile), its listing entry cached, ``tmp`` removed either way.
    Raises ``FileExistsError``."""
    target = recording_path(folder, recording_id)
    try:
        check_free(folder, recording_id)
        os.link(tmp, target)
        st = target.stat()
        with _cache_lock:
            _listing_cache[target] = (
                (st.st_size, st.st_mtime_ns, True),
                {**entry, "size_bytes": st.st_size},
            )
        return target
    finally:
        tmp.unlink(missing_ok=True)


def exit_with_parent(parent_pid: int) -> None:
    """In a worker process: exit as soon as ``parent_pid`` is no longer the parent
    (it was killed), so no orphan outlives the studio."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.2)
        os._exit(0)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
