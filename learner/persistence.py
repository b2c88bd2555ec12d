"""Learner files: one ``.npz`` holding a JSON header and the learner's arrays.

The header (``__header__`` entry, UTF-8 JSON) records the file format and its
version, the learner kind ("lwrq", "qtable") and every constructor parameter,
so a file is self-describing. Reading checks all of that and raises
ValueError naming the problem for a corrupt, foreign or newer file.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FORMAT = "airship-studio-learner"
VERSION = 1


def write(
    path: str | Path, kind: str, params: dict[str, Any], arrays: dict[str, NDArray[Any]]
) -> None:
    """Write a learner file (overwrites ``path``; no suffix is added)."""
    header = json.dumps({"format": FORMAT, "version": VERSION, "kind": kind, "params": params})
    payload: dict[str, Any] = {"__header__": np.frombuffer(header.encode(), dtype=np.uint8)}
    payload.update(arrays)
    with open(path, "wb") as f:
        np.savez(f, **payload)


def read(
    path: str | Path, kind: str, names: Iterable[str]
) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """Read a learner file of ``kind``; returns (params, arrays named ``names``)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            files = set(data.files)
            raw = data["__header__"] if "__header__" in files else None
            arrays = {n: data[n] for n in names if n in files}
        header = None if raw is None else json.loads(raw.tobytes().decode())
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable learner file ({exc})") from exc
    if raw is None:
        raise ValueError(f"{path}: not a learner file (no header)")
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"{path}: not a learner file (format {header!r})")
    if header.get("version") != VERSION:
        raise ValueError(
            f"{path}: learner file version {header.get('version')}, expected {VERSION}"
        )
    if header.get("kind") != kind:
        raise ValueError(f"{path}: holds a {header.get('kind')!r} learner, expected {kind!r}")
    missing = [n for n in names if n not in arrays]
    if missing or not isinstance(header.get("params"), dict):
        raise ValueError(f"{path}: learner file lacks {missing or 'params'}")
    return header["params"], arrays
