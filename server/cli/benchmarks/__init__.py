"""`airship-studio bench`: the performance table.

Every row is measured in the same run as its baseline, so the ratio is
meaningful on a noisy machine; no timing is asserted by the test suite.
Each area module (``server/cli/benchmarks/<area>.py``) exposes
``rows(quick: bool) -> list[BenchRow]``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import sys
from collections.abc import Iterable
from dataclasses import asdict, dataclass

#: the areas, in the order they are printed
AREAS = (
    "sim",
    "gym",
    "learner",
    "flight",
    "firmware",
    "recording",
    "training",
    "http",
    "controller",
    "sweep",
)


@dataclass(frozen=True)
class BenchRow:
    """One measured quantity, with the baseline measured in the same run.

    ``ratio`` (> 1: better than the baseline) is derived: baseline / value for
    times and costs, value / baseline when ``higher_is_better`` (rates, shares).
    """

    area: str
    name: str
    value: float
    unit: str
    baseline: str = ""
    baseline_value: float | None = None
    goal: str = ""
    met: bool | None = None
    note: str = ""
    higher_is_better: bool = False

    @property
    def ratio(self) -> float | None:
        """How many times better than the baseline; ``None`` without one (or at 0)."""
        if self.baseline_value is None:
            return None
        num, den = (
            (self.value, self.baseline_value)
            if self.higher_is_better
            else (self.baseline_value, self.value)
        )
        return num / den if den > 0 else None


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument("--only", choices=AREAS, action="append", help="run only these areas")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")


def collect(areas: Iterable[str], quick: bool) -> list[BenchRow]:
    """Run the benchmark areas and return their rows.

    Whatever the measured code prints (viser's banner, say) goes to stderr, so
    stdout carries only the table or the JSON.
    """
    rows: list[BenchRow] = []
    for area in areas:
        print(f"bench: {area} ...", file=sys.stderr, flush=True)
        with contextlib.redirect_stdout(sys.stderr):
            module = importlib.import_module(f"server.cli.benchmarks.{area}")
            rows.extend(module.rows(quick))
    return rows


def format_table(rows: list[BenchRow]) -> str:
    """A plain-text table, one row a line."""
    header = ("area", "benchmark", "value", "unit", "baseline", "ratio", "goal", "met")
    lines = [header]
    for r in rows:
        base = "" if r.baseline_value is None else f"{r.baseline}={r.baseline_value:.4g}"
        ratio = "" if r.ratio is None else f"{r.ratio:.3g}x"
        met = "" if r.met is None else ("yes" if r.met else "NO")
        lines.append((r.area, r.name, f"{r.value:.4g}", r.unit, base, ratio, r.goal, met))
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in lines
    )


def run(args: argparse.Namespace) -> int:
    rows = collect(args.only or AREAS, args.quick)
    if args.json:
        print(json.dumps([{**asdict(r), "ratio": r.ratio} for r in rows], indent=2))
    else:
        print(format_table(rows))
    return 0
