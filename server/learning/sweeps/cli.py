"""``airship-studio sweep SPEC.toml|json``: a sweep with a progress bar, its result as JSON."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from server.learning.jobs import JobRequestError
from server.learning.sweeps.runtime import exit_on_sigterm
from server.learning.sweeps.spec import load_spec_file, parse_spec
from server.learning.sweeps.sweep import run_sweep


def configure(parser: argparse.ArgumentParser) -> None:
    from server.settings import add_folder_arguments

    parser.add_argument("spec", type=Path, help="the sweep spec, SPEC.toml or SPEC.json")
    parser.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster (e.g. 127.0.0.1:6379; default RAY_ADDRESS, "
        "else an embedded Ray for this sweep)",
    )
    add_folder_arguments(
        parser, "the pilot recordings, and where sweeps/ and presets/ go", learners=False
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="results folder (default <recordings>/sweeps/…)"
    )


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    try:
        spec = parse_spec(load_spec_file(args.spec), args.recordings_dir)
    except (ValueError, JobRequestError) as exc:
        print(f"airship-studio sweep: {exc}", file=sys.stderr)
        return 2
    try:
        import ray  # noqa: F401
    except ImportError:
        print(
            "airship-studio sweep: needs Ray: pip install 'airship-studio[sweep]'", file=sys.stderr
        )
        return 2
    exit_on_sigterm()
    with tqdm(
        total=spec.trials,
        unit="trial",
        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} {elapsed} {postfix}",
    ) as bar:

        def progress(f: float, msg: str, data: dict[str, Any] | None = None) -> None:
            if data is not None:
                bar.n = data["done"]
                bar.refresh()
            bar.set_postfix_str(msg[:60])

        result = run_sweep(spec, args.recordings_dir, args.out, args.address, progress)
    shown = {k: v for k, v in result.items() if k != "best"}
    shown["best"] = {k: v for k, v in result["best"].items() if k != "params"}
    print(json.dumps(shown, indent=1))
    if result["failed"]:
        print(f"airship-studio sweep: {result['failed']} trial(s) failed", file=sys.stderr)
    return 0
