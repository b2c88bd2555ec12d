"""`airship-studio reproduce`: re-run the dissertation's case studies.

Each case is one entry of :data:`CASES`: a function ``(quick, seed) ->
CaseResult`` (``learner.case_studies.result``) doing the computation. This
module runs the chosen cases with a progress bar, draws their figures as PNG
files (matplotlib, Agg) and writes ``summary.json``::

    {"seed": 0, "quick": false, "cases": {"<case>": {"numbers": {...},
     "notes": [...], "figures": ["<file>.png", ...]}}}

Same command, same seed → same numbers (run times aside).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from learner.case_studies import (
    CaseResult,
    Figure,
    LinePanel,
    MapPanel,
    ch3_continuous_action,
    ch3_continuous_state,
    ch3_discrete,
    ch4_multi_action,
    ch4_single_action,
)
from server.cli.reproduce_baselines import baselines
from server.cli.reproduce_ch6 import (
    ch6_demonstrated,
    ch6_mission_3d,
    ch6_selector,
    ch6_undemonstrated,
)
from server.cli.reproduce_practice import ch6_practice

#: case name → its computation; add a case by adding one entry
CASES: dict[str, Callable[[bool, int], CaseResult]] = {
    "ch3-discrete": ch3_discrete,
    "ch3-continuous-state": ch3_continuous_state,
    "ch3-continuous-action": ch3_continuous_action,
    "ch4-single-action": ch4_single_action,
    "ch4-multi-action": ch4_multi_action,
    "ch6-demonstrated": ch6_demonstrated,
    "ch6-undemonstrated": ch6_undemonstrated,
    "ch6-mission-3d": ch6_mission_3d,
    "ch6-selector": ch6_selector,
    "ch6-practice": ch6_practice,
    "baselines": baselines,
}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("reproduce-out"), help="output folder")
    parser.add_argument(
        "--cases",
        default=",".join(CASES),
        help=f"comma-separated cases to run (default: all of {', '.join(CASES)})",
    )
    parser.add_argument("--quick", action="store_true", help="the small version (for tests)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random draw")


def parse_cases(text: str) -> list[str]:
    """The case names of ``--cases``; ValueError naming any unknown one."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in CASES]
    if unknown or not names:
        given = ", ".join(unknown) or "(none given)"
        raise ValueError(f"unknown case(s) {given}; choose from {', '.join(CASES)}")
    return list(dict.fromkeys(names))


def jsonable(value: Any) -> Any:
    """Numbers as plain JSON (NaN/inf → null, numpy scalars → floats)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    number = float(value)
    return number if math.isfinite(number) else None


def draw(figure: Figure, path: Path) -> None:
    """One :class:`Figure` to a PNG (Agg backend, ~100 dpi)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(figure.panels)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    width = max(7.0, 4.6 * cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width, 3.6 * rows), squeeze=False)
    for ax, panel in zip(axes.flat, figure.panels, strict=False):
        if isinstance(panel, MapPanel):
            mesh = ax.pcolormesh(panel.x, panel.y, panel.z, shading="nearest", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label=panel.colorbar)
            for s in panel.overlay:
                ax.plot(s.x, s.y, s.style, label=s.label, ms=3)
        elif isinstance(panel, LinePanel):
            for s in panel.series:
                ax.plot(s.x, s.y, s.style, label=s.label, ms=3, lw=1.2)
            if panel.equal_aspect:
                ax.set_aspect("equal", adjustable="datalim")
            if panel.log_x:
                ax.set_xscale("log")
            if panel.symlog_y:
                ax.set_yscale("symlog", linthresh=10.0)
            ax.grid(alpha=0.3)
        series = panel.overlay if isinstance(panel, MapPanel) else panel.series
        if any(s.label for s in series):
            ax.legend(fontsize=7)
        ax.set_title(panel.title, fontsize=9)
        ax.set_xlabel(panel.xlabel)
        ax.set_ylabel(panel.ylabel)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.suptitle(textwrap.fill(figure.caption, int(width * 12)), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def reproduce(names: list[str], out: Path, quick: bool, seed: int) -> dict[str, Any]:
    """Run the cases, write their figures and ``summary.json`` into ``out``; the summary."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"seed": seed, "quick": quick, "cases": {}}
    bar = tqdm(names, desc="reproduce", unit="case", file=sys.stderr)
    for name in bar:
        bar.set_postfix_str(name)
        t0 = time.perf_counter()
        result = CASES[name](quick, seed)
        files = []
        for figure in result.figures:
            file = f"{name}--{figure.name}.png"
            draw(figure, out / file)
            files.append(file)
        summary["cases"][name] = {
            "numbers": jsonable(result.numbers),
            "notes": result.notes,
            "figures": files,
            "wall_time_s": round(time.perf_counter() - t0, 2),
        }
        _write_summary(out, summary)  # after every case: a crash keeps the finished ones
    return summary


def _write_summary(out: Path, summary: dict[str, Any]) -> None:
    part = out / "summary.json.part"
    part.write_text(json.dumps(summary, indent=2, ensure_ascii=False) + "\n")
    part.replace(out / "summary.json")


def run(args: argparse.Namespace) -> int:
    try:
        names = parse_cases(args.cases)
    except ValueError as exc:
        print(f"reproduce: {exc}", file=sys.stderr)
        return 2
    reproduce(names, args.out, args.quick, args.seed)
    print(f"reproduce: wrote {args.out / 'summary.json'} and the figures of {len(names)} case(s)")
    return 0
