"""sim: the MAE Blimp flight simulator, its tasks and a synthetic pilot (no I/O).

Daskiran 2016, Ch. 5 (model), Ch. 6.1 (demonstration tasks), Ch. 6.3 (missions).
See docs/ARCHITECTURE.md ("sim → everyone") for the public API.
"""

from sim.airship import Airship, AirshipState, Command
from sim.params import AirshipParams
from sim.pilot import Flight, SyntheticPilot, fly
from sim.tasks import (
    CATALOGUE,
    REACH_TOL,
    TargetPose,
    Task,
    TaskError,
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
