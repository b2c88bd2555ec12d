"""``render_mode="rgb_array"``: a top view and a side view of the flight, drawn with numpy.

Each view is ``SIZE_PX`` square over ±``HALF_SPAN_M`` about the start pose: the top
view north up and east right (NED x, y), the side view north right and altitude
−z up (0 to 2·``HALF_SPAN_M``). Grid lines every 5 m, the trail (light blue), the
target box's outline (red; ``sim.tasks.BOX_SIZE_M``, turned by its ψ in the top
view), the airship's centre (blue) with its heading (top view).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from sim.tasks import BOX_SIZE_M

SIZE_PX = 160
HALF_SPAN_M = 15.0
_GRID, _TRAIL, _BOX, _SHIP = (225, 225, 225), (150, 190, 240), (220, 40, 40), (20, 60, 200)


def _pixels(a: np.ndarray, b: np.ndarray, a0: float, b0: float) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) of points whose up coordinate is ``a`` and right coordinate ``b`` (m)."""
    scale = SIZE_PX / (2.0 * HALF_SPAN_M)
    rows = np.round((a0 + HALF_SPAN_M - a) * scale).astype(int)
    cols = np.round((b - b0 + HALF_SPAN_M) * scale).astype(int)
    keep = (rows >= 0) & (rows < SIZE_PX) & (cols >= 0) & (cols < SIZE_PX)
    return rows[keep], cols[keep]


def _view(
    up: np.ndarray,
    right: np.ndarray,
    box: tuple[np.ndarray, np.ndarray],
    ship: tuple[np.ndarray, np.ndarray],
    up0: float,
    right0: float,
) -> np.ndarray:
    img = np.full((SIZE_PX, SIZE_PX, 3), 255, dtype=np.uint8)
    step = SIZE_PX / (2.0 * HALF_SPAN_M) * 5.0
    for k in range(int(SIZE_PX / step) + 1):
        img[min(round(k * step), SIZE_PX - 1), :] = _GRID
        img[:, min(round(k * step), SIZE_PX - 1)] = _GRID
    for (a, b), colour in (((up, right), _TRAIL), (box, _BOX), (ship, _SHIP)):
        rows, cols = _pixels(a, b, up0, right0)
        img[rows, cols] = colour
    return img


def draw_views(trail: Sequence[tuple[float, float, float]], pose: Any, psi: float) -> np.ndarray:
    """(SIZE_PX, 2·SIZE_PX, 3) uint8: the top view beside the side view (module docstring);
    ``trail`` NED positions (m, the last is the airship's), ``pose`` the box (``TargetPose``),
    ``psi`` the airship's heading (rad)."""
    xyz = np.asarray(trail, dtype=float)
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    length, width, height = BOX_SIZE_M
    s = np.linspace(-0.5, 0.5, 60)
    edge_u = np.concatenate([s, s, np.full(60, 0.5), np.full(60, -0.5)])
    edge_v = np.concatenate([np.full(60, 0.5), np.full(60, -0.5), s, s])
    c, sn = math.cos(pose.psi), math.sin(pose.psi)
    bx = pose.x + c * edge_u * length - sn * edge_v * width
    by = pose.y + sn * edge_u * length + c * edge_v * width
    tick = np.linspace(0.0, 2.5, 12)
    dot = np.array([-0.1, 0.0, 0.1])
    ship_x = np.concatenate([x[-1] + math.cos(psi) * tick, x[-1] + np.repeat(dot, 3)])
    ship_y = np.concatenate([y[-1] + math.sin(psi) * tick, y[-1] + np.tile(dot, 3)])
    top = _view(x, y, (bx, by), (ship_x, ship_y), 0.0, 0.0)
    side_box = (-pose.z + edge_v * height, pose.x + edge_u * length)
    side_ship = (-z[-1] + np.tile(dot, 3), x[-1] + np.repeat(dot, 3))
    side = _view(-z, x, side_box, side_ship, HALF_SPAN_M, 0.0)
    return np.concatenate([top, side], axis=1)
