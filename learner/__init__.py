"""The LfD/RL learner of Daskiran 2016 (Ch. 2-3): tabular Q-learning, the LWR
action-value approximator, action selection, the Q-learning update and the
three stages (pilot demonstration, exploration, mission execution)."""

from learner.qtable import QTable

__all__ = ["QTable"]
