"""The constructor arguments of :class:`learner.lwrq.LWRQ`, validated in one place.

Every LWRQ is built from these, whether from keywords, from a learner file or
from the airship units' request parameters, so one set of rules decides what
is a valid learner. A refusal is a :class:`ParamError` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

#: (low, high) of each bounded scalar parameter; a bracket says whether the end is included
RANGES: dict[str, tuple[float, float, str]] = {
    "h": (1e-6, 1e3, "[]"),
    "k": (2, 200, "[]"),
    "k_select": (1, 200, "[]"),
    "alpha": (0.0, 1.0, "(]"),
    "gamma": (0.0, 1.0, "[)"),
    "sparsify_distance": (0.0, 10.0, "[)"),
    "capacity": (1, 10_000_000, "[]"),
}


class ParamError(ValueError):
    """A parameter out of its domain; ``field`` names it, the message starts with it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def in_range(name: str, value: float, low: float, high: float, ends: str = "[]") -> None:
    """ParamError unless ``low (ends[0]) value (ends[1]) high``; brackets as in maths."""
    ok = math.isfinite(value) and (low <= value if ends[0] == "[" else low < value)
    ok = ok and (value <= high if ends[1] == "]" else value < high)
    if not ok:
        raise ParamError(
            name, f"{name} = {value!r} is out of range {ends[0]}{low:g}, {high:g}{ends[1]}"
        )


def _vector(name: str, value: Any, size: int, positive: bool = False) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == ():
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ParamError(name, f"{name} must have {size} components, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise ParamError(
            name, f"{name} must be finite{' and > 0' if positive else ''}, got {arr.tolist()}"
        )
    return tuple(float(v) for v in arr)


@dataclass(frozen=True, kw_only=True)
class LWRQParams:
    """The arguments of :class:`learner.lwrq.LWRQ` (their meaning is documented there).

    Domain: dims >= 1; weights finite and > 0 (a scalar: the same for every
    component); limits finite with high > low; the scalars within
    :data:`RANGES`. ``selector`` is checked by the learner class
    (``LWRQ.selectors``), which knows the names it implements.
    """

    state_dim: int
    action_dim: int
    state_weights: tuple[float, ...]
    action_weights: tuple[float, ...]
    h: float
    k: int = 20
    k_select: int = 10
    alpha: float
    gamma: float
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    sparsify_distance: float
    capacity: int
    selector: str = "nelder-mead"

    def __post_init__(self) -> None:
        if int(self.state_dim) < 1 or int(self.action_dim) < 1:
            raise ParamError(
                "state_dim",
                f"state_dim and action_dim must be >= 1, got {self.state_dim}, {self.action_dim}",
            )
        set_ = object.__setattr__
        set_(self, "state_dim", int(self.state_dim))
        set_(self, "action_dim", int(self.action_dim))
        for name, size, positive in (
            ("state_weights", self.state_dim, True),
            ("action_weights", self.action_dim, True),
            ("action_low", self.action_dim, False),
            ("action_high", self.action_dim, False),
        ):
            set_(self, name, _vector(name, getattr(self, name), size, positive))
        if any(hi <= lo for lo, hi in zip(self.action_low, self.action_high, strict=True)):
            raise ParamError(
                "action_high",
                f"action_high {list(self.action_high)} must "
                f"exceed action_low {list(self.action_low)}",
            )
        for name, (low, high, ends) in RANGES.items():
            value = getattr(self, name)
            in_range(name, float(value), low, high, ends)
            if isinstance(low, int) and value != int(value):
                raise ParamError(name, f"{name} = {value!r} must be a whole number")
            set_(self, name, type(low)(value))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, the constructor keywords of ``LWRQ`` (vectors as lists)."""
        return {
            f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
            for f in fields(self)
        }
