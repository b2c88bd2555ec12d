"""`airship-studio info FILE`: a summary of one recording (DESIGN.md §6).

Task, pilot, source, duration, the channels with their message counts and
rates, and the flight's undiscounted return (Eq. 2.1). A damaged or foreign
file is reported on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from server.recording.reader import Recording, RecordingError, read_recording


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="an .mcap recording")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def summary(rec: Recording) -> dict[str, object]:
    """The fields `info` prints."""
    return {
        "file": str(rec.path),
        "task": rec.task,
        "pilot": rec.meta["pilot"],
        "source": rec.meta["source"],
        "learner_id": rec.meta.get("learner_id"),
        "started_at": rec.meta["started_at"],
        "recovered": rec.meta["recovered"],
        "library": rec.library,
        "duration_s": rec.duration_s,
        "return": rec.undiscounted_return,
        "channels": rec.channel_summary(),
    }


def format_summary(info: dict[str, object]) -> str:
    """Plain-text form of :func:`summary`."""
    lines = [
        f"file        {info['file']}",
        f"task        {json.dumps(info['task'], sort_keys=True)}",
        f"pilot       {info['pilot']}  (source {info['source']}"
        + (f", learner {info['learner_id']}" if info["learner_id"] else "")
        + (", recovered" if info["recovered"] else "")
        + ")",
        f"started at  {info['started_at']}",
        f"library     {info['library']}",
        f"duration    {info['duration_s']:.2f} s",
        f"return      {info['return']:.3f}  (undiscounted, Eq. 2.1)",
        "channels",
    ]
    channels = info["channels"]
    assert isinstance(channels, dict)
    for topic, c in channels.items():
        lines.append(
            f"  {topic:<16} {c['schema']:<28} {c['count']:>7} messages  {c['rate_hz']:7.2f} Hz"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    try:
        rec = read_recording(args.file)
    except FileNotFoundError:
        print(f"error: {args.file}: no such file", file=sys.stderr)
        return 2
    except (RecordingError, OSError) as exc:
        print(f"error: {args.file}: {exc}", file=sys.stderr)
        return 2
    info = summary(rec)
    print(json.dumps(info, indent=2) if args.json else format_summary(info))
    return 0
