"""The airship learning units of Ch. 6.1 and the learner that flies with them.

Two independent LfD/RL units (Ch. 6.1: "Airship longitudinal and lateral modes
are separated"), each its own :class:`learner.lwrq.LWRQ` with its own feature
weights M (Eq. 3.2) and kernel bandwidth h (Eq. 3.32). One concern per module:

- :mod:`~learner.airship.features`: the units' states and reward rates;
- :mod:`~learner.airship.params`: their parameters, validated once;
- :mod:`~learner.airship.transitions`: demonstrations → decision-period transitions;
- :mod:`~learner.airship.units`: :class:`AirshipUnit` and the one unit construction;
- :mod:`~learner.airship.replay`: action replay of demonstrations into a unit;
- :mod:`~learner.airship.tuning`: the automatic choice of weights and h;
- :mod:`~learner.airship.learner`: :class:`AirshipLearner`, its training and its file;
- :mod:`~learner.airship.controller`: :class:`AirshipController`, flying with a learner.
"""

from learner.airship.controller import AirshipController
from learner.airship.features import (
    LATERAL_ACTIONS,
    LATERAL_STATES,
    LATERAL_TERMS,
    LONGITUDINAL_ACTIONS,
    LONGITUDINAL_STATES,
    LONGITUDINAL_TERMS,
    UNITS,
    lateral_reward,
    lateral_state,
    longitudinal_reward,
    longitudinal_state,
)
from learner.airship.learner import FORMAT_VERSION, AirshipLearner
from learner.airship.params import (
    UNIT_SELECTORS,
    AirshipLearnerParams,
    NeighbourParams,
    UnitParams,
    actuator_limits,
)
from learner.airship.replay import Progress, action_replay
from learner.airship.transitions import Demonstration, Transitions, demonstration_transitions
from learner.airship.tuning import (
    COORDINATE_STEPS,
    ERROR_EMPHASIS,
    H_GRID,
    action_cv_error,
    choose_h,
    choose_weights,
)
from learner.airship.units import TRUST_STEPS, AirshipUnit, load_unit, make_unit, unit_class

__all__ = [
    "COORDINATE_STEPS",
    "ERROR_EMPHASIS",
    "FORMAT_VERSION",
    "H_GRID",
    "LATERAL_ACTIONS",
    "LATERAL_STATES",
    "LATERAL_TERMS",
    "LONGITUDINAL_ACTIONS",
    "LONGITUDINAL_STATES",
    "LONGITUDINAL_TERMS",
    "TRUST_STEPS",
    "UNITS",
    "UNIT_SELECTORS",
    "AirshipController",
    "AirshipLearner",
    "AirshipLearnerParams",
    "AirshipUnit",
    "Demonstration",
    "NeighbourParams",
    "Progress",
    "Transitions",
    "UnitParams",
    "action_cv_error",
    "action_replay",
    "actuator_limits",
    "choose_h",
    "choose_weights",
    "demonstration_transitions",
    "lateral_reward",
    "lateral_state",
    "load_unit",
    "longitudinal_reward",
    "longitudinal_state",
    "make_unit",
    "unit_class",
]
