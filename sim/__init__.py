"""sim: the MAE Blimp flight simulator, its tasks and a synthetic pilot (no I/O).

Daskiran 2016, Ch. 5 (model), Ch. 6.1 (demonstration tasks), Ch. 6.3 (missions).
Frames: NED inertial, body x forward / y right / z down; SI units.

- ``AirshipParams``: every model number (Table 5.1 + the rest), one frozen dataclass.
- ``Airship(params, dt=0.01)``: ``reset(**initial)``, ``step(Command) -> AirshipState``
  (RK4, Eqs. 5.7-5.17, actuator lags, tilt servo, tail reversal stop).
- ``Command(thrust_main N, tilt rad, thrust_tail N)``; ``sticks_to_command`` /
  ``command_to_sticks``: the PWM (µs) tables and their inverses.
- ``make_task`` / ``CATALOGUE`` (24 demonstrations + ``mission-3d``), ``Task.start`` ->
  ``TaskRun`` (``update``, ``error``, ``reached``), ``TargetPose``, ``TaskError``,
  ``task_error``, ``REACH_TOL``, ``wrap_angle``; ``reward`` (a rate, 1/s).
- ``sim.flight_data``: the flight data once: ``AirshipState`` and ``TaskError`` with
  their units, ``STATE_COLUMNS`` / ``ERROR_COLUMNS`` over rows of them, the reward's
  named terms (``REWARD_TERMS``, ``reward_rate``), the Euler/quaternion conversions.
- ``SyntheticPilot(task, seed).act(state, pose)`` -> sticks; ``fly(task, seed)`` -> ``Flight``.
- ``sim.controller``: the tuned feedback controller, the reference line:
  ``sim.controller.fly(task)`` -> ``ControllerFlight`` (whole-task return, states, sticks)
  with the task family's gains (``controller_gains.json``).
- ``sim.flight_step.FlightStepper``: a task flown a block of steps at a time, the sticks held
  (``Airship.advance``, ``TaskRun.update_rows``, both compiled): the Gymnasium environments'
  step.
- The UGV of Ch. 4.1: ``UGV``, ``UGVParams``, ...

docs/ARCHITECTURE.md ("sim → everyone") gives the seam in full.
"""

from sim.airship import Airship, Command
from sim.flight_data import REACH_TOL, AirshipState, TaskError
from sim.params import AirshipParams
from sim.pilot import Flight, SyntheticPilot, fly
from sim.tasks import (
    CATALOGUE,
    TargetPose,
    Task,
    TaskRun,
    make_task,
    reward,
    task_error,
    wrap_angle,
)
from sim.thrusters import command_to_sticks, sticks_to_command
from sim.ugv import (  # noqa: E501,F401,I001
    UGV,
    UGVParams,
    UGVState,
    body_frame_error,
    duty_to_track_speed,
    track_speed_to_duty,
)

__all__ = [
    "CATALOGUE",
    "REACH_TOL",
    "Airship",
    "AirshipParams",
    "AirshipState",
    "Command",
    "Flight",
    "SyntheticPilot",
    "TargetPose",
    "Task",
    "TaskError",
    "TaskRun",
    "UGV",
    "UGVParams",
    "UGVState",
    "body_frame_error",
    "command_to_sticks",
    "duty_to_track_speed",
    "fly",
    "make_task",
    "reward",
    "sticks_to_command",
    "task_error",
    "track_speed_to_duty",
    "wrap_angle",
]
