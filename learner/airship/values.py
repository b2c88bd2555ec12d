"""Values that see the task: discounted returns-to-go of flown transitions.

A unit's value of decision k of a flight of K decisions is its return-to-go

    G_k = Σ_{j=k}^{K-1} γ^(j-k) R_j + γ^(K-k) G_tail,   G_tail = R_{K-1} / (1 - γ)

with R_j the integral of the unit's reward rate over period j (1/s · s) and γ
the unit's discount per decision. The tail takes the flight to go on as it
ended (its last period's reward for ever), so a demonstration cut short after
reaching its box and a whole-task flight value the same state alike. The
horizon 1 / (1 - γ) decisions is chosen to cover a manoeuvre (``gamma`` of
:class:`learner.airship.UnitParams`); Q-learning's one-step targets with
γ = 0.9 per 0.2 s decision see 2 s, a fraction of a 30-40 s manoeuvre.
"""

from __future__ import annotations

import numpy as np

from learner.airship.features import FloatArray


def return_to_go(R: FloatArray, gamma: float) -> FloatArray:
    """G_k of the module docstring for per-decision rewards R (K,); (K,)."""
    R = np.asarray(R, dtype=np.float64).reshape(-1)
    if R.size == 0:
        return R.copy()
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must lie in [0, 1), got {gamma}")
    G = np.empty_like(R)
    g = float(R[-1]) / (1.0 - gamma)  # G_K = G_tail
    for k, r in zip(range(R.size - 1, -1, -1), R[::-1].tolist(), strict=True):
        g = r + gamma * g  # G_k = R_k + γ G_{k+1}
        G[k] = g
    return G
