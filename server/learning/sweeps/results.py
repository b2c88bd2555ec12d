"""A sweep's result files: ``results.csv`` (a row per trial) and ``results.png`` (DESIGN.md §8)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from server.learning.sweeps.trial import METRIC


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """The rows as CSV, with every key any row has as a column (first seen first)."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def figure_library() -> Any:
    """matplotlib's pyplot on the Agg backend (imported once; a sweep imports it while Ray
    starts, not after its last trial)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_figure(path: Path, rows: list[dict[str, Any]], default: float | None, name: str) -> None:
    """Each trial's score in the order it finished, the best so far, the defaults' score."""
    plt = figure_library()

    scores = [r[METRIC] for r in rows if isinstance(r.get(METRIC), float)]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    ax.plot(range(1, len(scores) + 1), scores, "o", ms=4, label="trial")
    best = [max(scores[: i + 1]) for i in range(len(scores))]
    ax.step(range(1, len(scores) + 1), best, where="post", label="best so far")
    if default is not None:
        ax.axhline(default, color="0.4", ls="--", lw=1, label="defaults")
    ax.set_xlabel("trial (in the order it finished)")
    ax.set_ylabel("mean whole-task return")
    ax.set_title(f"sweep {name}")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
