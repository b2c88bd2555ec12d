"""The automatic choice of the feature weights and h (Ch. 7's open problem).

The dissertation picked them "from trial and error" (Sec. 3.3.2); with
``AirshipLearnerParams.auto`` each unit's state weights are chosen by
leave-one-demonstration-out error of the flown policy (:func:`choose_weights`)
and its h by cross-validated value prediction (:func:`choose_h`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from learner.airship.features import UNITS, FloatArray
from learner.airship.params import Limits, UnitParams
from learner.airship.transitions import Transitions
from learner.airship.units import make_unit
from learner.lwrq import LWRQ

#: bandwidths tried by :func:`choose_h`, in units of the weighted distance (Eq. 3.32)
H_GRID = (0.03, 0.1, 0.3, 1.0, 3.0)
#: factors on the position-error weights tried by :func:`choose_weights`
ERROR_EMPHASIS = (0.25, 1.0, 4.0)
#: factors on one feature weight at a time in the coordinate pass of :func:`choose_weights`
COORDINATE_STEPS = (0.25, 4.0)


def action_cv_error(
    trs: Sequence[Transitions], state_weights: FloatArray, action_weights: FloatArray
) -> float:
    """Leave-one-demonstration-out error of the policy the units fly with.

    Each demonstration's actions are predicted by the action of the nearest
    state (d_s, Eq. 3.1, weights ``state_weights``) in the *other*
    demonstrations, and the squared error is weighted by ``action_weights``
    (the action part of M, Eq. 3.2): mean over all transitions.
    """
    from scipy.spatial import cKDTree

    scale = np.sqrt(np.asarray(state_weights, float))
    errors = []
    for i, held in enumerate(trs):
        rest = [t for j, t in enumerate(trs) if j != i and len(t)]
        if not rest or not len(held):
            continue
        s_rest = np.concatenate([t.s for t in rest]) * scale
        a_rest = np.concatenate([t.a for t in rest])
        _, idx = cKDTree(s_rest).query(held.s * scale)
        errors.append(((a_rest[idx] - held.a) ** 2 * action_weights).sum(axis=1))
    if not errors:
        raise ValueError("the automatic choice needs at least two demonstrations")
    return float(np.mean(np.concatenate(errors)))


def choose_weights(
    name: str, trs: Sequence[Transitions], base: UnitParams
) -> tuple[tuple[float, ...], dict[str, float]]:
    """State weights of M from the data, by :func:`action_cv_error` (lowest wins).

    Candidates: the hand-picked ``base`` weights; 1/σ² of each state feature
    over the demonstrations (their spread), the position-error features (Δx,
    Δz or Δψ) scaled by each of :data:`ERROR_EMPHASIS`; then one coordinate
    pass from the best of those: each feature's weight times each of
    :data:`COORDINATE_STEPS` in turn, kept when it lowers the error. Returns
    the weights and each candidate's error (coordinate steps named
    ``"<start>, <feature> x<factor>"``).
    """
    s_all = np.concatenate([t.s for t in trs])
    spread = 1.0 / np.maximum(np.std(s_all, axis=0), 1e-6) ** 2
    features = UNITS[name][0]
    errors_at = [i for i, n in enumerate(features) if n in ("dx", "dz", "dpsi")]
    aw = np.asarray(base.action_weights)
    candidates: dict[str, FloatArray] = {"hand-picked": np.asarray(base.state_weights, float)}
    for f in ERROR_EMPHASIS:
        w = spread.copy()
        w[errors_at] *= f
        candidates[f"spread, errors x{f:g}"] = w
    scores = {k: action_cv_error(trs, w, aw) for k, w in candidates.items()}
    best = min(scores, key=lambda k: scores[k])
    weights, score, label = candidates[best], scores[best], best
    for i, feature in enumerate(features):
        for f in COORDINATE_STEPS:
            w = weights.copy()
            w[i] *= f
            key = f"{label}, {feature} x{f:g}"
            scores[key] = action_cv_error(trs, w, aw)
            if scores[key] < score:
                weights, score, label = w, scores[key], key
    return tuple(float(v) for v in weights), scores


def choose_h(
    name: str, unit: LWRQ, params: UnitParams, limits: Limits, folds: int = 5, seed: int = 0
) -> tuple[float, dict[str, float]]:
    """h by ``folds``-fold cross-validated prediction error of the action values:
    the entries of a trained ``unit`` (its states, actions, values) are split
    at random (``seed``); each fold's values are predicted by an LWR (Eq.
    3.31-3.32) built on the other folds, for each h of :data:`H_GRID`.
    Returns the h of the lowest RMS error and every h's error.

    With the ``neighbour`` selector h shapes only the values (Eq. 3.32), which
    break ties between equally near stored actions and steer the trust-region
    search; the flown actions are the weights' (:func:`choose_weights`) doing."""
    rng = np.random.default_rng(seed)
    n = len(unit)
    if n < 2 * folds:
        return params.h, {}
    fold_of = rng.permutation(n) % folds
    S, A, Q = unit.states, unit.actions, unit.values
    scores: dict[str, float] = {}
    for h in H_GRID:
        sq = 0.0
        for k in range(folds):
            train, test = fold_of != k, fold_of == k
            probe = make_unit(
                name, replace(params, h=h, sparsify_distance=0.0, capacity=max(n, 100)), limits
            )
            probe.add(S[train], A[train], Q[train])
            sq += float(np.sum((probe.predict(S[test], A[test]) - Q[test]) ** 2))
        scores[f"{h:g}"] = math.sqrt(sq / n)
    best = min(scores, key=lambda k: scores[k])
    return float(best), scores
