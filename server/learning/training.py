"""`airship-studio train` and ``POST /api/training``: pilot recordings → a saved learner.

recordings (MCAP, DESIGN.md §4) → :class:`learner.airship.Demonstration` →
transitions at the decision period → the pilot-demonstration stage with
action replay until the values settle (Ch. 6.1, :meth:`AirshipLearner.train`)
→ a learner folder ``<learners_dir>/<id>/`` with its parameters, the ids of
its recordings, its dataset sizes and the Fig. 3.6 outcomes of its units' Q
evaluations in training, ``lwr_outcomes`` (``learner.json``; the summary of
``GET /api/learners/{id}``).

:func:`check_request` validates a request before any work (unknown or
non-pilot recording, absurd parameters → ``JobRequestError``, HTTP 4xx);
:func:`train` does the work; :func:`training_job` is the job-runner entry.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from learner.airship import AirshipLearner, AirshipLearnerParams, Demonstration
from server.learning.jobs import JobRequestError
from server.recording import store

Progress = Callable[[float, str], None]
#: share of the progress bar spent reading recordings (reading a recording costs about
#: three times as much as learning from it), the rest learning; within each, the
#: progress is in proportion to the work: bytes read, transitions learned
_READ_SHARE = 0.75


@dataclass(frozen=True)
class TrainingRequest:
    """A checked request: recording ids (every one a pilot recording; ``None``: every
    pilot recording not tagged bad, listed when the training runs) and parameters."""

    recording_ids: tuple[str, ...] | None
    params: AirshipLearnerParams


def pilot_recording_ids(recordings_dir: Path) -> list[str]:
    """Ids of every readable recording whose session ``source`` is ``pilot`` and that is
    not tagged ``bad`` (:mod:`server.recording.tags`)."""
    return [
        r["id"]
        for r in store.list_recordings(recordings_dir)
        if r["source"] == "pilot" and r["tags"]["quality"] != "bad"
    ]


def check_request(
    recordings_dir: Path,
    recording_ids: Sequence[str] | None,
    params: dict[str, Any] | None,
    preset: str | None = None,
) -> TrainingRequest:
    """Validate a training request (DESIGN.md §5); nothing is read beyond metadata.

    ``recording_ids`` ``None`` means every pilot recording not tagged bad; listed by
    :func:`train` (reading every file's metadata is slow for a request). ``preset``:
    a sweep's saved parameters (``server.learning.sweeps.load_preset``) that ``params``
    override (a unit's fields one by one). Raises :class:`JobRequestError` naming the problem.
    """
    from server.learning.sweeps import load_preset
    from server.recording.reader import RecordingError

    if preset is not None:
        try:
            base = load_preset(recordings_dir, preset)
        except FileNotFoundError as exc:
            raise JobRequestError(str(exc), 404) from None
        given = dict(params or {})
        params = {**base, **given}
        for unit in ("longitudinal", "lateral"):
            if isinstance(base.get(unit), dict) and isinstance(given.get(unit), dict):
                params[unit] = {**base[unit], **given[unit]}
    try:
        learner_params = AirshipLearnerParams.from_dict(params)
    except (ValueError, TypeError) as exc:
        raise JobRequestError(f"bad params: {exc}") from None
    if recording_ids is None:
        return TrainingRequest(None, learner_params)
    if not recording_ids:
        raise JobRequestError("recordings is empty: give recording ids or omit the field")
    if len(set(recording_ids)) != len(recording_ids):
        raise JobRequestError("recordings lists an id twice")
    for rid in recording_ids:
        try:
            entry = store.describe(recordings_dir, rid)
        except store.InvalidRecordingId as exc:
            raise JobRequestError(str(exc)) from None
        except FileNotFoundError:
            raise JobRequestError(f"unknown recording {rid!r}", 404) from None
        except RecordingError as exc:
            raise JobRequestError(f"recording {rid!r} is not readable: {exc}") from None
        if entry["source"] != "pilot":
            raise JobRequestError(
                f"recording {rid!r} was flown by the {entry['source']}, not a pilot: "
                "only pilot demonstrations train a learner"
            )
        if entry["duration_s"] < 2 * learner_params.decision_period_s:
            raise JobRequestError(
                f"recording {rid!r} lasts {entry['duration_s']:.2f} s, less than two "
                f"decision periods ({learner_params.decision_period_s} s)"
            )
    return TrainingRequest(tuple(recording_ids), learner_params)


def load_demonstration(path: Path) -> Demonstration:
    """One recording as a :class:`Demonstration` (state, task error and commands)."""
    from server.recording.reader import read_recording

    rec = read_recording(path)
    return Demonstration(
        name=path.name.removesuffix(store.SUFFIX),
        t=rec.t,
        state=rec.state,
        error=rec.error,
        t_cmd=rec.t_cmd,
        cmd=rec.cmd,
        task=rec.meta.get("task_id"),
    )


# ---- the learner store -----------------------------------------------------------------------


def learner_path(learners_dir: Path, learner_id: str) -> Path:
    """``<learners_dir>/<id>`` for a valid id (the recordings' id alphabet)."""
    try:
        store.validate_id(learner_id)
    except store.InvalidRecordingId:
        raise ValueError(
            f"invalid learner id {learner_id!r}: use 1-64 characters from A-Z a-z 0-9 _ -"
        ) from None
    return Path(learners_dir) / learner_id


def describe_learner(learners_dir: Path, learner_id: str) -> dict[str, Any]:
    """The summary of one learner (``learner.json`` less its datasets); FileNotFoundError."""
    path = learner_path(learners_dir, learner_id) / "learner.json"
    try:
        meta = json.loads(path.read_text())
    except OSError:
        raise FileNotFoundError(f"no learner {learner_id!r}") from None
    except ValueError as exc:
        raise FileNotFoundError(f"learner {learner_id!r} is damaged: {exc}") from None
    info = meta.get("info", {})
    return {"id": learner_id, **info, "params": meta.get("params")}


def list_learners(learners_dir: Path) -> list[dict[str, Any]]:
    """Every readable learner, oldest first."""
    folder = Path(learners_dir)
    if not folder.is_dir():
        return []
    out = []
    for p in folder.iterdir():
        if p.is_dir() and store.ID_PATTERN.fullmatch(p.name):
            try:
                out.append(describe_learner(folder, p.name))
            except FileNotFoundError:
                continue
    return sorted(out, key=lambda d: (d.get("created_at", ""), d["id"]))


def load_learner(learners_dir: Path, learner_id: str) -> AirshipLearner:
    """A saved learner; FileNotFoundError if there is none, ValueError if it is damaged."""
    path = learner_path(learners_dir, learner_id)
    if not (path / "learner.json").is_file():
        raise FileNotFoundError(f"no learner {learner_id!r}")
    return AirshipLearner.load(path)


def save_learner(learners_dir: Path, learner: AirshipLearner, label: str) -> str:
    """Write ``learner`` under a fresh id, atomically (temporary folder, then rename)."""
    learners_dir = Path(learners_dir)
    learners_dir.mkdir(parents=True, exist_ok=True)
    learner_id = store.new_id(label)
    tmp = learners_dir / f".{learner_id}.tmp"
    try:
        learner.info["id"] = learner_id
        learner.save(tmp)
        os.replace(tmp, learners_dir / learner_id)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return learner_id


# ---- the work --------------------------------------------------------------------------------


def train(
    recordings_dir: Path,
    learners_dir: Path,
    request: TrainingRequest,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Train and save a learner; returns its summary (``learner_id`` among it)."""
    report = progress or (lambda f, m: None)
    t0 = time.perf_counter()
    ids = request.recording_ids
    if ids is None:
        report(0.0, "listing the pilot recordings")
        ids = tuple(pilot_recording_ids(recordings_dir))
        if not ids:
            raise ValueError(f"no pilot recordings in {recordings_dir}")
    demos = []
    paths = [store.recording_path(recordings_dir, rid) for rid in ids]
    sizes = [max(p.stat().st_size, 1) for p in paths]
    read = 0
    for rid, path, size in zip(ids, paths, sizes, strict=True):
        report(_READ_SHARE * read / sum(sizes), f"reading {rid}")
        demos.append(load_demonstration(path))
        read += size
    learner = AirshipLearner(request.params)
    learner.info.update(
        recordings=list(ids), created_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    )
    learner.train(demos, lambda f, m: report(_READ_SHARE + (1 - _READ_SHARE) * f, m))
    learner.info["train_s"] = time.perf_counter() - t0
    learner.info["lwr_outcomes"] = outcome_counts(learner)
    learner_id = save_learner(learners_dir, learner, "learner")
    report(1.0, f"saved learner {learner_id}")
    return {"learner_id": learner_id, **describe_learner(learners_dir, learner_id)}


def training_job(
    ctx: Any,
    recordings_dir: str,
    learners_dir: str,
    recording_ids: list[str] | None,
    params: dict[str, Any],
) -> dict[str, Any]:
    """Job-runner entry (``server.learning.jobs``): result ``{"learner_id", "recordings",
    "dataset_sizes", "lwr_outcomes"}`` (``recordings``: the ids it was trained on)."""
    request = TrainingRequest(
        None if recording_ids is None else tuple(recording_ids),
        AirshipLearnerParams.from_dict(params),
    )
    summary = train(Path(recordings_dir), Path(learners_dir), request, ctx.progress)
    return {k: summary[k] for k in ("learner_id", "recordings", "dataset_sizes", "lwr_outcomes")}


def outcome_counts(learner: AirshipLearner) -> dict[str, dict[str, int]]:
    """Per unit, the Fig. 3.6 outcomes of its LWR's Q evaluations so far
    (``LWRQ.outcome_counts``: regression, visited, too_few, outside_hull, singular)."""
    return {name: unit.outcome_counts() for name, unit in learner.units.items()}


# ---- CLI -------------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    from server.settings import add_folder_arguments

    parser.add_argument(
        "recordings", nargs="*", metavar="ID", help="recording ids (default: every pilot recording)"
    )
    add_folder_arguments(parser, "folder of the MCAP recordings")
    parser.add_argument(
        "--preset",
        default=None,
        help="start from a learner preset that a sweep saved (`airship-studio sweep`)",
    )
    parser.add_argument(
        "--params",
        default="{}",
        help="learner parameters as JSON (see learner.airship."
        "AirshipLearnerParams), e.g. '{\"decision_period_s\": 0.3}'",
    )


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.settings import Settings

    if args.learners_dir is None:
        args.learners_dir = Settings(recordings_dir=args.recordings_dir).learners_dir

    try:
        params = json.loads(args.params)
        if not isinstance(params, dict):
            raise ValueError("--params must be a JSON object")
        request = check_request(args.recordings_dir, args.recordings or None, params, args.preset)
    except (ValueError, JobRequestError) as exc:
        print(f"airship-studio train: {exc}", file=sys.stderr)
        return 2
    with tqdm(total=1.0, unit="", bar_format="{l_bar}{bar}| {elapsed} {postfix}") as bar:

        def progress(f: float, msg: str) -> None:
            bar.n = round(max(bar.n, f), 4)
            bar.set_postfix_str(msg[:60])

        summary = train(args.recordings_dir, args.learners_dir, request, progress)
    print(
        json.dumps(
            {
                k: summary[k]
                for k in (
                    "learner_id",
                    "recordings",
                    "dataset_sizes",
                    "transitions",
                    "lwr_outcomes",
                    "train_s",
                )
            },
            indent=1,
        )
    )
    return 0
