"""The y axes of the 3D view's plots (viser uPlot): a range fixed from the data, never
narrower than a plot's least span, and a y axis wide enough for its labels.

uPlot's own autoscale fits the data exactly: near-zero noise (a hovering airship's
u ≈ ±0.001 m/s) fills the plot with steep lines, and a flat series gets 0–100.
Here a plot's range is centred on its data, at least ``min_span`` wide (in the plot's
unit), with a 10 % margin, and its ends on multiples of a round step (1, 2 or 5 × 10^k,
about a quarter of the span), so the range moves only when the data leave it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

#: the y axis's width, px: room for labels like "−0.25" or "−180" at viser's font
Y_AXIS_PX = 58


def nice_step(raw: float) -> float:
    """The least of 1, 2 or 5 × 10^k that is ≥ ``raw`` (> 0)."""
    mag = 10.0 ** math.floor(math.log10(raw))
    return next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw * (1 - 1e-9))


def y_range(values: Iterable[np.ndarray], min_span: float) -> tuple[float, float]:
    """(lo, hi) of a plot showing ``values`` (NaN ignored; none: centred on 0): the data's
    range widened to ``min_span`` about its centre, 10 % margin, ends on round steps."""
    finite = [v[np.isfinite(v)] for v in (np.asarray(x, float) for x in values)]
    data = np.concatenate(finite) if finite else np.zeros(0)
    lo, hi = (float(data.min()), float(data.max())) if data.size else (0.0, 0.0)
    span = max(hi - lo, min_span)
    mid = (lo + hi) / 2
    lo, hi = mid - 0.55 * span, mid + 0.55 * span
    step = nice_step(span / 4)
    return math.floor(lo / step) * step, math.ceil(hi / step) * step


def y_scales(lo: float, hi: float) -> dict[str, Any]:
    """uPlot ``scales``: x as plain numbers (not dates), y fixed to [lo, hi]."""
    return {"x": {"time": False}, "y": {"range": (lo, hi)}}


def axes() -> tuple[dict[str, Any], ...]:
    """uPlot ``axes``: the x axis as viser draws it, the y axis :data:`Y_AXIS_PX` wide."""
    return ({}, {"size": Y_AXIS_PX})
