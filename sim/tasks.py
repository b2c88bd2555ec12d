"""Virtual target box, task specs, the demonstration catalogue and the reward.

Ch. 5.3.1: the target is a box large enough to surround the airship; it either
moves (speed commands, Ch. 6.1.1) or stands at a pose (waypoints, Ch. 6.1.2;
mission legs, Ch. 6.3). Task specs are the JSON of DESIGN.md §5:

- ``{"kind": "speed", "axis": "u"|"w"|"r", "value": v}``: the box starts at the
  start pose, is still for ``SPEED_ON_S``, moves with v (m/s along the start
  heading for u, m/s down for w, rad/s for r) until ``SPEED_OFF_S`` (two
  opposite steps with a phase lag) and then stands still until the end.
- ``{"kind": "waypoint", "x"?, "y"?, "z"?, "psi_deg"?}``: absolute NED; missing
  fields keep the start pose.
- ``{"kind": "mission", "legs": [{"turn_deg": d} | {"forward_m": d} |
  {"climb_m": d}, ...]}``: each leg is relative to the previous leg's box and
  starts when the previous box is reached.

Errors (``TaskError``) are target minus airship, in the airship's heading frame
(rotated by psi about z): dx forward, dy right, dz down (m); dpsi wrapped to
(-pi, pi] (rad); du, dv, dw (m/s) and dr (rad/s) are the box's velocity in the
heading frame minus the airship's body velocity.

Reached (box-sized tolerances, ``REACH_TOL``): the box is 6.0 m x 2.6 m x 2.4 m
around a 5.0 m x 1.6 m x ~1.6 m hull; the hull is inside it when its centre is
within |dx| <= 0.5 m, |dy| <= 0.5 m, |dz| <= 0.4 m and |dpsi| <= 10°
(a 10° yaw swings the 2.5 m half-hull by 0.43 m). A speed task counts as
reached only once its box has stopped; a mission once its last box is reached.
A flight ends when the task's time is up or when the airship leaves the hangar
(``sim.hangar``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim import tasks_kernel
from sim.flight_data import (
    ERROR_COLUMNS,
    REACH_TOL,
    REWARD_WEIGHTS,
    STATE_COLUMNS,
    TERM_COLUMNS,
    TERM_WEIGHTS,
    AirshipState,
    TaskError,
    reward_rate,
    term_rates,
    within_box,
)
from sim.hangar import HANGAR_HALF_WIDTH_M, HANGAR_HEIGHT_M, inside_hangar

SPEED_ON_S = 5.0  #: s, speed tasks: the box starts moving
SPEED_OFF_S = 30.0  #: s, speed tasks: the box stops (the second, opposite step)
SPEED_DURATION_S = 60.0  #: s, the 60 s episodes of Ch. 6.1.1
WAYPOINT_DURATION_S = 120.0  #: s, time for a waypoint demonstration
MISSION_LEG_S = 100.0  #: s, mission duration per leg
BOX_SIZE_M = (6.0, 2.6, 2.4)  #: box length, width, height (m), Ch. 5.3.1
MAX_SPEED = {"u": 0.4, "w": 0.3, "r": 0.4}  #: |value| limits of speed tasks (m/s, rad/s)
MAX_WAYPOINT_M = 50.0  #: |x|, |y|, |z| limit of waypoints (m): the virtual hall


@dataclass(frozen=True)
class TargetPose:
    """Target box pose (NED, m; psi rad) and its velocity (u m/s along psi, w m/s
    down, r rad/s)."""

    x: float
    y: float
    z: float
    psi: float
    u: float = 0.0
    w: float = 0.0
    r: float = 0.0


def wrap_angle(a: Any, xp: Any = math) -> Any:
    """Angle wrapped to (-pi, pi] (rad); ``xp`` = numpy wraps an array."""
    w = xp.fmod(a + math.pi, 2.0 * math.pi)
    return w + 2.0 * math.pi * (w <= 0.0) - math.pi


def _error_fields(
    x: Any,
    y: Any,
    z: Any,
    psi: Any,
    u: Any,
    v: Any,
    w: Any,
    r: Any,
    pose: TargetPose,
    xp: Any = math,
) -> tuple[Any, ...]:
    """The TaskError fields of airship positions, heading and speeds (floats, or arrays
    with ``xp`` = numpy) relative to the box ``pose`` (heading frame)."""
    c, s = xp.cos(psi), xp.sin(psi)
    dn, de, dd = pose.x - x, pose.y - y, pose.z - z
    # box velocity, inertial, then into the airship's heading frame
    bn, be = pose.u * math.cos(pose.psi), pose.u * math.sin(pose.psi)
    return (
        c * dn + s * de,
        -s * dn + c * de,
        dd,
        wrap_angle(pose.psi - psi, xp),
        c * bn + s * be - u,
        -s * bn + c * be - v,
        pose.w - w,
        pose.r - r,
    )


def task_error(state: AirshipState, pose: TargetPose) -> TaskError:
    """The task error of ``state`` relative to the box ``pose`` (heading frame)."""
    return TaskError(
        *_error_fields(
            state.x, state.y, state.z, state.psi, state.u, state.v, state.w, state.r, pose
        )
    )


def task_error_rows(states: np.ndarray, pose: TargetPose) -> np.ndarray:
    """:func:`task_error` of AirshipState rows (n, 16) against one box ``pose``: TaskError
    rows (n, 8)."""
    x, y, z, psi, u, v, w, r = states[:, _ERROR_SOURCES].T
    return np.column_stack(_error_fields(x, y, z, psi, u, v, w, r, pose, xp=np))


#: the state columns task errors are made of: x, y, z, psi, u, v, w, r
_ERROR_SOURCES = np.array(
    [STATE_COLUMNS.index[name] for name in ("x", "y", "z", "psi", "u", "v", "w", "r")]
)


def reward(err: TaskError, state: AirshipState, legs_to_go: float = 0.0) -> float:
    """Reward rate (1/s) at one instant, the sum of every term of
    :data:`sim.flight_data.REWARD_TERMS` (:func:`sim.flight_data.reward_rate`, where
    the equation is) less ``legs_to_go``, a mission's progress term
    (:attr:`TaskRun.legs_to_go`, 0 for every other task); the return of a flight is
    sum(r * dt) (Eq. 2.1). Recordings, the learner and the UI all use this reward."""
    return float(reward_rate(state, err)) - legs_to_go


def leg_costs(spec: dict[str, Any]) -> tuple[float, ...]:
    """A mission's leg costs c_j (1/s): the position and heading terms of the reward
    for leg j's own displacement, c_j = w_p d_j^2 (forward or climb d_j, m) or
    w_h theta_j^2 (turn theta_j, rad); () for a task that is not a mission.

    While leg i is flown the reward carries legs_to_go = sum_{j > i} c_j, so a
    mission that never enters a leg's box pays every later leg's cost for as
    long as it flies, and entering a box trades c_{i+1} for the error to the
    next box, which starts at about the same rate: no mission scores better by
    stopping short of a box than by completing it.
    """
    if spec.get("kind") != "mission":
        return ()
    wp, wh = REWARD_WEIGHTS["position"], REWARD_WEIGHTS["heading"]
    costs = []
    for leg in spec["legs"]:
        ((key, value),) = leg.items()
        costs.append(wh * math.radians(value) ** 2 if key == "turn_deg" else wp * value**2)
    return tuple(costs)


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"task spec: {name} must be a finite number, got {value!r}")
    return float(value)


def _check_keys(spec: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = set(spec) - allowed
    if extra:
        raise ValueError(
            f"task spec: unknown key(s) {sorted(extra)} in {where}; allowed: {sorted(allowed)}"
        )


def normalise_spec(spec: Any) -> dict[str, Any]:
    """A validated copy of a task spec (DESIGN.md §5); ValueError naming the problem."""
    if not isinstance(spec, dict):
        raise ValueError(f"task spec must be a JSON object, got {type(spec).__name__}")
    kind = spec.get("kind")
    if kind == "speed":
        _check_keys(spec, {"kind", "axis", "value"}, "a speed task")
        axis = spec.get("axis")
        if axis not in MAX_SPEED:
            raise ValueError(f"task spec: speed axis must be 'u', 'w' or 'r', got {axis!r}")
        value = _finite("value", spec.get("value"))
        if value == 0.0 or abs(value) > MAX_SPEED[axis]:
            raise ValueError(
                f"task spec: speed value must be non-zero with |value| <= "
                f"{MAX_SPEED[axis]} for axis {axis}, got {value}"
            )
        return {"kind": "speed", "axis": axis, "value": value}
    if kind == "waypoint":
        _check_keys(spec, {"kind", "x", "y", "z", "psi_deg"}, "a waypoint")
        out: dict[str, Any] = {"kind": "waypoint"}
        for key in ("x", "y", "z"):
            if key in spec:
                out[key] = _finite(key, spec[key])
                if abs(out[key]) > MAX_WAYPOINT_M:
                    raise ValueError(f"task spec: |{key}| must be <= {MAX_WAYPOINT_M} m")
        if "psi_deg" in spec:
            out["psi_deg"] = _finite("psi_deg", spec["psi_deg"])
            if abs(out["psi_deg"]) > 180.0:
                raise ValueError("task spec: psi_deg must be within [-180, 180]")
        if len(out) == 1:
            raise ValueError("task spec: a waypoint needs at least one of x, y, z, psi_deg")
        return out
    if kind == "mission":
        _check_keys(spec, {"kind", "legs"}, "a mission")
        legs = spec.get("legs")
        if not isinstance(legs, list) or not legs:
            raise ValueError("task spec: mission legs must be a non-empty list")
        clean = []
        for i, leg in enumerate(legs):
            if not isinstance(leg, dict) or len(leg) != 1:
                raise ValueError(
                    f"task spec: mission leg {i} must have exactly one of "
                    "turn_deg, forward_m, climb_m"
                )
            ((key, value),) = leg.items()
            if key not in ("turn_deg", "forward_m", "climb_m"):
                raise ValueError(f"task spec: mission leg {i} has unknown key {key!r}")
            v = _finite(f"legs[{i}].{key}", value)
            limit = 180.0 if key == "turn_deg" else MAX_WAYPOINT_M
            if abs(v) > limit:
                raise ValueError(f"task spec: legs[{i}].{key} must be within ±{limit}")
            clean.append({key: v})
        return {"kind": "mission", "legs": clean}
    raise ValueError(f"task spec: kind must be 'speed', 'waypoint' or 'mission', got {kind!r}")


def _spec_id(spec: dict[str, Any]) -> str:
    kind = spec["kind"]
    if kind == "speed":
        return f"speed-{spec['axis']}{spec['value']:+.2f}"
    if kind == "waypoint":
        parts = [f"{k}{spec[k]:+.1f}" for k in ("x", "y", "z") if k in spec]
        if "psi_deg" in spec:
            parts.append(f"psi{spec['psi_deg']:+.0f}")
        return "waypoint-" + "-".join(parts)
    codes = {"turn_deg": "turn", "forward_m": "fwd", "climb_m": "climb"}
    legs = [f"{codes[k]}{v:+g}" for leg in spec["legs"] for k, v in leg.items()]
    return "mission-" + "-".join(legs)


def _describe(spec: dict[str, Any]) -> str:
    kind = spec["kind"]
    if kind == "speed":
        unit = "rad/s" if spec["axis"] == "r" else "m/s"
        what = {"u": "forward speed", "w": "vertical (down) speed", "r": "yaw rate"}
        return (
            f"hold {what[spec['axis']]} {spec['value']:+.2f} {unit} with the moving box "
            f"from {SPEED_ON_S:g} s to {SPEED_OFF_S:g} s, then stop in it (Ch. 6.1.1)"
        )
    if kind == "waypoint":
        parts = [f"{k} = {spec[k]:g} m" for k in ("x", "y", "z") if k in spec]
        if "psi_deg" in spec:
            parts.append(f"psi = {spec['psi_deg']:g}°")
        return "fly into the box at " + ", ".join(parts) + " (NED; Ch. 6.1.2)"
    words = {"turn_deg": "turn {:+g}°", "forward_m": "forward {:g} m", "climb_m": "climb {:+g} m"}
    legs = [words[k].format(v) for leg in spec["legs"] for k, v in leg.items()]
    return "mission: " + ", then ".join(legs) + " (Ch. 6.3)"


@dataclass(frozen=True)
class Task:
    """A task: its id, validated spec, description and episode length."""

    id: str
    spec: dict[str, Any]
    description: str
    duration_s: float

    def start(self, state: AirshipState) -> TaskRun:
        """Begin the task from ``state`` (its time and pose are the start)."""
        return TaskRun(self, state)


class TaskRun:
    """One flight of a task: the box pose over time, the error, reached/finished."""

    def __init__(self, task: Task, state: AirshipState) -> None:
        self.task = task
        self.t0 = state.t
        self.start_pose = TargetPose(state.x, state.y, state.z, state.psi)
        self.leg = 0
        spec = task.spec
        if spec["kind"] == "waypoint":
            self._poses = [
                TargetPose(
                    spec.get("x", state.x),
                    spec.get("y", state.y),
                    spec.get("z", state.z),
                    math.radians(spec["psi_deg"]) if "psi_deg" in spec else state.psi,
                )
            ]
        elif spec["kind"] == "mission":
            self._poses = []
            box = self.start_pose
            for leg in spec["legs"]:
                box = apply_leg(box, leg)
                self._poses.append(box)
        else:
            self._poses = []
        self.pose = self.pose_at(state.t)
        self._last: tuple[AirshipState | None, TargetPose, TaskError | None] = (
            state,
            self.pose,
            task_error(state, self.pose),
        )
        self._leg_costs = leg_costs(task.spec)
        self._kernel_task = self._kernel_arguments()
        self.reached = False
        self.time_reached_s: float | None = None
        #: task time (s) at which the airship left the hangar (``sim.hangar``), or None
        self.left_hangar_s: float | None = None
        self.finished = False

    def pose_at(self, t: float) -> TargetPose:
        """The box pose at time ``t`` (s) for the current leg."""
        spec = self.task.spec
        if spec["kind"] != "speed":
            return self._poses[self.leg]
        tau = t - self.t0
        moved = spec["value"] * min(max(tau - SPEED_ON_S, 0.0), SPEED_OFF_S - SPEED_ON_S)
        moving = SPEED_ON_S <= tau < SPEED_OFF_S
        speed = spec["value"] if moving else 0.0
        s0 = self.start_pose
        if spec["axis"] == "u":
            return TargetPose(
                s0.x + moved * math.cos(s0.psi),
                s0.y + moved * math.sin(s0.psi),
                s0.z,
                s0.psi,
                u=speed,
            )
        if spec["axis"] == "w":
            return TargetPose(s0.x, s0.y, s0.z + moved, s0.psi, w=speed)
        return TargetPose(s0.x, s0.y, s0.z, wrap_angle(s0.psi + moved), r=speed)

    def update(self, state: AirshipState) -> TargetPose:
        """Advance to ``state.t``: the box pose, mission legs, reached, finished."""
        tau = state.t - self.t0
        self.pose = self.pose_at(state.t)
        err = task_error(state, self.pose)
        kind = self.task.spec["kind"]
        if kind == "mission" and err.inside() and self.leg < len(self._poses) - 1:
            self.leg += 1
            self.pose = self.pose_at(state.t)
            err = task_error(state, self.pose)
        self._last = (state, self.pose, err)
        inside = err.inside()
        box_final = tau >= SPEED_OFF_S if kind == "speed" else self.leg == len(self._poses) - 1
        self.reached = box_final and inside
        if self.reached and self.time_reached_s is None:
            self.time_reached_s = tau
        if self.left_hangar_s is None and not inside_hangar(state.x, state.y, state.z):
            self.left_hangar_s = tau
        self.finished = tau >= self.task.duration_s - 1e-9 or self.left_hangar_s is not None
        return self.pose

    def _kernel_arguments(self) -> tuple[Any, ...]:
        """The task as :func:`sim.tasks_kernel.update_block_final` reads it (its docstring)."""
        spec = self.task.spec
        kind = {
            "waypoint": tasks_kernel.KIND_WAYPOINT,
            "mission": tasks_kernel.KIND_MISSION,
            "speed": tasks_kernel.KIND_SPEED,
        }[spec["kind"]]
        s0 = self.start_pose
        legs = max(len(self._poses), 1)
        return (
            float(self.t0),
            float(self.task.duration_s),
            kind,
            tasks_kernel.AXES.get(spec.get("axis", "u"), 0),
            float(spec.get("value", 0.0)),
            np.array([SPEED_ON_S, SPEED_OFF_S]),
            np.array([s0.x, s0.y, s0.z, s0.psi], dtype=float),
            np.array([[p.x, p.y, p.z, p.psi] for p in self._poses], dtype=float).reshape(-1, 4),
            np.array([float(sum(self._leg_costs[j + 1 :])) for j in range(legs)]),
            np.array(REACH_TOL),
            np.array([HANGAR_HALF_WIDTH_M, HANGAR_HEIGHT_M]),
        )

    def update_rows(
        self, states: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update` for each of consecutive AirshipState rows (n, 16) in turn, up to
        the row where the flight finishes (time up or out of the hangar) if it does:
        the TaskError rows (m, 8), :attr:`legs_to_go` (m,), the reward's terms (m, k)
        (``sim.flight_data.term_rates``) and :attr:`reached` (m,) (inside the final box)
        after each, m <= n. One compiled call (:func:`sim.tasks_kernel.update_block_final`);
        :meth:`update_rows_numpy` is its reference."""
        n = states.shape[0]
        errors, legs = np.empty((n, 8)), np.empty(n)
        terms = np.empty((n, len(TERM_WEIGHTS)))
        final = np.empty(n, dtype=np.bool_)
        t0, duration, kind, axis, value, on_off, start, poses, to_go, tol, hall = self._kernel_task
        m, self.leg, first_reached, reached, first_out = tasks_kernel.update_block_final(
            states, t0, duration, kind, axis, value, on_off, start, poses, self.leg, to_go,
            tol, hall, TERM_COLUMNS, TERM_WEIGHTS, errors, legs, terms, final,
        )  # fmt: skip
        if first_reached >= 0 and self.time_reached_s is None:
            self.time_reached_s = float(states[first_reached, 0] - t0)
        self.reached = bool(reached)
        if first_out >= 0 and self.left_hangar_s is None:
            self.left_hangar_s = float(states[first_out, 0] - t0)
        tau = float(states[m - 1, 0] - t0)
        self.finished = bool(tau >= duration - 1e-9 or self.left_hangar_s is not None)
        self.pose = self.pose_at(float(states[m - 1, 0]))
        self._last = (None, self.pose, None)  # error() computes the last state's afresh
        if m < n:
            return errors[:m], legs[:m], terms[:m], final[:m]
        return errors, legs, terms, final

    def update_rows_numpy(
        self, states: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update_rows` in numpy, its reference: vectorised over the rows of one
        box (a waypoint, a mission leg); a speed task's moving box goes row by row
        through :meth:`update`."""
        errors, legs, final = self._update_rows_numpy(states)
        return errors, legs, term_rates(states[: errors.shape[0]], errors), final

    def _update_rows_numpy(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = states[:, 0] - self.t0
        col = STATE_COLUMNS.index
        out = ~inside_hangar(states[:, col["x"]], states[:, col["y"]], states[:, col["z"]])
        ends = np.flatnonzero(out | (tau >= self.task.duration_s - 1e-9))
        m = int(ends[0]) + 1 if ends.size else states.shape[0]
        states, tau = states[:m], tau[:m]
        if self.task.spec["kind"] == "speed":
            return self._update_each(states)
        errors, legs, leg = np.empty((m, 8)), np.empty(m), np.empty(m, dtype=int)
        last = len(self._poses) - 1
        e = ERROR_COLUMNS.index
        start, check = 0, 0  # rows from start use the current box; a leg may end from check
        while start < m:
            errors[start:] = task_error_rows(states[start:], self._poses[self.leg])
            legs[start:], leg[start:] = self.legs_to_go, self.leg
            if self.task.spec["kind"] != "mission" or self.leg == last:
                break
            rows = errors[check:]
            inside = np.flatnonzero(
                within_box(rows[:, e["dx"]], rows[:, e["dy"]], rows[:, e["dz"]], rows[:, e["dpsi"]])
            )
            if not inside.size:
                break
            start = check + int(inside[0])  # this row enters the box: the next leg from here
            self.leg += 1
            check = start + 1
        inside = within_box(
            errors[:, e["dx"]], errors[:, e["dy"]], errors[:, e["dz"]], errors[:, e["dpsi"]]
        )
        reached = inside & (leg == last)
        if reached.any() and self.time_reached_s is None:
            self.time_reached_s = float(tau[np.argmax(reached)])
        self.reached = bool(reached[-1])
        if out[:m].any() and self.left_hangar_s is None:
            self.left_hangar_s = float(tau[np.argmax(out[:m])])
        self.finished = bool(
            tau[-1] >= self.task.duration_s - 1e-9 or self.left_hangar_s is not None
        )
        self.pose = self.pose_at(float(states[-1, 0]))
        self._last = (None, self.pose, None)  # error() computes the last state's afresh
        return errors, legs, np.asarray(reached)

    def _update_each(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        errors, legs = np.empty((states.shape[0], 8)), np.empty(states.shape[0])
        final = np.empty(states.shape[0], dtype=np.bool_)
        for i, row in enumerate(states):
            state = AirshipState(*row.tolist())
            self.update(state)
            err = self.error(state)
            errors[i] = [getattr(err, name) for name in ERROR_COLUMNS.names]
            legs[i] = self.legs_to_go
            final[i] = self.reached
        return errors, legs, final

    @property
    def legs_to_go(self) -> float:
        """The progress term of the reward (1/s): the costs of the legs after the
        current one (:func:`leg_costs`); 0 for tasks that are not missions."""
        return float(sum(self._leg_costs[self.leg + 1 :]))

    def error(self, state: AirshipState) -> TaskError:
        """The task error of ``state`` against the current box (heading frame)."""
        last_state, last_pose, last_err = self._last
        if state is last_state and self.pose is last_pose and last_err is not None:
            return last_err  # computed by update() for this very state
        return task_error(state, self.pose)


def apply_leg(box: TargetPose, leg: dict[str, float]) -> TargetPose:
    """The box after one mission leg ``{"turn_deg" | "forward_m" | "climb_m": value}``
    from ``box`` (forward along its heading ψ; climb is −z, NED)."""
    ((key, value),) = leg.items()
    if key == "turn_deg":
        return TargetPose(box.x, box.y, box.z, wrap_angle(box.psi + math.radians(value)))
    if key == "forward_m":
        return TargetPose(
            box.x + value * math.cos(box.psi), box.y + value * math.sin(box.psi), box.z, box.psi
        )
    return TargetPose(box.x, box.y, box.z - value, box.psi)


def _duration(spec: dict[str, Any]) -> float:
    if spec["kind"] == "speed":
        return SPEED_DURATION_S
    if spec["kind"] == "waypoint":
        return WAYPOINT_DURATION_S
    return MISSION_LEG_S * len(spec["legs"])


def _catalogue_specs() -> list[dict[str, Any]]:
    specs: list[dict[str, Any]] = []
    for axis in ("u", "w", "r"):  # Figs. 6.2-6.13
        for magnitude in (0.10, 0.15):
            for sign in (1.0, -1.0):
                specs.append({"kind": "speed", "axis": axis, "value": sign * magnitude})
    for x in (7.0, 3.5, -7.0, -3.5):  # Figs. 6.14-6.17
        specs.append({"kind": "waypoint", "x": x})
    for z in (-1.0, -3.5, -6.5, -9.0):  # Figs. 6.18-6.21
        specs.append({"kind": "waypoint", "z": z})
    for psi in (45.0, 90.0, -45.0, -90.0):  # Figs. 6.22-6.25
        specs.append({"kind": "waypoint", "psi_deg": psi})
    return specs


def _make(spec: dict[str, Any], task_id: str | None = None) -> Task:
    clean = normalise_spec(spec)
    return Task(
        id=task_id or _spec_id(clean),
        spec=clean,
        description=_describe(clean),
        duration_s=_duration(clean),
    )


#: the 24 demonstrations of Ch. 6.1 and the 3D mission of Ch. 6.3, by id
CATALOGUE: dict[str, Task] = {t.id: t for t in (_make(s) for s in _catalogue_specs())}
CATALOGUE["mission-3d"] = _make(
    {"kind": "mission", "legs": [{"turn_deg": -30.0}, {"forward_m": 7.0}, {"climb_m": -2.0}]},
    "mission-3d",
)


def make_task(task: str | dict[str, Any]) -> Task:
    """A task from a catalogue id or a spec dict (DESIGN.md §5); ValueError naming the problem."""
    if isinstance(task, str):
        if task not in CATALOGUE:
            raise ValueError(f"unknown task id {task!r}; known: {', '.join(CATALOGUE)}")
        return CATALOGUE[task]
    clean = normalise_spec(task)
    for known in CATALOGUE.values():
        if known.spec == clean:
            return known
    return _make(clean)
