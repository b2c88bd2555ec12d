"""A task flown a block of physics steps at a time, the sticks held: for decision-period
stepping (the Gymnasium environments of ``learner.envs``).

The same flight as a headless flight that asks for the sticks every step
(``learner.airship.practice.fly_sticks``, the test's reference): the sticks go
through ``sticks_to_command`` once per block, ``Airship.advance`` integrates the
block's steps (the kernel ``Airship.step`` runs), and ``TaskRun.update_rows``
(compiled as well) moves the box through them and gives the reward rate at each
step, ``sim.reward``'s (its terms over the rows, ``term_rates``, less
``legs_to_go``; the return Σ r·dt, Eq. 2.1).
The flight ends when the task's time is up or the airship leaves the hangar
(``TaskRun.finished``); a block stops at that step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.airship import Airship
from sim.flight_data import ERROR_FIELDS, STATE_FIELDS, AirshipState, TaskError
from sim.params import AirshipParams
from sim.tasks import Task, TaskRun
from sim.thrusters import sticks_to_command


@dataclass(frozen=True)
class Block:
    """The physics steps of one block: after each step the state row (n, 16), the task
    error row (n, 8), the mission progress term ``legs_to_go`` (n,) (1/s), the
    reward's terms (n, len(REWARD_TERMS)) (1/s, ``sim.flight_data.term_rates``) and
    ``reached`` (n,), inside the final box (``TaskRun.reached``); the reward rate
    ``sim.reward`` is ``rewards``."""

    states: np.ndarray
    errors: np.ndarray
    legs_to_go: np.ndarray
    terms: np.ndarray
    reached: np.ndarray

    @property
    def rewards(self) -> np.ndarray:
        """The reward rate after each step (1/s): the terms' sum less ``legs_to_go``."""
        return np.asarray(self.terms.sum(axis=1) - self.legs_to_go)


def _error_row(err: TaskError) -> tuple[float, ...]:
    return tuple(getattr(err, name) for name in ERROR_FIELDS)


class FlightStepper:
    """``task`` from the start pose, advanced by :meth:`advance`.

    ``state`` the latest ``AirshipState``, ``run`` the ``TaskRun``, ``finished``
    once its time is up or the airship has left the hangar.
    """

    def __init__(self, task: Task, params: AirshipParams | None = None, dt: float = 0.01) -> None:
        self.params = params if params is not None else AirshipParams()
        self.dt = dt
        self.ship = Airship(self.params, dt=dt)
        self.state: AirshipState = self.ship.reset()
        self.run: TaskRun = task.start(self.state)
        self.run.update(self.state)
        self.steps_left = round(task.duration_s / dt)

    @property
    def finished(self) -> bool:
        return self.steps_left <= 0 or self.run.finished

    @property
    def state_row(self) -> np.ndarray:
        """The latest state as its (16,) row."""
        return np.array([getattr(self.state, name) for name in STATE_FIELDS])

    @property
    def error_row(self) -> np.ndarray:
        """The latest task error as its (8,) row."""
        return np.array(_error_row(self.run.error(self.state)))

    def advance(self, main_us: float, tilt_us: float, tail_us: float, n: int) -> Block:
        """Hold the sticks (µs) for up to ``n`` physics steps (fewer where the flight ends):
        one compiled call of the physics (``Airship.advance``) and one of the task and
        the reward over its rows (``TaskRun.update_rows``)."""
        cmd = sticks_to_command(float(main_us), float(tilt_us), float(tail_us), self.params)
        mark = self.ship.mark()
        states = self.ship.advance(cmd, min(n, self.steps_left))
        errors, legs, terms, reached = self.run.update_rows(states)
        m = errors.shape[0]
        self.steps_left -= m
        if m < states.shape[0]:  # the flight ended within the block: the airship stops there
            self.ship.restore(mark)
            states = self.ship.advance(cmd, m)
        self.state = self.ship.state
        return Block(states, errors, legs, terms, reached)
