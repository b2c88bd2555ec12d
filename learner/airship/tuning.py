"""The automatic choice of the feature weights and h (Ch. 7's open problem).

The dissertation picked them "from trial and error" (Sec. 3.3.2); with
``AirshipLearnerParams.auto`` each unit's state weights are chosen by
leave-one-demonstration-out error of the flown policy (:func:`choose_weights`)
and its h by cross-validated value prediction (:func:`choose_h`). Both search
with :mod:`learner.search`, the spaces and search loop the studio's sweeps use.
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
from learner.search import Space, Values, best, evaluate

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
    :data:`COORDINATE_STEPS` (from the same start), the first that lowers the
    error kept. Returns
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
    first = evaluate(
        Space({"candidate": Values(tuple(candidates))}).grid(),
        lambda c: action_cv_error(trs, candidates[c["candidate"]], aw),
    )
    scores = {t.config["candidate"]: t.score for t in first}
    label = best(first).config["candidate"]
    weights, score = candidates[label], scores[label]
    for i, feature in enumerate(features):

        def stepped(c: dict[str, float], w0: FloatArray = weights, i: int = i) -> float:
            return action_cv_error(trs, _times(w0, i, c["factor"]), aw)

        steps = evaluate(Space({"factor": Values(COORDINATE_STEPS)}).grid(), stepped)
        start = label
        for t in steps:
            scores[f"{start}, {feature} x{t.config['factor']:g}"] = t.score
        step = next((t for t in steps if t.score < score), None)
        if step is not None:
            weights = _times(weights, i, step.config["factor"])
            score, label = step.score, f"{start}, {feature} x{step.config['factor']:g}"
    return tuple(float(v) for v in weights), scores


def _times(weights: FloatArray, i: int, factor: float) -> FloatArray:
    """``weights`` with entry ``i`` times ``factor`` (a copy)."""
    w = np.array(weights, float)
    w[i] *= factor
    return w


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

    def rms_error(config: dict[str, float]) -> float:
        sq = 0.0
        for k in range(folds):
            train, test = fold_of != k, fold_of == k
            probe = make_unit(
                name,
                replace(params, h=config["h"], sparsify_distance=0.0, capacity=max(n, 100)),
                limits,
            )
            probe.add(S[train], A[train], Q[train])
            sq += float(np.sum((probe.predict(S[test], A[test]) - Q[test]) ** 2))
        return math.sqrt(sq / n)

    trials = evaluate(Space({"h": Values(H_GRID)}).grid(), rms_error)
    scores = {f"{t.config['h']:g}": t.score for t in trials}
    return float(best(trials).config["h"]), scores
