"""Learner presets: a sweep's best parameters under a name, in ``<recordings>/presets/``.

A preset file ``<name>.json`` holds ``name``, ``params`` (the full
``AirshipLearnerParams``), ``practice``, ``return``, ``defaults_return``, ``tasks``,
``created_at`` and ``results`` (DESIGN.md §8); ``POST /api/training`` ``preset`` and
``airship-studio train --preset`` start from its ``params`` (:func:`load_preset`).
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

from server.recording import store


def presets_dir(recordings_dir: Path) -> Path:
    """Where learner presets live: ``presets/`` in the recordings folder."""
    return Path(recordings_dir) / "presets"


def load_preset(recordings_dir: Path, name: str) -> dict[str, Any]:
    """A preset's learner parameters; FileNotFoundError if there is none."""
    try:
        store.validate_id(name)
        return dict(
            json.loads((presets_dir(recordings_dir) / f"{name}.json").read_text())["params"]
        )
    except (store.InvalidRecordingId, OSError, ValueError, KeyError):
        raise FileNotFoundError(f"no learner preset {name!r}") from None


def list_presets(recordings_dir: Path) -> list[dict[str, Any]]:
    """Every readable preset (its file), by name."""
    out = []
    for path in sorted(presets_dir(recordings_dir).glob("*.json")):
        with contextlib.suppress(OSError, ValueError):
            out.append(json.loads(path.read_text()))
    return out


def save_preset(recordings_dir: Path, record: dict[str, Any]) -> Path:
    """Write ``record`` as the preset ``record["name"]`` (atomically: a reader never sees half)."""
    folder = presets_dir(recordings_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{record['name']}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, path)
    return path
