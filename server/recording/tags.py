"""A recording's tags: a quality mark and a note, in a sidecar file (DESIGN.md §4, §5).

``<folder>/<id>.tags.json`` = ``{"quality": "good" | "bad" | null, "note": str}``,
beside ``<id>.mcap``: tagging never rewrites a recording. Written atomically
(a temporary file, then a rename); removed with its recording. A missing or
unreadable sidecar reads as no tags.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import Any

from server.recording.store import recording_path, validate_id

SUFFIX = ".tags.json"
QUALITIES = ("good", "bad")
#: the longest note kept, characters
MAX_NOTE = 200
NO_TAGS: dict[str, Any] = {"quality": None, "note": ""}


def tags_path(folder: Path, recording_id: str) -> Path:
    """``<folder>/<id>.tags.json`` for a valid id."""
    return Path(folder) / f"{validate_id(recording_id)}{SUFFIX}"


def read_tags(folder: Path, recording_id: str) -> dict[str, Any]:
    """The tags of one recording (:data:`NO_TAGS` when it has none)."""
    try:
        data = json.loads(tags_path(folder, recording_id).read_text())
    except (OSError, ValueError):
        return dict(NO_TAGS)
    if not isinstance(data, dict):
        return dict(NO_TAGS)
    quality = data.get("quality")
    note = data.get("note")
    return {
        "quality": quality if quality in QUALITIES else None,
        "note": note[:MAX_NOTE] if isinstance(note, str) else "",
    }


def check_tags(quality: str | None, note: str) -> dict[str, Any]:
    """The tags to store; ``ValueError`` naming the problem."""
    if quality is not None and quality not in QUALITIES:
        raise ValueError(f"quality must be 'good', 'bad' or null, got {quality!r}")
    if len(note) > MAX_NOTE:
        raise ValueError(f"note has {len(note)} characters, more than {MAX_NOTE}")
    return {"quality": quality, "note": note.strip()}


def write_tags(folder: Path, recording_id: str, quality: str | None, note: str) -> dict[str, Any]:
    """Tag an existing recording (``FileNotFoundError`` if there is none, ``ValueError``
    for bad tags, both before anything is written); no tags at all removes the file."""
    tags = check_tags(quality, note)
    if not recording_path(folder, recording_id).is_file():
        raise FileNotFoundError(f"no recording with id {recording_id!r}")
    path = tags_path(folder, recording_id)
    if tags == NO_TAGS:
        path.unlink(missing_ok=True)
        return tags
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        tmp.write_text(json.dumps(tags))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return tags


def delete_tags(folder: Path, recording_id: str) -> None:
    """Remove a recording's tags (with the recording)."""
    tags_path(folder, recording_id).unlink(missing_ok=True)
