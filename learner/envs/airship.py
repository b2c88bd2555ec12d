"""The MAE Blimp's tasks as Gymnasium environments, over the project's own simulator.

Nothing here is a second copy: the physics is ``sim.Airship`` (RK4 at 100 Hz,
Ch. 5.1), the task and its box ``sim.TaskRun`` (``sim.make_task``, the
catalogue of Ch. 6.1 and ``mission-3d`` of Ch. 6.3), the reward ``sim.reward``
(``sim.flight_data.REWARD_TERMS``), the geofence ``sim.hangar``, and the
observation the learner's own states (``learner.airship.features``).

Observation, a ``Box`` (9,) float64, heading frame (DESIGN.md §2):

=====  =========  ===================================  ==============
index  name       meaning                              unit, range
=====  =========  ===================================  ==============
0      u          forward speed relative to the box    m/s, ±10
1      w          down speed relative to the box       m/s, ±10
2      q          pitch rate                           rad/s, ±2π
3      theta      pitch angle                          rad, ±π/2
4      dx         box minus airship, forward           m, ±160
5      dz         box minus airship, down              m, ±55
6      turn       1 − cos Δψ                           1, [0, 2]
7      dpsi       heading error, wrapped               rad, [−π, π]
8      r          yaw rate relative to the box         rad/s, ±2π
=====  =========  ===================================  ==============

(0–6: the longitudinal unit's states, 7–8: the lateral unit's.) The bounds are
what the hangar allows (its diagonal 110√2 m < 160 m, its height 55 m) and ten
times the speeds and rates the blimp reaches at full thrust.

Action, a ``Box`` (3,) float64: the RC stick pulse widths (main, tilt, tail) in
µs within the stick range 1000–2000 µs (``sim.rc``; throttle low = no thrust,
elevator and rudder centred = μ 0 and no tail thrust), the one stick path of
pilots and learner (``sim.sticks_to_command``; values beyond the range are
clipped as a receiver clips them). :class:`learner.envs.NormalisedSticks` gives
the same action as [−1, 1]³.

A step holds the sticks for one decision period, the learner's 0.2 s (20
physics steps of 0.01 s). Its reward is the integral of ``sim.reward`` over the
period, Σ r·dt (Eq. 2.1), so an episode's return is the whole-task return every
part of the project reports:

    r = −[(Δx² + Δy² + Δz²) + Δψ² + 0.2 (Δu² + Δv² + Δw²) + 0.2 (Δr² + p² + q²)] − legs_to_go

``info["reward_terms"]`` carries each term's integral over the period (the names
of ``REWARD_TERMS`` and ``legs_to_go``, each ≤ 0); they add up to the reward.
``info["state"]`` and ``info["error"]`` are the
``AirshipState`` (16,) and ``TaskError`` (8,) rows after the step (``sim.flight_data``'s
columns), for policies that need more than the observation (the learner).
``terminated`` when the airship leaves the hangar (walls ±55 m, floor, 55 m
ceiling: ``sim.hangar``; the flight ends there as in the studio), ``truncated``
when the task's time is up (120 s for a waypoint, 60 s a speed command, 100 s a
mission leg). Reaching the box ends nothing: the task is to get there and stay.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from learner.airship.features import lateral_state, longitudinal_state
from learner.airship.params import AirshipLearnerParams
from sim import AirshipParams, Task, make_task
from sim.flight_data import ERROR_FIELDS, REWARD_TERMS, STATE_FIELDS
from sim.flight_step import FlightStepper
from sim.rc import STICK_MAX_US, STICK_MIN_US

#: the observation's components, in order (the module docstring's table)
OBSERVATION = ("u", "w", "q", "theta", "dx", "dz", "turn", "dpsi", "r")
#: the action's components, in order: RC pulse widths, µs
ACTION = ("main_us", "tilt_us", "tail_us")
#: the decision period of the learner (``AirshipLearnerParams.decision_period_s``), s
DECISION_PERIOD_S = AirshipLearnerParams().decision_period_s
#: Waypoint-v0's target range (NED, the start pose (0, 0, −5 m), ψ = 0): x in m, z in m,
#: ψ in degrees, each drawn uniformly and independently on reset: the span of the
#: demonstrated waypoints of Ch. 6.1.2 (x ±7 m, z −1 … −9 m, ψ ±90°)
WAYPOINT_RANGE: dict[str, tuple[float, float]] = {
    "x": (-7.0, 7.0),
    "z": (-9.0, -1.0),
    "psi_deg": (-90.0, 90.0),
}

_OBS_HIGH = np.array([10.0, 10.0, 2 * math.pi, math.pi / 2, 160.0, 55.0, 2.0, math.pi, 2 * math.pi])
_OBS_LOW = np.where(np.arange(9) == 6, 0.0, -_OBS_HIGH)
#: the reward terms of ``info``: REWARD_TERMS' and the mission progress term
TERM_NAMES = (*REWARD_TERMS, "legs_to_go")


def observation(state_row: np.ndarray, error_row: np.ndarray) -> np.ndarray:
    """The (9,) observation (module docstring) from an AirshipState row (16,) and a
    TaskError row (8,): the learner's longitudinal and lateral states."""
    return np.concatenate(
        [longitudinal_state(state_row, error_row), lateral_state(state_row, error_row)]
    )


