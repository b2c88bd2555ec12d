"""The tuned feedback controller: the reference line a learner is measured against.

A saturated speed-loop controller that flies through the same sticks as the
learner (``command_to_sticks``, whole µs, ``sticks_to_command``), deciding
every ``DECISION_S`` and holding its sticks in between. Per axis of the
heading-frame error e (``sim.tasks.task_error``; x and y of the yaw pivot
``pivot_m`` ahead of the CB, as the synthetic pilot places them), the target
speed is

    v_d = v_box + sign(e) min(k |e|, √(2 A |e|), v_max)

(a proportional term, the braking curve of a constant deceleration A, a cap;
e is first led by ``lead_s`` of the current speed, e − v lead, for the actuator
lags), then drag feed-forward and a speed loop give the force

    F_x = c_u |u_d| u_d + k_u (u_d − u),  F_down = c_w |w_d| w_d + k_w (w_d − w),
    N_z = c_r r_d + k_r (r_d − r)        (Eqs. 5.7-5.8)

(F_x, −F_down) becomes the main thrust T_M and the tilt μ within the tilt
range (beyond the end stops one axis is served: the vertical with the ducts
straight up or down, or the forward at the end stop pushing most along F_x,
whichever error outweighs the other, ``z_first``, with ``hold`` as hysteresis),
with the throttle cut while the ducts swing more than ``swing_deg`` from where they
are; the yaw moment becomes the tail thrust T_T = N_z / x_T (Eq. 5.17). On a
mission's box that is not the last, e is taken to a point ``ahead`` on the way
to the next box and the target speeds carry on towards it (``carry``, not on an
axis already past the box), so the airship passes through the box rather than
settling in it. The
gains are per task family (:func:`family`), in ``sim/controller_gains.json``
(the tuning script: ``server/cli/controller_tuning.py``). The law is compiled
(``sim.controller_kernel``), and so is a whole flight of it (:func:`fly`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from functools import cached_property, lru_cache
from importlib import resources
from typing import Any, Protocol

import numpy as np

from sim.airship import Command
from sim.controller_kernel import GAIN_NAMES, fly_kernel, law, next_step
from sim.flight_data import TERM_COLUMNS, TERM_WEIGHTS, AirshipState, TaskError
from sim.flight_step import FlightStepper
from sim.params import AirshipParams
from sim.tasks import TargetPose, Task, apply_leg, wrap_angle
from sim.thrusters import command_to_sticks

#: s, the controller decides every 0.2 s, the learner's decision period
DECISION_S = 0.2
#: the task families that have their own gains (``controller_gains.json``)
FAMILIES = ("waypoint-x", "waypoint-z", "waypoint-psi", "mission", "speed")

Sticks = tuple[int, int, int]


@dataclass(frozen=True)
class Gains:
    """The controller's gains (SI units).

    Per axis x (forward), z (down), psi (yaw): ``k_*`` the proportional gain
    (1/s), ``a_*`` the braking deceleration A of √(2A|e|) (m/s², rad/s²), ``v_*``
    the speed cap (m/s, rad/s), ``kv_*`` the speed loop (N s/m, N m s/rad).
    ``lead_s`` the error's lead (s); ``pivot_m`` the yaw pivot ahead of the CB
    (m); ``swing_deg`` the duct swing beyond which the throttle is cut (°);
    ``z_first`` how much the vertical error outweighs the forward one when the
    force is beyond the tilt range (the errors relative to the box's 0.4 m and
    0.5 m); ``steer`` the heading offset per unit of atan(dy/dx) towards a box
    off to the side; ``lateral`` the forward move per metre of lateral error in
    the box's frame while the heading is off (× sin dψ); ``side`` the heading
    offset (rad/m) that turns a lateral error of a still box into one the
    lateral term flies off (within 15°); ``side_u`` the forward move per metre of it;
    ``min_thrust_N`` and ``min_tail_N`` the smallest main and tail thrusts worth
    commanding (N). A mission's way to its next box, step (m, rad, heading frame):
    ``ahead`` the share of it added to the errors (within 0.8 of the box's
    tolerances), ``carry`` the speed through the box towards the next one per unit
    of it (1/s; within the target speed of 0.8 of the tolerances, and none on an
    axis already past the box by 0.8 of its tolerance); 0 for the last box and
    every other task. ``hold`` the hysteresis of the end stops: beyond the tilt
    range the axis whose duct angle is farther from the ducts' tilt is served only
    once its weighted error is ``hold`` times the other's.
    """

    k_x: float = 0.30
    a_x: float = 0.06
    v_x: float = 0.45
    kv_x: float = 3.0
    k_z: float = 0.40
    a_z: float = 0.08
    v_z: float = 0.35
    kv_z: float = 6.0
    k_psi: float = 0.8
    a_psi: float = 0.04
    v_psi: float = 0.35
    kv_psi: float = 6.0
    lead_s: float = 0.4
    pivot_m: float = 0.6
    swing_deg: float = 25.0
    z_first: float = 1.0
    steer: float = 0.5
    lateral: float = 1.0
    side: float = 0.0
    side_u: float = 0.0
    min_thrust_N: float = 0.01
    min_tail_N: float = 0.004
    ahead: float = 0.0
    carry: float = 0.0
    hold: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"Gains.{f.name} must be a finite number >= 0, got {value!r}")

    @classmethod
    def from_dict(cls, values: dict[str, float]) -> Gains:
        """Gains from a dict of some of the fields (the rest default); ValueError on others."""
        unknown = sorted(set(values) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"unknown gain(s) {unknown}")
        return replace(cls(), **{k: float(v) for k, v in values.items()})

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def vector(self) -> np.ndarray:
        """The gains in ``sim.controller_kernel.GAIN_NAMES`` order, as the kernel reads them."""
        return np.array([getattr(self, name) for name in GAIN_NAMES], dtype=np.float64)


def hand_gains(params: AirshipParams | None = None) -> Gains:
    """Gains from the physics alone, the tuning's start.

    A = a share of what the actuators give: forward F/m with the ducts back at
    μ_max (|cos μ_max| T_max / m), vertical T_max / m, yaw |x_T| T_T,max / I_zz;
    the caps at 0.8 of the steady speeds where the drag takes the whole force.
    """
    p = params if params is not None else AirshipParams()
    T = p.max_main_thrust_N
    lo, hi = p.tail_thrust_range_N
    a_x = abs(math.cos(p.mu_max)) * T / p.m
    a_z = T / p.m
    a_psi = abs(p.x_T) * min(abs(lo), hi) / p.I_zz
    return replace(
        Gains(),
        a_x=0.7 * a_x,
        a_z=0.7 * a_z,
        a_psi=0.7 * a_psi,
        v_x=0.8 * math.sqrt(T / p.c_u),
        v_z=0.8 * math.sqrt(T / p.c_w),
        v_psi=0.8 * abs(p.x_T) * min(abs(lo), hi) / p.c_r,
    )


def family(task: Task) -> str:
    """The task family whose gains fly ``task``: a one-axis waypoint its axis
    (``waypoint-x`` for x or y), every other waypoint and mission ``mission``,
    a speed task ``speed``."""
    spec = task.spec
    if spec["kind"] == "waypoint":
        axes = [k for k in ("x", "y", "z", "psi_deg") if k in spec]
        if len(axes) == 1:
            return {
                "x": "waypoint-x",
                "y": "waypoint-x",
                "z": "waypoint-z",
                "psi_deg": "waypoint-psi",
            }[axes[0]]
        return "mission"
    return "mission" if spec["kind"] == "mission" else "speed"


@lru_cache(maxsize=1)
def gains_table() -> dict[str, Any]:
    """The shipped ``controller_gains.json``: per family its gains and how they were tuned."""
    text = resources.files("sim").joinpath("controller_gains.json").read_text(encoding="utf-8")
    table: dict[str, Any] = json.loads(text)
    return table


def family_gains(name: str) -> Gains:
    """The shipped gains of family ``name`` (:data:`FAMILIES`)."""
    if name not in FAMILIES:
        raise ValueError(f"unknown controller family {name!r}; known: {', '.join(FAMILIES)}")
    entry = gains_table()["families"].get(name)
    return hand_gains() if entry is None else Gains.from_dict(entry["gains"])


def airship_vector(params: AirshipParams) -> np.ndarray:
    """The airship as ``sim.controller_kernel`` reads it: c_u, c_w, c_r, x_T, μ_min, μ_max,
    T_max and the tail thrust range (lo, hi)."""
    lo, hi = params.tail_thrust_range_N
    return np.array(
        [params.c_u, params.c_w, params.c_r, params.x_T, params.mu_min, params.mu_max,
         params.max_main_thrust_N, lo, hi],
        dtype=np.float64,
    )  # fmt: skip


class FeedbackController:
    """The controller of the module docstring, deciding every :data:`DECISION_S`.

    ``sticks(t, state, error)`` is called at every physics step (as the
    learner's ``AirshipController.sticks``) and returns the (main, tilt, tail)
    pulse widths, whole µs; ``decisions`` counts the decisions so far.
    """

    def __init__(
        self, gains: Gains, params: AirshipParams | None = None, task: Task | None = None
    ) -> None:
        self.gains = gains
        self.params = params if params is not None else AirshipParams()
        self.decisions = 0
        self._t_decision: float | None = None
        self._sticks: Sticks = (1000, 1500, 1500)
        self._last_mu = 0.0
        self._g = gains.vector()
        self._C = airship_vector(self.params)
        #: a mission's legs, for the way to its next box (``ahead``); its boxes (legs, 4)
        #: from the first decision's, and the leg flown
        self._legs = (
            task.spec["legs"] if task is not None and task.spec["kind"] == "mission" else None
        )
        self._poses: np.ndarray | None = None
        self._leg = 0
        self._step = np.zeros(4)

    def sticks(self, t: float, state: AirshipState, error: TaskError) -> Sticks:
        """The pulse widths (µs) at sim time ``t`` (s); a new decision every period."""
        if self._t_decision is None or t >= self._t_decision + DECISION_S - 1e-9:
            cmd = self.command(state, error)
            us = command_to_sticks(cmd, self.params)
            self._sticks = (round(us[0]), round(us[1]), round(us[2]))
            self._t_decision = t
            self.decisions += 1
        return self._sticks

    def command(self, state: AirshipState, err: TaskError) -> Command:
        """The actuator command for ``state`` against the box (the module docstring;
        ``sim.controller_kernel.law``)."""
        e = np.array([err.dx, err.dy, err.dz, err.dpsi, err.du, err.dv, err.dw, err.dr])
        self._next_step(state, err)
        T_M, mu, T_T, self._last_mu = law(
            self._g, self._C, state.u, state.w, state.r, state.tilt, e, self._step, self._last_mu
        )
        return Command(thrust_main=T_M, tilt=mu, thrust_tail=T_T)

    def _next_step(self, state: AirshipState, err: TaskError) -> None:
        """``_step``: a mission's next box less the current one (``next_step``), the
        current box the first of the legs from the one flown whose pose is the box
        that ``err`` is taken to (within 1 µm, 1 µrad); 0 for any other task. The
        boxes: the first decision's box is the first leg's, each later one the
        previous one moved by its leg (as ``TaskRun``)."""
        if self._legs is None:
            return
        c, s = math.cos(state.psi), math.sin(state.psi)
        here = np.array(
            [
                state.x + c * err.dx - s * err.dy,
                state.y + s * err.dx + c * err.dy,
                state.z + err.dz,
                wrap_angle(state.psi + err.dpsi),
            ]
        )
        if self._poses is None:
            box = TargetPose(*here.tolist())
            boxes = [here.tolist()]
            for leg in self._legs[1:]:
                box = apply_leg(box, leg)
                boxes.append([box.x, box.y, box.z, box.psi])
            self._poses = np.array(boxes, dtype=np.float64)
        for k in range(self._leg, self._poses.shape[0]):
            d = np.abs(self._poses[k] - here)
            d[3] = abs(wrap_angle(float(self._poses[k, 3] - here[3])))
            if float(d.max()) < 1e-6:
                self._leg = k
                next_step(state.psi, self._poses, k, self._step)
                return
        self._step[:] = 0.0  # not one of the mission's boxes: no way ahead


@dataclass(frozen=True)
class ControllerFlight:
    """A task flown by the controller.

    ``return_`` the whole-task return Σ r dt (Eq. 2.1, ``sim.reward``, with a
    mission's progress term); ``tracking_return`` the same without the progress
    term (the reward's error terms alone). ``rows`` the state after each step as
    AirshipState rows (steps + 1, 16) (row 0 the start), ``states`` the same as
    ``AirshipState`` (made on first use); ``sticks[j]`` the sticks of decision j at
    ``stick_t[j]``; ``legs_done`` the mission legs whose box was entered.
    """

    task: Task
    family: str
    return_: float
    tracking_return: float
    reached: bool
    time_reached_s: float | None
    final_error: TaskError
    left_hangar_s: float | None
    legs_done: int
    rows: np.ndarray
    stick_t: list[float]
    sticks: list[Sticks]

    @cached_property
    def states(self) -> list[AirshipState]:
        """The state after each step (``states[0]`` the start)."""
        return [AirshipState(*row) for row in self.rows.tolist()]

    def summary(self) -> dict[str, Any]:
        e = self.final_error
        return {
            "task": self.task.id,
            "family": self.family,
            "return": self.return_,
            "tracking_return": self.tracking_return,
            "reached": self.reached,
            "time_to_reach_s": self.time_reached_s,
            "legs_done": self.legs_done,
            "left_hangar_s": self.left_hangar_s,
            "final_error": {"dx": e.dx, "dy": e.dy, "dz": e.dz, "dpsi_deg": math.degrees(e.dpsi)},
        }


class StickPolicy(Protocol):
    """What :func:`fly` flies: ``sticks(t, state, error)`` → (main, tilt, tail) µs at every
    physics step, ``decisions`` counting its decisions (:class:`FeedbackController`,
    the learner's ``AirshipController``)."""

    decisions: int

    def sticks(self, t: float, state: AirshipState, error: TaskError) -> Sticks: ...


def fly(
    task: Task,
    gains: Gains | None = None,
    params: AirshipParams | None = None,
    dt: float = 0.01,
    policy: StickPolicy | None = None,
) -> ControllerFlight:
    """Fly ``task`` from the start pose with the controller (``gains``, default the
    task family's shipped gains; or any ``policy``) until its time is up or the
    airship leaves the hangar; physics as the studio's (RK4, ``dt``). Deterministic.

    The controller's flight is one compiled call (``sim.controller_kernel.fly_kernel``:
    law, sticks, physics, task and reward); any other ``policy`` flies through
    ``sim.flight_step.FlightStepper``, asked for its sticks at every physics step (a
    ``FeedbackController``, which holds them, every decision period). The two give the same
    flight for the same controller (the test)."""
    p = params if params is not None else AirshipParams()
    name = family(task)
    if policy is None:
        return _fly_compiled(task, gains if gains is not None else family_gains(name), p, dt)
    hold = round(DECISION_S / dt) if isinstance(policy, FeedbackController) else 1
    stepper = FlightStepper(task, p, dt)
    state, run = stepper.state, stepper.run
    rows, stick_t, sticks = [stepper.state_row[None, :]], [], []
    total = tracking = 0.0
    while not stepper.finished:
        decisions = policy.decisions
        us = policy.sticks(state.t, state, run.error(state))
        if policy.decisions != decisions:
            stick_t.append(state.t)
            sticks.append(us)
        block = stepper.advance(*us, hold)
        total += float(block.rewards.sum()) * dt
        tracking += float(block.terms.sum()) * dt
        rows.append(block.states)
        state = stepper.state
    return ControllerFlight(
        task,
        name,
        total,
        tracking,
        bool(run.reached),
        run.time_reached_s,
        run.error(state),
        run.left_hangar_s,
        run.leg + (run.time_reached_s is not None),
        np.concatenate(rows),
        stick_t,
        sticks,
    )


def _fly_compiled(task: Task, gains: Gains, p: AirshipParams, dt: float) -> ControllerFlight:
    """:func:`fly` of the :class:`FeedbackController` with ``gains``, one compiled call."""
    stepper = FlightStepper(task, p, dt)  # the start, the task's arguments and its length
    run, n = stepper.run, stepper.steps_left
    block = round(DECISION_S / dt)
    rows, errors, legs = np.empty((n + 1, 16)), np.empty((n, 8)), np.empty(n)
    terms = np.empty((n, len(TERM_WEIGHTS)))
    sticks = np.empty((-(-n // block), 3))
    steps, decisions, leg, first_reached, reached, first_out = fly_kernel(
        gains.vector(), airship_vector(p),
        np.array(p.main_table_us, dtype=np.float64), np.array(p.main_table_N, dtype=np.float64),
        np.array(p.tail_table_us, dtype=np.float64), np.array(p.tail_table_N, dtype=np.float64),
        stepper.ship._P, dt, block, stepper.ship.state_vector, stepper.error_row, n,
        (*run._kernel_task[:8], run.leg, *run._kernel_task[8:]), TERM_COLUMNS, TERM_WEIGHTS,
        rows, errors, legs, terms, sticks,
    )  # fmt: skip
    rows, terms = rows[: steps + 1], terms[:steps]
    t0 = run.t0
    return ControllerFlight(
        task,
        family(task),
        float((terms.sum(axis=1) - legs[:steps]).sum()) * dt,
        float(terms.sum()) * dt,
        bool(reached),
        None if first_reached < 0 else float(rows[first_reached + 1, 0] - t0),
        TaskError(*errors[steps - 1].tolist()),
        None if first_out < 0 else float(rows[first_out + 1, 0] - t0),
        leg + (first_reached >= 0),
        rows,
        [float(t) for t in rows[:steps:block, 0]][:decisions],
        [(int(a), int(b), int(c)) for a, b, c in sticks[:decisions].tolist()],
    )
