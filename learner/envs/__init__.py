"""The simulator's tasks as Gymnasium environments (``learner.envs.airship``).

Importing this package registers the ids:

- ``AirshipStudio/Waypoint-v0``: a waypoint drawn on every ``reset(seed=…)`` from
  :data:`WAYPOINT_RANGE`;
- ``AirshipStudio/Task-v0``: any catalogue id or task spec (``task=``);
- ``AirshipStudio/Mission3D-v0``: ``mission-3d`` (Ch. 6.3).

>>> import gymnasium, learner.envs
>>> env = gymnasium.make("AirshipStudio/Task-v0", task="waypoint-z-1.0")
>>> env = learner.envs.NormalisedSticks(env)      # actions in [-1, 1]^3
"""

import gymnasium

from learner.envs.airship import (
    ACTION,
    DECISION_PERIOD_S,
    OBSERVATION,
    TERM_NAMES,
    WAYPOINT_RANGE,
    AirshipEnv,
    Mission3DEnv,
    TaskEnv,
    WaypointEnv,
    observation,
)
from learner.envs.wrappers import NormalisedSticks

#: the registered ids and their classes
ENV_IDS = {
    "AirshipStudio/Waypoint-v0": "learner.envs.airship:WaypointEnv",
    "AirshipStudio/Task-v0": "learner.envs.airship:TaskEnv",
    "AirshipStudio/Mission3D-v0": "learner.envs.airship:Mission3DEnv",
}

for _id, _entry in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=_entry, disable_env_checker=False)

__all__ = [
    "ACTION",
    "DECISION_PERIOD_S",
    "ENV_IDS",
    "OBSERVATION",
    "TERM_NAMES",
    "WAYPOINT_RANGE",
    "AirshipEnv",
    "Mission3DEnv",
    "NormalisedSticks",
    "TaskEnv",
    "WaypointEnv",
    "observation",
]