def _picks() -> tuple[np.ndarray, np.ndarray]:
    """Where each observation component sits in [state row | error row] (24,), and its
    sign: −du, −dw, q, θ, dx, dz, (dψ: 1 − cos of it after the pick), dψ, −dr."""
    e = {name: len(STATE_FIELDS) + ERROR_FIELDS.index(name) for name in ERROR_FIELDS}
    s = {name: STATE_FIELDS.index(name) for name in STATE_FIELDS}
    where = [e["du"], e["dw"], s["q"], s["theta"], e["dx"], e["dz"], e["dpsi"], e["dpsi"], e["dr"]]
    return np.array(where), np.array([-1.0, -1.0, 1, 1, 1, 1, 1, 1, -1.0])


_PICK, _SIGN = _picks()


def _fast_observation(state_row: np.ndarray, error_row: np.ndarray) -> np.ndarray:
    """:func:`observation` in three numpy calls (the env's step; tested equal to it)."""
    obs = np.concatenate((state_row, error_row))[_PICK] * _SIGN
    obs[6] = 1.0 - np.cos(obs[6])
    return obs


class AirshipEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One ``sim`` task as an environment (module docstring: spaces, reward, ends).

    Args:
        task: a catalogue id (``sim.CATALOGUE``), a task spec (DESIGN.md §5) or a ``sim.Task``.
        decision_period_s: how long a step holds the sticks, s (a multiple of ``dt``).
        render_mode: ``None`` or ``"rgb_array"`` (a top and a side view, numpy only).
        sim_params: ``sim.AirshipParams`` (default: the MAE Blimp's).
        dt: physics step, s.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        task: str | dict[str, Any] | Task = "waypoint-x+7.0",
        decision_period_s: float = DECISION_PERIOD_S,
        render_mode: str | None = None,
        sim_params: AirshipParams | None = None,
        dt: float = 0.01,
    ) -> None:
        steps = decision_period_s / dt
        if not math.isfinite(steps) or steps < 1 or abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"decision_period_s = {decision_period_s!r} must be a positive "
                f"multiple of dt = {dt} s"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: use None or 'rgb_array'")
        self.task = task if isinstance(task, Task) else make_task(task)
        self.decision_period_s = float(decision_period_s)
        self.render_mode = render_mode
        self.sim_params = sim_params if sim_params is not None else AirshipParams()
        self.dt = float(dt)
        self.steps_per_decision = round(steps)
        self.observation_space = spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float64)
        self.action_space = spaces.Box(
            float(STICK_MIN_US), float(STICK_MAX_US), shape=(3,), dtype=np.float64
        )
        self._stepper: FlightStepper | None = None
        self._trail: list[tuple[float, float, float]] = []

    # ---- the task of an episode -----------------------------------------------------------

    def draw_task(self, rng: np.random.Generator) -> Any:
        """The task of the next episode (``rng``: the env's seeded generator)."""
        return self.task

    # ---- Gymnasium API ----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.task = self.draw_task(self.np_random)
        self._stepper = FlightStepper(self.task, self.sim_params, self.dt)
        stepper = self._stepper
        self._trail = [(stepper.state.x, stepper.state.y, stepper.state.z)]
        obs, rows = self._observation()
        return obs, {"task": self.task.id, "spec": copy.deepcopy(self.task.spec), "t": 0.0, **rows}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        stepper = self._stepper
        if stepper is None:
            raise RuntimeError("call reset() before step()")
        if stepper.finished:
            raise RuntimeError("the episode has ended: call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (3,):
            raise ValueError(f"action must be 3 finite pulse widths (µs), got {action!r}")
        main, tilt, tail = a.tolist()
        if not (math.isfinite(main) and math.isfinite(tilt) and math.isfinite(tail)):
            raise ValueError(f"action must be 3 finite pulse widths (µs), got {action!r}")
        block = stepper.advance(main, tilt, tail, self.steps_per_decision)
        integrals = (block.terms.sum(axis=0) * self.dt).tolist()
        integrals.append(float(-block.legs_to_go.sum() * self.dt))
        terms = dict(zip(TERM_NAMES, integrals, strict=True))
        reward = float(sum(integrals))
        run = stepper.run
        terminated = run.left_hangar_s is not None
        truncated = stepper.finished and not terminated
        state, error = block.states[-1].copy(), block.errors[-1].copy()
        x, y, z = state[1:4].tolist()  # AirshipState's t, x, y, z
        self._trail.append((x, y, z))
        info = {
            "task": self.task.id,
            "t": stepper.state.t - run.t0,
            "reward_terms": terms,
            "reached": run.reached,
            "leg": run.leg,
            "left_hangar_s": run.left_hangar_s,
            "state": state,
            "error": error,
        }
        return _fast_observation(state, error), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array" or self._stepper is None:
            return None
        from learner.envs.render import draw_views

        run = self._stepper.run
        return draw_views(self._trail, run.pose, self._stepper.state.psi)

    # ---- helpers ----------------------------------------------------------------------------

    def _observation(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The observation and the info's state and error rows, after the latest step."""
        assert self._stepper is not None
        state, error = self._stepper.state_row, self._stepper.error_row
        return observation(state, error), {"state": state, "error": error}


class TaskEnv(AirshipEnv):
    """``AirshipStudio/Task-v0``: any catalogue id or task spec (``task=``)."""


class Mission3DEnv(AirshipEnv):
    """``AirshipStudio/Mission3D-v0``: ``mission-3d`` (turn −30°, forward 7 m, descend 2 m;
    Ch. 6.3), 300 s."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(task="mission-3d", **kwargs)


class WaypointEnv(AirshipEnv):
    """``AirshipStudio/Waypoint-v0``: a waypoint drawn on every reset from ``ranges``
    (default :data:`WAYPOINT_RANGE`: x, z in m, ψ in degrees, NED, each uniform and
    independent), from the env's seeded generator (``reset(seed=…)``)."""

    def __init__(self, ranges: dict[str, tuple[float, float]] | None = None, **kwargs: Any) -> None:
        self.ranges = dict(WAYPOINT_RANGE if ranges is None else ranges)
        for key, (lo, hi) in self.ranges.items():
            if key not in WAYPOINT_RANGE or not lo <= hi:
                raise ValueError(
                    f"waypoint range {key}: ({lo}, {hi}); keys "
                    f"{list(WAYPOINT_RANGE)} with low <= high"
                )
        super().__init__(task=self._spec(np.random.default_rng(0)), **kwargs)

    def _spec(self, rng: np.random.Generator) -> dict[str, Any]:
        return {
            "kind": "waypoint",
            **{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in self.ranges.items()},
        }

    def draw_task(self, rng: np.random.Generator) -> Any:
        return make_task(self._spec(rng))
