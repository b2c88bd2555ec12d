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
range (beyond the end stops one axis is served, ``DuctPlan``), with the
throttle cut while the ducts swing more than ``swing_deg`` from where they
are; the yaw moment becomes the tail thrust T_T = N_z / x_T (Eq. 5.17). The
gains are per task family (:func:`family`), in ``sim/controller_gains.json``
(the tuning script: ``server/controller_tuning.py``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from functools import lru_cache
from importlib import resources
from typing import Any, Protocol

from sim.airship import Command
from sim.flight_data import AirshipState, TaskError
from sim.flight_step import FlightStepper
from sim.params import AirshipParams
from sim.tasks import Task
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
    lateral term flies off (within 15°); ``min_thrust_N`` and ``min_tail_N`` the smallest main and
    tail thrusts worth commanding (N).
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


def _sat(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


def target_speed(e: float, v: float, k: float, a: float, cap: float, lead_s: float) -> float:
    """sign(e) min(k |e|, √(2 a |e|), cap) of the error led by the speed v, e − v lead_s."""
    e_led = e - v * lead_s
    mag = min(k * abs(e_led), math.sqrt(2.0 * a * abs(e_led)), cap)
    return math.copysign(mag, e_led)


class FeedbackController:
    """The controller of the module docstring, deciding every :data:`DECISION_S`.

    ``sticks(t, state, error)`` is called at every physics step (as the
    learner's ``AirshipController.sticks``) and returns the (main, tilt, tail)
    pulse widths, whole µs; ``decisions`` counts the decisions so far.
    """

    def __init__(self, gains: Gains, params: AirshipParams | None = None) -> None:
        self.gains = gains
        self.params = params if params is not None else AirshipParams()
        self.decisions = 0
        self._t_decision: float | None = None
        self._sticks: Sticks = (1000, 1500, 1500)
        self._last_mu = 0.0
        self._end_stop = 0.0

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
        """The actuator command for ``state`` against the box (the module docstring)."""
        g, p = self.gains, self.params
        box_u, box_w, box_r = err.du + state.u, err.dw + state.w, err.dr + state.r
        ex = err.dx + g.pivot_m * (math.cos(err.dpsi) - 1.0)
        ey = err.dy + g.pivot_m * math.sin(err.dpsi)
        # the lateral error in the box's frame can be flown only while the heading is off
        # the box's: moving s forward changes it by s sin(dpsi), so ask for -lateral by sin(dpsi)
        by = -math.sin(err.dpsi) * ex + math.cos(err.dpsi) * ey
        ex -= g.lateral * by * math.sin(err.dpsi)
        dpsi = err.dpsi
        if box_u == 0.0 and box_w == 0.0 and box_r == 0.0:
            # a still box off to the side: the nose (the stern, backing up) steered towards
            # it on a long way there, and a heading held off by side by (the lateral term
            # then flies it off) once aligned
            if abs(err.dpsi) < math.radians(20.0) and abs(ex) > 0.6:
                dpsi += _sat(g.steer * math.atan(ey / ex), math.radians(15.0))
            if abs(err.dpsi) < math.radians(20.0):
                dpsi += _sat(g.side * by, math.radians(15.0))
                ex += g.side_u * abs(by)
        u_d = box_u + target_speed(ex, state.u - box_u, g.k_x, g.a_x, g.v_x, g.lead_s)
        w_d = box_w + target_speed(err.dz, state.w - box_w, g.k_z, g.a_z, g.v_z, g.lead_s)
        r_d = box_r + target_speed(dpsi, state.r - box_r, g.k_psi, g.a_psi, g.v_psi, g.lead_s)
        F_x = p.c_u * abs(u_d) * u_d + g.kv_x * (u_d - state.u)
        F_down = p.c_w * abs(w_d) * w_d + g.kv_z * (w_d - state.w)
        N_z = p.c_r * r_d + g.kv_psi * (r_d - state.r)
        up_first = abs(err.dz) / 0.4 * g.z_first > abs(ex) / 0.5
        T_M, mu = self._thrust_vector(F_x, -F_down, up_first)
        if abs(mu - state.tilt) > math.radians(g.swing_deg):
            T_M = 0.0  # throttle cut while the ducts swing round
        T_T = N_z / p.x_T
        if abs(T_T) < g.min_tail_N:
            T_T = 0.0
        return Command(thrust_main=T_M, tilt=mu, thrust_tail=T_T)

    def _thrust_vector(self, F_x: float, F_up: float, up_first: bool) -> tuple[float, float]:
        """(T_M N, μ rad) giving the body force (F_x forward, F_up up) within the tilt
        range; beyond the end stops the vertical axis if ``up_first``, else the forward."""
        p = self.params
        T = math.hypot(F_x, F_up)
        if T < self.gains.min_thrust_N:
            return 0.0, self._last_mu
        mu = math.atan2(F_up, F_x)
        if mu > p.mu_max or mu < p.mu_min:
            mu = p.mu_min if up_first else p.mu_max
            T = abs(F_up) / abs(math.sin(mu)) if up_first else abs(F_x) / abs(math.cos(mu))
        self._last_mu = mu
        return min(T, p.max_main_thrust_N), mu


@dataclass(frozen=True)
class ControllerFlight:
    """A task flown by the controller.

    ``return_`` the whole-task return Σ r dt (Eq. 2.1, ``sim.reward``, with a
    mission's progress term); ``tracking_return`` the same without the progress
    term (the reward's error terms alone). ``states[i]`` the state after step i
    (``states[0]`` the start), ``sticks[j]`` the sticks of decision j at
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
    states: list[AirshipState]
    stick_t: list[float]
    sticks: list[Sticks]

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

    A :class:`FeedbackController` (which holds its sticks between decisions) is
    flown a decision period at a time (``sim.flight_step.FlightStepper``: one
    compiled call of the physics and one of the task and reward per block);
    any other policy is asked for its sticks at every physics step."""
    p = params if params is not None else AirshipParams()
    name = family(task)
    ctrl = (
        policy
        if policy is not None
        else FeedbackController(gains if gains is not None else family_gains(name), p)
    )
    block = round(DECISION_S / dt) if isinstance(ctrl, FeedbackController) else 1
    stepper = FlightStepper(task, p, dt)
    state, run = stepper.state, stepper.run
    states, stick_t, sticks = [state], [], []
    total = tracking = 0.0
    while not stepper.finished:
        decisions = ctrl.decisions
        us = ctrl.sticks(state.t, state, run.error(state))
        if ctrl.decisions != decisions:
            stick_t.append(state.t)
            sticks.append(us)
        rows = stepper.advance(*us, block)
        total += float(rows.rewards.sum()) * dt
        tracking += float(rows.terms.sum()) * dt
        states.extend(AirshipState(*row) for row in rows.states.tolist())
        state = stepper.state
    done = run.leg + (run.time_reached_s is not None)
    return ControllerFlight(
        task,
        name,
        total,
        tracking,
        bool(run.reached),
        run.time_reached_s,
        run.error(state),
        run.left_hangar_s,
        done,
        states,
        stick_t,
        sticks,
    )
