"""The LfD/RL learner of Daskiran 2016 (Ch. 2-3).

- :class:`QTable`: tabular Q-learning (Eq. 2.7).
- :class:`LWRQ`: continuous state-action Q-learning: the LWR action-value
  approximator (Sec. 3.3), action selection (Sec. 3.2), the update with
  neighbour smoothing (Eqs. 3.33-3.34), sparsification and capacity (Sec. 3.1).
- the three stages (Sec. 3.1): :func:`demonstrate` + :func:`replay` (pilot
  demonstration with action replay), :func:`explore`, :func:`mission`;
  :func:`undiscounted_return` (Eq. 2.1).
"""

from learner.lwrq import LWRQ
from learner.qtable import QTable
from learner.stages import (
    Episode,
    ReplayReport,
    Transition,
    demonstrate,
    epsilon_greedy,
    explore,
    mission,
    replay,
    undiscounted_return,
)

__all__ = [
    "LWRQ",
    "QTable",
    "Episode",
    "ReplayReport",
    "Transition",
    "demonstrate",
    "epsilon_greedy",
    "explore",
    "mission",
    "replay",
    "undiscounted_return",
]
