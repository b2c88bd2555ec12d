"""What a case study hands back: its numbers, notes and figure data (no plotting here).

The case-study functions are pure computation; ``server/cli/reproduce.py`` turns
the figure data into PNG files and the numbers into ``summary.json``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Series:
    """One line (or set of markers) of a panel: y against x."""

    label: str
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    style: str = "-"  # matplotlib format string: "-", "--", "o", "x", ...

    @classmethod
    def of(cls, label: str, x: ArrayLike, y: ArrayLike, style: str = "-") -> Series:
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if xa.shape != ya.shape or xa.ndim != 1:
            raise ValueError(f"series {label!r}: x {xa.shape} and y {ya.shape} must be equal 1-D")
        return cls(label, xa, ya, style)


@dataclass(frozen=True)
class LinePanel:
    """A panel of lines: trajectories, time histories, convergence curves."""

    title: str
    xlabel: str
    ylabel: str
    series: tuple[Series, ...]
    equal_aspect: bool = False
    log_x: bool = False  # a logarithmic x axis
    symlog_y: bool = False  # a symmetric-log y axis (linear within ±10): values over decades


@dataclass(frozen=True)
class MapPanel:
    """A colour map z(x, y) (action values over state × action) with lines on top (policy)."""

    title: str
    xlabel: str
    ylabel: str
    x: NDArray[np.float64]  # (nx,) centres
    y: NDArray[np.float64]  # (ny,) centres
    z: NDArray[np.float64]  # (ny, nx)
    overlay: tuple[Series, ...] = ()
    colorbar: str = "action value"


Panel = LinePanel | MapPanel


@dataclass(frozen=True)
class Figure:
    """One PNG: ``name`` (file stem) and its panels side by side."""

    name: str
    caption: str
    panels: tuple[Panel, ...]


@dataclass
class CaseResult:
    """The outcome of one case study: JSON-able numbers, notes and figures."""

    case: str
    numbers: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
