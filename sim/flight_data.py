"""The flight data, once: the state and task-error records with their units, named
columns over rows of them, the reward as named terms, and the attitude conversions.

Recordings (``/airship/state`` rows), the learner's features, replay and the
reproduce cases all read state rows (…, 16) in :class:`AirshipState` field
order and error rows (…, 8) in :class:`TaskError` field order; the column
maps :data:`STATE_COLUMNS` and :data:`ERROR_COLUMNS` name their columns.
Frames and units: DESIGN.md §2 (NED inertial, body x forward / y right /
z down, SI units).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, field, fields
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray


def _unit(text: str, **kwargs: Any) -> Any:
    return field(metadata={"unit": text}, **kwargs)


@dataclass(frozen=True, slots=True)
class AirshipState:
    """One sample of the airship state (the ``/airship/state`` fields, DESIGN.md §4);
    thrust_main, tilt and thrust_tail are the actuators' actual values."""

    t: float = _unit("s since session start")
    x: float = _unit("m, NED north")
    y: float = _unit("m, NED east")
    z: float = _unit("m, NED down")
    phi: float = _unit("rad, roll")
    theta: float = _unit("rad, pitch")
    psi: float = _unit("rad, yaw")
    u: float = _unit("m/s, body x")
    v: float = _unit("m/s, body y")
    w: float = _unit("m/s, body z")
    p: float = _unit("rad/s, body roll rate")
    q: float = _unit("rad/s, body pitch rate")
    r: float = _unit("rad/s, body yaw rate")
    thrust_main: float = _unit("N, actual main thrust T_M")
    tilt: float = _unit("rad, actual thrust tilt mu")
    thrust_tail: float = _unit("N, actual tail thrust T_T")

    def as_dict(self) -> dict[str, float]:
        """The fields as a dict of floats, in field order."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def as_array(self) -> np.ndarray:
        """The 16 fields as a float array, in field order (recordings' state row)."""
        return np.array(astuple(self), dtype=float)


#: inside the box (``TaskError.inside``): |dx|, |dy|, |dz| (m), |dpsi| (rad); see sim.tasks
REACH_TOL = (0.5, 0.5, 0.4, math.radians(10.0))


def within_box(dx: Any, dy: Any, dz: Any, dpsi: Any) -> Any:
    """Inside the box (``REACH_TOL``) for these errors (m, rad): floats give a bool, arrays
    (the columns of error rows) an array of them."""
    tx, ty, tz, tpsi = REACH_TOL
    return (abs(dx) <= tx) & (abs(dy) <= ty) & (abs(dz) <= tz) & (abs(dpsi) <= tpsi)


@dataclass(frozen=True)
class TaskError:
    """Target minus airship in the airship's heading frame (rotated by psi about z);
    du, dv, dw, dr: the box's velocity in that frame minus the airship's body velocity."""

    dx: float = _unit("m, task error forward (heading frame)")
    dy: float = _unit("m, task error right (heading frame)")
    dz: float = _unit("m, task error down")
    dpsi: float = _unit("rad, heading error wrapped to (-pi, pi]")
    du: float = _unit("m/s, box minus airship speed, forward", default=0.0)
    dv: float = _unit("m/s, box minus airship speed, right", default=0.0)
    dw: float = _unit("m/s, box minus airship speed, down", default=0.0)
    dr: float = _unit("rad/s, box minus airship yaw rate", default=0.0)

    def inside(self) -> bool:
        """True when the airship is inside the box (``REACH_TOL``, :func:`within_box`)."""
        return bool(within_box(self.dx, self.dy, self.dz, self.dpsi))


class Columns:
    """The named columns of rows (…, n) in the field order of ``record`` (a dataclass).

    ``cols.names`` the field names, ``cols.units`` their units, ``cols.index``
    name → column; ``cols(rows, name)`` is that column of ``rows`` (a view).
    """

    def __init__(self, record: type) -> None:
        self.names: tuple[str, ...] = tuple(f.name for f in fields(record))
        self.units: dict[str, str] = {f.name: f.metadata["unit"] for f in fields(record)}
        self.index: dict[str, int] = {name: i for i, name in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.names)

    def __call__(self, rows: Any, name: str) -> NDArray[np.float64]:
        return np.asarray(rows)[..., self.index[name]]


STATE_COLUMNS = Columns(AirshipState)
ERROR_COLUMNS = Columns(TaskError)
#: the AirshipState / TaskError field names, in order (the row layouts)
STATE_FIELDS = STATE_COLUMNS.names
ERROR_FIELDS = ERROR_COLUMNS.names
#: every state and error field's unit (the recording schema's descriptions)
UNITS: dict[str, str] = {**STATE_COLUMNS.units, **ERROR_COLUMNS.units}


# ---- the reward ------------------------------------------------------------------------------

#: reward weights: position (1/(m² s)), heading (1/(rad² s)), speeds (s/m²), angular rates
#: (s/rad²), each making its terms 1/s
REWARD_WEIGHTS = {"position": 1.0, "heading": 1.0, "speed": 0.2, "rate": 0.2}

#: the reward's terms, one per squared field: name → (weight, where the field lives). The
#: speed errors are relative to the box; the box never rolls or pitches, so p and q are the
#: airship's own (``state``).
REWARD_TERMS: dict[str, tuple[str, str]] = {
    "dx": ("position", "error"), "dy": ("position", "error"), "dz": ("position", "error"),
    "dpsi": ("heading", "error"),
    "du": ("speed", "error"), "dv": ("speed", "error"), "dw": ("speed", "error"),
    "dr": ("rate", "error"), "p": ("rate", "state"), "q": ("rate", "state"),
}  # fmt: skip


@lru_cache(maxsize=16)
def _plan(terms: tuple[str, ...]) -> tuple[tuple[float, tuple[tuple[str, bool], ...]], ...]:
    """(weight, ((field, from state?), ...)) per weight, in the order of the sums."""
    unknown = sorted(set(terms) - set(REWARD_TERMS))
    if unknown:
        raise ValueError(f"unknown reward term(s) {unknown}; known: {list(REWARD_TERMS)}")
    plan = []
    for weight, w in REWARD_WEIGHTS.items():
        members = tuple(
            (name, where == "state")
            for name, (g, where) in REWARD_TERMS.items()
            if g == weight and name in terms
        )
        if members:
            plan.append((w, members))
    return tuple(plan)


def reward_rate(state: Any, error: Any, terms: tuple[str, ...] = tuple(REWARD_TERMS)) -> Any:
    """The reward rate (1/s) of the named ``terms``, −Σ_weight w Σ_(its terms) field².

    ``state``/``error``: an AirshipState and a TaskError (→ float) or rows
    (…, 16) and (…, 8) (→ array, vectorised). With every term it is the
    reward (:func:`sim.reward`):

        r = −[ (dx² + dy² + dz²) + dψ² + 0.2 (du² + dv² + dw²) + 0.2 (dr² + p² + q²) ]

    in the spirit of Eqs. (4.4) and (4.6); a flight's return is Σ r·dt (Eq. 2.1).
    """
    plan = _plan(tuple(terms))
    total: Any = None
    if isinstance(state, AirshipState) and isinstance(error, TaskError):
        for w, members in plan:
            part: Any = None
            for name, of_state in members:
                sq = getattr(state if of_state else error, name) ** 2
                part = sq if part is None else part + sq
            total = w * part if total is None else total + w * part
        return -total
    s, e = np.asarray(state, dtype=float), np.asarray(error, dtype=float)
    for w, members in plan:
        part = None
        for name, of_state in members:
            sq = (STATE_COLUMNS(s, name) if of_state else ERROR_COLUMNS(e, name)) ** 2
            part = sq if part is None else part + sq
        total = w * part if total is None else total + w * part
    return -total


def _term_plan() -> tuple[np.ndarray, np.ndarray]:
    """Where each REWARD_TERMS field sits in [state row | error row] (24 columns), and −w."""
    where = [
        STATE_COLUMNS.index[name]
        if at == "state"
        else len(STATE_COLUMNS) + ERROR_COLUMNS.index[name]
        for name, (_, at) in REWARD_TERMS.items()
    ]
    weights = [-REWARD_WEIGHTS[weight] for weight, _ in REWARD_TERMS.values()]
    return np.array(where), np.array(weights)


#: each REWARD_TERMS field's column of [state row | error row] (24), and its −w
TERM_COLUMNS, TERM_WEIGHTS = _term_plan()


def term_rates(states: Any, errors: Any) -> NDArray[np.float64]:
    """Each term of :data:`REWARD_TERMS` as its own rate (1/s), −w·field², for state rows
    (n, 16) and error rows (n, 8): (n, len(REWARD_TERMS)), columns in REWARD_TERMS' order.
    A row's sum is :func:`reward_rate`'s (to rounding: the sums are in another order)."""
    rows = np.hstack([np.asarray(states, float), np.asarray(errors, float)])
    picked = rows[:, TERM_COLUMNS]
    return np.asarray(TERM_WEIGHTS * picked * picked)


# ---- attitude --------------------------------------------------------------------------------


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Body → NED rotation of the 3-2-1 Euler angles (Eq. 5.13) as (x, y, z, w).

    q = q_z(psi) ⊗ q_y(theta) ⊗ q_x(phi); angles in rad.
    """
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """psi (rad) of a body → NED quaternion, the inverse of :func:`euler_to_quaternion`."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
