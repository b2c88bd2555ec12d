"""Continuous action selection (Sec. 3.2): the quadratic method for one and two
actions (Sec. 3.2.1) and a bounded Nelder-Mead direct search (Sec. 3.2.2).

Every selector works on one state s and gets the action-value of that state as
a batched callable ``q_of(actions (m, A)) -> (m,)`` (the LWR approximation of
Sec. 3.3 in :class:`learner.lwrq.LWRQ`), so candidate actions are evaluated in
as few calls as possible. Actions are clipped to the actuator limits
[low, high]. Each selector returns the best action it evaluated and its value;
the neighbour actions it starts from are candidates too, so it never returns
worse than the best of them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
QOf = Callable[[FloatArray], FloatArray]

#: extension of the neighbour action range / hull (Eq. 3.8: 20 %)
EXTEND = 0.2
#: Nelder-Mead trial points: reflection, expansion, outside and inside contraction
_NM_COEF = np.array([[1.0], [2.0], [0.5], [-0.5]])


def _best(actions: FloatArray, values: FloatArray) -> tuple[FloatArray, float]:
    i = int(np.argmax(values))
    return actions[i].copy(), float(values[i])


def quadratic_1d(
    q_of: QOf, neighbour_actions: FloatArray, low: FloatArray, high: FloatArray
) -> tuple[FloatArray, float]:
    """One-action quadratic selection (Eqs. 3.3-3.12).

    Q(s0, a_i) of the neighbour actions a_i (Eq. 3.4) are fitted by least
    squares with Q(a) = c0 + c1 a + c2 a^2 (Eqs. 3.5-3.6; with more than three
    neighbours the square system becomes a least-squares one). Candidates: the
    extended bounds a_low, a_high (Eqs. 3.8-3.9) and, if the parabola has a
    maximum (c2 < 0) inside (a_min, a_max), a_opt = -c1 / (2 c2) (Eq. 3.7); the
    best by Q (Eqs. 3.10-3.12), or the best neighbour if that is better.
    """
    a = neighbour_actions[:, 0]
    q = q_of(neighbour_actions)
    a_min, a_max = float(a.min()), float(a.max())
    if np.unique(a).size < 3:
        return _best(neighbour_actions, q)
    c0, c1, c2 = np.linalg.lstsq(np.stack([np.ones_like(a), a, a * a], axis=1), q, rcond=None)[0]
    span = a_max - a_min
    cands = [a_min - EXTEND * span, a_max + EXTEND * span]
    if c2 < 0 and a_min < -c1 / (2 * c2) < a_max:
        cands.append(-c1 / (2 * c2))
    cand = np.clip(np.array(cands)[:, None], low, high)
    both = np.concatenate([neighbour_actions, cand])
    return _best(both, np.concatenate([q, q_of(cand)]))


def convex_hull_2d(points: FloatArray) -> FloatArray:
    """Corners of the convex hull of 2-D points, counter-clockwise (Andrew's
    monotone chain, the sorted variant of the Graham scan cited in Sec. 3.2.1.2)."""
    pts = np.unique(points, axis=0)
    if len(pts) < 3:
        return pts

    def cross(o: FloatArray, a: FloatArray, b: FloatArray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[FloatArray] = []
    upper: list[FloatArray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _inside(hull: FloatArray, p: FloatArray) -> bool:
    edges = np.roll(hull, -1, axis=0) - hull
    rel = p - hull
    return bool(np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0))


def quadratic_2d(
    q_of: QOf, neighbour_actions: FloatArray, low: FloatArray, high: FloatArray
) -> tuple[FloatArray, float]:
    """Two-action quadratic selection (Eqs. 3.13-3.19).

    Fits Q(a1, a2) = c1 a1^2 + c2 a1 + c3 a1 a2 + c4 a2 + c5 a2^2 + c6 (Eq. 3.13)
    to Q(s0, a_i) by least squares. The stationary point of Eq. (3.15) is a
    maximum when c1 < 0 and 4 c1 c5 > c3^2 (Eq. 3.16 prints c1 > 0, the test
    for a minimum); it is taken if it lies inside the convex hull of the
    neighbour actions scaled up by 20 % about its centroid (Fig. 3.4).
    Otherwise the maximum of the quadratic on each edge of that extended hull
    (Eqs. 3.17-3.19, written with the edge parameter t in [0, 1] instead of
    a2 = m a1 + n, so vertical edges need no special case) is a candidate.
    Candidates are clipped to the limits and ranked by Q itself.
    """
    q = q_of(neighbour_actions)
    hull = convex_hull_2d(neighbour_actions)
    if len(hull) < 3:
        return _best(neighbour_actions, q)
    a1, a2 = neighbour_actions[:, 0], neighbour_actions[:, 1]
    basis = np.stack([a1 * a1, a1, a1 * a2, a2, a2 * a2, np.ones_like(a1)], axis=1)
    c, _, rank, _ = np.linalg.lstsq(basis, q, rcond=None)
    if rank < 6:
        return _best(neighbour_actions, q)
    c1, c2, c3, c4, c5, _ = c
    centre = hull.mean(axis=0)
    ext = centre + (1 + EXTEND) * (hull - centre)
    det = 4 * c1 * c5 - c3 * c3
    cands: list[FloatArray] = []
    if c1 < 0 and det > 0:
        stat = np.array([-(2 * c2 * c5 - c3 * c4) / det, -(2 * c1 * c4 - c2 * c3) / det])
        if _inside(ext, stat):
            cands.append(stat)
    if not cands:

        def model(p: FloatArray) -> FloatArray:
            x, y = p[..., 0], p[..., 1]
            return c1 * x * x + c2 * x + c3 * x * y + c4 * y + c5 * y * y

        start, end = ext, np.roll(ext, -1, axis=0)
        # Q along an edge, a(t) = start + t (end - start): q(t) = q0 + b t + a t^2
        q0, qh, q1 = model(start), model(0.5 * (start + end)), model(end)
        quad = 2 * (q0 + q1 - 2 * qh)
        lin = q1 - q0 - quad
        t_vertex = np.where(quad < 0, -lin / np.where(quad < 0, 2 * quad, 1.0), 0.0)
        for t_star in (np.zeros(len(ext)), np.ones(len(ext)), np.clip(t_vertex, 0, 1)):
            cands.extend(start + t_star[:, None] * (end - start))
    cand = np.clip(np.array(cands), low, high)
    both = np.concatenate([neighbour_actions, cand])
    return _best(both, np.concatenate([q, q_of(cand)]))


def lattice(low: FloatArray, high: FloatArray) -> FloatArray:
    """Regular points of the action box seeding the direct search: 7 per axis
    for one or two actions, 3 per axis (corners, edge midpoints, centre) for
    three, else the centre and the 2A axis points halfway to the limits.
    (m, A). A fine lattice finds the basin of Q's best among the local models'
    patchwork where the neighbours' actions do not."""
    n = low.size
    if n <= 3:
        per_axis = 7 if n <= 2 else 3
        axes = [np.linspace(lo, hi, per_axis) for lo, hi in zip(low, high, strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n)
    centre, half = 0.5 * (low + high), 0.25 * (high - low)
    return np.concatenate([centre[None], centre + np.diag(half), centre - np.diag(half)])


def ring_offsets(low: FloatArray, high: FloatArray, radii: tuple[float, ...]) -> FloatArray:
    """Offsets of probe points about an action: zero (the action itself) and,
    for each radius r (x (high - low)), r along the unit directions of
    {-1, 0, 1}^A (8 for two actions; the 2A axis directions above 3 actions).
    (1 + len(radii) n_dir, A). The nearest-neighbour plateaus of Fig. 3.6 sit
    next to an entry's action, not always on it."""
    n = low.size
    if n <= 3:
        dirs = np.stack(np.meshgrid(*[[-1.0, 0.0, 1.0]] * n, indexing="ij"), -1).reshape(-1, n)
        dirs = dirs[np.any(dirs != 0, axis=1)]
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    else:
        dirs = np.concatenate([np.eye(n), -np.eye(n)])
    return np.concatenate([np.zeros((1, n))] + [r * dirs * (high - low) for r in radii])


def nelder_mead(
    q_of: QOf,
    starts: FloatArray,
    low: FloatArray,
    high: FloatArray,
    *,
    step: float = 0.1,
    max_iter: int = 8,
    xtol: float = 1e-2,
    ftol: float = 1e-6,
) -> tuple[FloatArray, float]:
    """Bounded Nelder-Mead maximisation of Q(s0, a) (Sec. 3.2.2, Eq. 3.20).

    The search starts from the best of ``starts`` (Eq. 3.20: the actions of the
    k_select nearest neighbours) with an initial simplex of edges ``step`` x
    (high - low) (MATLAB's fminsearch uses 5 % of the start value, which on
    the flat steps of the nearest-neighbour fallbacks stalls at once).
    Minimises f = -Q (Eq. 3.20 prints -Q^2, which for negative values would
    seek the worst action). Each iteration evaluates the reflection, expansion
    and both contractions in one batch (standard coefficients 1, 2, 1/2, 1/2);
    points are clipped to [low, high]. Stops after ``max_iter`` iterations,
    when the simplex is within ``xtol`` x (high - low) of its best corner and
    the values within ``ftol`` x (1 + |f_best|) (fminsearch's two tests), or
    when all its values are equal (a nearest-neighbour plateau of Fig. 3.6,
    where the simplex could only shrink).
    """
    span = high - low
    q_starts = q_of(starts)
    best_x, best_q = _best(starts, q_starts)
    n = starts.shape[1]
    simplex = np.repeat(best_x[None, :], n + 1, axis=0)
    for j in range(n):
        d = step * span[j]
        simplex[j + 1, j] += d if best_x[j] + d <= high[j] else -d
    f = np.empty(n + 1)
    f[0] = -best_q
    f[1:] = -q_of(simplex[1:])
    for _ in range(max_iter):
        order = np.argsort(f, kind="stable")
        simplex, f = simplex[order], f[order]
        if np.max(np.abs(simplex[1:] - simplex[0]) / span) <= xtol and np.max(
            np.abs(f[1:] - f[0])
        ) <= ftol * (1 + abs(f[0])):
            break
        if f[-1] == f[0]:  # flat: one nearest-neighbour plateau, NM could only shrink
            break
        centroid = simplex[:-1].sum(axis=0) / n  # the mean, as np.mean computes it
        trial = np.minimum(np.maximum(centroid + _NM_COEF * (centroid - simplex[-1]), low), high)
        fr, fe, foc, fic = -q_of(trial)
        if fr < f[0]:
            simplex[-1], f[-1] = (trial[1], fe) if fe < fr else (trial[0], fr)
        elif fr < f[-2]:
            simplex[-1], f[-1] = trial[0], fr
        elif fr < f[-1] and foc <= fr:
            simplex[-1], f[-1] = trial[2], foc
        elif fr >= f[-1] and fic < f[-1]:
            simplex[-1], f[-1] = trial[3], fic
        else:  # shrink towards the best corner
            simplex[1:] = simplex[0] + 0.5 * (simplex[1:] - simplex[0])
            f[1:] = -q_of(simplex[1:])
    i = int(np.argmin(f))
    if -f[i] > best_q:
        return simplex[i].copy(), float(-f[i])
    return best_x, best_q


def compass_search(
    q_of: QOf,
    a: FloatArray,
    value: float,
    low: FloatArray,
    high: FloatArray,
    offsets: FloatArray,
    rounds: int,
) -> tuple[FloatArray, float]:
    """Polish an action a of value Q(s0, a) by a compass search: each round
    evaluates a + offsets (m, A) (clipped to [low, high]) in one batch and moves
    to the best if it beats the current value (the first best of equals),
    else halves the offsets; ``rounds`` rounds."""
    step = np.array(offsets, dtype=np.float64)
    for _ in range(rounds):
        cand = np.minimum(np.maximum(a + step, low), high)
        q = q_of(cand)
        i = int(np.argmax(q))
        if q[i] > value:
            a, value = cand[i].copy(), float(q[i])
        else:
            step = 0.5 * step
    return a, value
