"""Baselines on the environments of ``learner.envs``: behaviour cloning (k-NN), SAC
(stable-baselines3, an optional extra) and the project's learner as a policy.

- :func:`demonstration_steps`: the bundled demonstrations as environment steps;
- :class:`BehaviourCloning`: k-NN regression from observations to the pilot's sticks;
- :func:`train_sac` (``learner.baselines.sac``): SAC from scratch or with the
  demonstrations in its replay buffer;
- :class:`StickPathPolicy`: any stick path (``sticks(t, state, error)``) flying the env;
- :class:`LearnerPolicy`: an :class:`~learner.airship.AirshipLearner` flying the env;
- :func:`run_episode`: one whole-task episode of a policy.
"""

from learner.baselines.bc import BehaviourCloning
from learner.baselines.demos import Steps, demonstration_steps
from learner.baselines.policies import (
    Episode,
    LearnerPolicy,
    Policy,
    StickPathPolicy,
    run_episode,
)

__all__ = [
    "BehaviourCloning",
    "Episode",
    "LearnerPolicy",
    "StickPathPolicy",
    "Policy",
    "Steps",
    "demonstration_steps",
    "run_episode",
]
