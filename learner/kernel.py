"""Compiled kernels of the LWR approximator and the action selection (numba).

The numpy code of :mod:`learner.lwr` (``LWR.predict_reference``, :class:`learner.lwr.StateQ`)
and :mod:`learner.selection` is the reference these kernels are tested
against: same Fig. 3.6 outcome codes, values equal to rounding.

- :func:`fit_rows`, :func:`predict_slots`: Eqs. 3.29-3.31 on the columns
  kept for their spread (:class:`learner.lwr.LWR`) and the Fig. 3.6
  fallbacks, for a batch of queries whose neighbours are given.
- :func:`select`: one state's whole action selection (Sec. 3.2.2, see
  :meth:`learner.lwrq.LWRQ.best_action`): the neighbour pool
  (:class:`learner.lwr.StateQ`) bucketed on a grid of the action box, the
  seeds, the Nelder-Mead search, the plateau probes and the compass
  search, in one call;
  :func:`select_state` finds the neighbour pool first by the dataset's two
  trees (one call per selection).
- :func:`nearest_distances`: d_s (or d_sa) to the nearest entry of a few queries
  in one call (the airship learner's "surge first").
- :func:`nearest_state_action`: the ``neighbour`` unit's decision
  (:class:`learner.airship.AirshipUnit`) by the dataset's state tree.

Every kernel is compiled once per machine (``cache=True``) and releases the
GIL (``nogil=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

#: Fig. 3.6 outcome codes of :meth:`learner.lwr.LWR.predict_detailed`
REGRESSION, VISITED, TOO_FEW, OUTSIDE_HULL, SINGULAR = 0, 1, 2, 3, 4
#: the outcome codes' names, by code
OUTCOMES = ("regression", "visited", "too_few", "outside_hull", "singular")
#: pivot ratio below which K^T K or K^T W K counts as singular (Fig. 3.6)
RCOND = 1e-10
#: diagonal loading of both matrices, x their largest diagonal entry: keeps them positive
#: definite for the Cholesky factorisation, changes results by ~1e-12 relative
REG = 1e-12
#: the least spread the column test of :class:`learner.lwr.LWR` keeps, x the neighbourhood
#: radius (with a spread tolerance > 0)
SPREAD_FLOOR = 1e-3
#: relative slack of the elliptic-hull test, Eq. (3.30), for rounding only
HULL_SLACK = 1e-9
_jit = numba.njit(cache=True, nogil=True)
#: small helpers of the tree searches, inlined where they are called
_jit_inline = numba.njit(cache=True, nogil=True, inline="always")
#: the fit's sums may be reordered (vectorised): results change by rounding only
_jit_fast = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz"})
#: points per leaf of the dataset's state-action KD-tree (its k-NN searches: fewer, larger
#: leaves read in tree order beat deeper trees at 8 features)
LEAF_SA = 32
#: points per leaf of the state KD-tree (the neighbour pool's ball search lists the pool in
#: this tree's order, and the selection's ties follow the pool's order)
LEAF_S = 8
#: points of a state-tree node that the ball search reads whole instead of descending
#: (the tree's order of the points stays, the node visits drop)
BALL_SCAN = 64
#: Nelder-Mead trial coefficients: reflection, expansion, outside and inside contraction
NM_COEF = (1.0, 2.0, 0.5, -0.5)
#: a KD-tree of :func:`build_tree`: (perm, nodes, lo, hi, points in tree order)
Tree = tuple[
    NDArray[np.intp],
    NDArray[np.intp],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]
#: :func:`select` status: done, or the pool cannot vouch for an answer (use the reference)
DONE, FAR = 0, 1
#: mean entries per cell of the neighbour pool's grid (:func:`_pool_grid`): coarse cells,
#: each scanned in d_s order, prune better than fine ones
POOL_CELL = 16


# ---------------------------------------------------------------------------- the fit
@_jit
def _cholesky(g: NDArray[np.float64], p: int, out: NDArray[np.float64]) -> float:
    """Lower Cholesky factor of g[:p, :p] into out; the smallest pivot (-1 if
    g is not positive definite)."""
    least = np.inf
    for j in range(p):
        s = g[j, j]
        for t in range(j):
            s -= out[j, t] * out[j, t]
        if not s > 0.0:
            return -1.0
        d = math.sqrt(s)
        out[j, j] = d
        least = min(least, d)
        for i in range(j + 1, p):
            s = g[i, j]
            for t in range(j):
                s -= out[i, t] * out[j, t]
            out[i, j] = s / d
    return least


@_jit
def _kept_columns(
    g: NDArray[np.float64], p: int, tol: float, low: NDArray[np.float64], keep: NDArray[np.bool_]
) -> None:
    """``learner.lwr.kept_columns`` of g[:p, :p] taken intercept (column p - 1)
    first, then columns 0 .. p - 2, into keep (p,); low: scratch (p, p)."""
    keep[:] = True
    if not tol > 0.0:
        return
    low[:, :] = 0.0
    for jj in range(p):
        j = p - 1 if jj == 0 else jj - 1
        d = g[j, j]
        for tt in range(jj):
            d -= low[jj, tt] * low[jj, tt]
        if jj > 0 and not d > tol:
            keep[j] = False
            continue
        piv = math.sqrt(d)
        low[jj, jj] = piv
        for ii in range(jj + 1, p):
            i = ii - 1
            s = g[i, j]
            for tt in range(jj):
                s -= low[ii, tt] * low[jj, tt]
            low[ii, jj] = s / piv


@_jit_fast
def _fit_one(
    diff: NDArray[np.float64],
    d2: NDArray[np.float64],
    b: NDArray[np.float64],
    kk: int,
    k_full: int,
    h: float,
    visited2: float,
    spread_tol: float,
    work: NDArray[np.float64],
    kt: NDArray[np.float64],
    keep: NDArray[np.bool_],
) -> tuple[float, int]:
    """Fig. 3.6 for one query from its kk neighbours (rows of diff (>= kk, dim),
    d2, b, in any order): (value, outcome code), as ``LWR._fit`` (Eqs.
    3.29-3.31 on the columns kept for their spread, see :class:`learner.lwr.LWR`).
    Scratch: work (4 p + 1, p), kt (p + 1, >= kk), keep (p,) bool, p = dim + 1."""
    dim = diff.shape[1]
    p = dim + 1
    near = 0
    far = 0
    for i in range(1, kk):
        if d2[i] < d2[near]:
            near = i
        if d2[i] > d2[far]:
            far = i
    d2_min = d2[near]
    value = b[near]
    if d2_min <= visited2:
        return value, VISITED
    if kk < k_full:
        return value, TOO_FEW
    g0 = work[:p]
    g1 = work[p : 2 * p]
    l0 = work[2 * p : 3 * p]
    l1 = work[3 * p : 4 * p]
    rhs = work[4 * p]
    wv = kt[p]
    r_inv = 1.0 / math.sqrt(d2[far])
    c = 1.0 / (h * h)
    for i in range(kk):  # K^T = [offsets / r, 1]^T (intercept last), the weights w
        wv[i] = math.exp((d2_min - d2[i]) * c)
        for j in range(dim):
            kt[j, i] = diff[i, j] * r_inv
        kt[dim, i] = 1.0
    for j in range(p):  # G0 = K^T K, G1 = K^T W K, K^T W b
        kj = kt[j]
        for t in range(j + 1):
            kt_ = kt[t]
            s0 = 0.0
            s1 = 0.0
            for i in range(kk):
                prod = kj[i] * kt_[i]
                s0 += prod
                s1 += wv[i] * prod
            g0[j, t] = g0[t, j] = s0
            g1[j, t] = g1[t, j] = s1
        s1 = 0.0
        for i in range(kk):
            s1 += wv[i] * kj[i] * b[i]
        rhs[j] = s1
    total = 0.0  # weighted sum of squares of the offsets about their weighted mean
    for j in range(dim):
        total += g1[j, j] - g1[j, dim] * g1[j, dim] / g1[dim, dim]
    tol = 0.0
    if spread_tol > 0.0:
        tol = spread_tol * spread_tol * total + SPREAD_FLOOR * SPREAD_FLOOR * float(g1[dim, dim])
    _kept_columns(g1, p, tol, l1, keep)
    n_kept = 0
    for j in range(p):
        if keep[j]:
            n_kept += 1
            continue
        rhs[j] = 0.0
        for t in range(p):
            g0[j, t] = g0[t, j] = 0.0
            g1[j, t] = g1[t, j] = 0.0
    scale0 = 0.0
    scale1 = 0.0
    for j in range(p):
        scale0 = max(scale0, g0[j, j])
        scale1 = max(scale1, g1[j, j])
    for j in range(p):
        if not keep[j]:  # a dropped column: 0 ... 0, s
            g0[j, j] = scale0
            g1[j, j] = scale1
        g0[j, j] += REG * scale0
        g1[j, j] += REG * scale1
    if n_kept == 1:  # no slope left: no local model
        return value, SINGULAR
    piv0 = _cholesky(g0, p, l0)
    piv1 = _cholesky(g1, p, l1)
    if piv0 < 0.0 or piv1 < 0.0 or piv0 * piv0 <= RCOND * scale0 or piv1 * piv1 <= RCOND * scale1:
        return value, SINGULAR
    lev_q = 1.0 / (l0[p - 1, p - 1] * l0[p - 1, p - 1])  # x_p^T (K^T K)^-1 x_p
    for j in range(p):  # y = L1^-1 K^T W b
        s = rhs[j]
        for t in range(j):
            s -= l1[j, t] * rhs[t]
        rhs[j] = s / l1[j, j]
    beta = rhs[p - 1] / l1[p - 1, p - 1]
    if lev_q > 1.0 + HULL_SLACK:
        return value, OUTSIDE_HULL
    if lev_q <= n_kept / kk:
        return beta, REGRESSION
    # inside once some h_ii = |L0^-1 k_i|^2 reaches lev_q: L0 X = K^T on the kept columns for
    # every neighbour at once (row by row, in place of K^T), h_ii summed in place of the weights
    wv[:kk] = 0.0
    for j in range(p):
        xj = kt[j]
        if not (keep[j] or j == dim):
            xj[:kk] = 0.0
        for t in range(j):
            c = l0[j, t]
            xt = kt[t]
            for i in range(kk):
                xj[i] -= c * xt[i]
        d = l0[j, j]
        for i in range(kk):
            xj[i] /= d
            wv[i] += xj[i] * xj[i]
    bound = lev_q / (1.0 + HULL_SLACK)
    for i in range(kk):
        if wv[i] >= bound:
            return beta, REGRESSION
    return value, OUTSIDE_HULL


@_jit
def fit_rows(
    diff: NDArray[np.float64],
    d2: NDArray[np.float64],
    b: NDArray[np.float64],
    k_full: int,
    h: float,
    visited2: float,
    spread_tol: float,
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Fig. 3.6 for m queries from their neighbours: offsets diff = z_i - z_q
    (m, k', dim), squared distances d2 (m, k'), labels b (m, k');
    (values (m,), outcome codes (m,))."""
    m, kk, dim = diff.shape
    p = dim + 1
    work = np.empty((4 * p + 1, p))
    kt = np.empty((p + 1, kk))
    keep = np.empty(p, dtype=np.bool_)
    value = np.empty(m)
    code = np.empty(m, dtype=np.int8)
    for q in range(m):
        v, c = _fit_one(diff[q], d2[q], b[q], kk, k_full, h, visited2, spread_tol, work, kt, keep)
        value[q] = v
        code[q] = c
    return value, code


@_jit
def predict_slots(
    z: NDArray[np.float64],
    y: NDArray[np.float64],
    idx: NDArray[np.intp],
    zq: NDArray[np.float64],
    k_full: int,
    h: float,
    visited2: float,
    spread_tol: float,
) -> tuple[NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
    """Fig. 3.6 for scaled queries zq (m, dim) and their neighbour slots idx
    (m, k') of the scaled dataset z with labels y: (values, codes, d2 (m, k'))."""
    m, kk = idx.shape
    dim = zq.shape[1]
    p = dim + 1
    work = np.empty((4 * p + 1, p))
    kt = np.empty((p + 1, kk))
    keep = np.empty(p, dtype=np.bool_)
    diff = np.empty((kk, dim))
    b = np.empty(kk)
    d2 = np.empty((m, kk))
    value = np.empty(m)
    code = np.empty(m, dtype=np.int8)
    for q in range(m):
        for i in range(kk):
            s = 0.0
            for j in range(dim):
                d = z[idx[q, i], j] - zq[q, j]
                diff[i, j] = d
                s += d * d
            d2[q, i] = s
            b[i] = y[idx[q, i]]
        v, c = _fit_one(diff, d2[q], b, kk, k_full, h, visited2, spread_tol, work, kt, keep)
        value[q] = v
        code[q] = c
    return value, code, d2


@_jit
def predict_index(
    z: NDArray[np.float64],
    y: NDArray[np.float64],
    tree: Tree,
    tree_end: int,
    head: int,
    n: int,
    zq: NDArray[np.float64],
    k: int,
    k_full: int,
    h: float,
    visited2: float,
    spread_tol: float,
    counts: NDArray[np.int64],
) -> NDArray[np.float64]:
    """:func:`predict_slots` with the neighbours found here: each scaled query
    zq (m, dim) gets its k nearest alive slots by the dataset's index (as
    :func:`knn_index`), then Fig. 3.6; the values (m,), the outcomes added to
    counts. One call per batch of predictions."""
    m, dim = zq.shape
    p = dim + 1
    work = np.empty((4 * p + 1, p))
    kt = np.empty((p + 1, k))
    keep = np.empty(p, dtype=np.bool_)
    idx = np.empty(k, dtype=np.intp)
    dk = np.empty(k)
    stack = np.empty(tree[1].shape[0] + 1, dtype=np.intp)
    diff = np.empty((k, dim))
    d2 = np.empty(k)
    b = np.empty(k)
    value = np.empty(m)
    for q in range(m):
        _knn_index(z, tree, tree_end, head, n, zq[q], k, idx, dk, stack)
        for i in range(k):
            s = 0.0
            for j in range(dim):
                d = z[idx[i], j] - zq[q, j]
                diff[i, j] = d
                s += d * d
            d2[i] = s
            b[i] = y[idx[i]]
        v, c = _fit_one(diff, d2, b, k, k_full, h, visited2, spread_tol, work, kt, keep)
        value[q] = v
        counts[c] += 1
    return value


@_jit
def predict_pairs(
    s: NDArray[np.float64],
    a: NDArray[np.float64],
    sqrt_m: NDArray[np.float64],
    z: NDArray[np.float64],
    y: NDArray[np.float64],
    perm: NDArray[np.intp],
    nodes: NDArray[np.intp],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    tpts: NDArray[np.float64],
    tree_end: int,
    head: int,
    n: int,
    k: int,
    k_full: int,
    h: float,
    visited2: float,
    spread_tol: float,
    counts: NDArray[np.int64],
) -> NDArray[np.float64]:
    """:func:`predict_index` of raw states s (m, S) and actions a (m, A) by the
    tree (perm, nodes, lo, hi, tpts) of :func:`build_tree`, its arrays passed
    one by one (a tuple costs the call more): the queries z_q = (s, a) sqrt(M)
    (Eq. 3.2's scaling, sqrt_m (S + A,)); the values (m,), or an empty array if
    m > 0 and s or a holds a NaN or inf (nothing predicted, nothing counted).
    One call per batch of predictions."""
    m, n_state = s.shape
    dim = sqrt_m.size
    for r in range(m):
        for j in range(n_state):
            if not math.isfinite(s[r, j]):
                return np.empty(0)
        for j in range(dim - n_state):
            if not math.isfinite(a[r, j]):
                return np.empty(0)
    zq = np.empty((m, dim))
    for r in range(m):
        for j in range(n_state):
            zq[r, j] = s[r, j] * sqrt_m[j]
        for j in range(n_state, dim):
            zq[r, j] = a[r, j - n_state] * sqrt_m[j]
    tree = (perm, nodes, lo, hi, tpts)
    return predict_index(
        z, y, tree, tree_end, head, n, zq, k, k_full, h, visited2, spread_tol, counts
    )


# ---------------------------------------------------------------- the KD-tree
@_jit
def _box(
    pts: NDArray[np.float64],
    perm: NDArray[np.intp],
    start: int,
    end: int,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
) -> None:
    """Bounding box of the points perm[start:end] into lo, hi."""
    lo[:] = np.inf
    hi[:] = -np.inf
    for i in range(start, end):
        for j in range(lo.size):
            v = pts[perm[i], j]
            lo[j] = min(lo[j], v)
            hi[j] = max(hi[j], v)


@_jit
def build_tree(pts: NDArray[np.float64], leaf: int) -> Tree:
    """A KD-tree of the rows of pts (P, D), at most ``leaf`` points a leaf,
    split at the midpoint of the widest side of a node's bounding box
    (scipy's cKDTree splits so by default): (perm, nodes (n, 4) = start,
    end, left child, right child (-1 at a leaf), bounding boxes lo (n, D),
    hi (n, D), the points in tree order pts[perm] (a node's points
    contiguous, its right child's before its left's)); a node holds the points
    perm[start:end]; node 0 is the root."""
    n_pts, dim = pts.shape
    cap = 4 * (n_pts // leaf + 1)
    perm = np.arange(n_pts)
    nodes = np.full((cap, 4), -1, dtype=np.intp)
    lo = np.empty((cap, dim))
    hi = np.empty((cap, dim))
    nodes[0, 0], nodes[0, 1] = 0, n_pts
    _box(pts, perm, 0, n_pts, lo[0], hi[0])
    count = 1
    stack = [0]
    while len(stack) > 0:
        nd = stack.pop()
        start, end = nodes[nd, 0], nodes[nd, 1]
        if end - start <= leaf:
            continue
        axis = 0
        for j in range(1, dim):
            if hi[nd, j] - lo[nd, j] > hi[nd, axis] - lo[nd, axis]:
                axis = j
        if not hi[nd, axis] > lo[nd, axis]:
            continue  # identical points: one leaf
        split = 0.5 * (lo[nd, axis] + hi[nd, axis])
        i, j = start, end - 1
        while i <= j:  # partition: pts < split first
            if pts[perm[i], axis] < split:
                i += 1
            else:
                perm[i], perm[j] = perm[j], perm[i]
                j -= 1
        if i == start or i == end:  # rounding put every point on one side: halve instead
            i = (start + end) // 2
        if count + 2 > cap:
            cap *= 2
            nodes2 = np.full((cap, 4), -1, dtype=np.intp)
            lo2 = np.empty((cap, dim))
            hi2 = np.empty((cap, dim))
            nodes2[:count] = nodes[:count]
            lo2[:count] = lo[:count]
            hi2[:count] = hi[:count]
            nodes, lo, hi = nodes2, lo2, hi2
        for half in range(2):
            child = count
            count += 1
            c0 = start if half == 0 else i
            c1 = i if half == 0 else end
            nodes[child, 0], nodes[child, 1] = c0, c1
            _box(pts, perm, c0, c1, lo[child], hi[child])
            nodes[nd, 2 + half] = child
            stack.append(child)
    # lay the leaves out right child first: a right-first depth-first walk (the ball
    # search's) then meets the points in ascending position, each node's at once
    out = np.empty(n_pts, dtype=np.intp)
    built = nodes[:count, :2].copy()
    for nd in range(count):  # a parent precedes its children
        start, end = nodes[nd, 0], nodes[nd, 1]
        left, right = nodes[nd, 2], nodes[nd, 3]
        if left < 0:
            out[start:end] = perm[built[nd, 0] : built[nd, 1]]
            continue
        size_r = nodes[right, 1] - nodes[right, 0]
        nodes[right, 0], nodes[right, 1] = start, start + size_r
        nodes[left, 0], nodes[left, 1] = start + size_r, end
    return out, nodes[:count].copy(), lo[:count].copy(), hi[:count].copy(), pts[out]


#: Q's parameters (:attr:`learner.lwr.LWR.fit_params`): (kk = min(k, entries), k, the
#: kernel width h, the visited distance^2, the spread tolerance of the column test)
Fit = tuple[int, int, float, float, float]
#: the selection's (:meth:`learner.lwrq.LWRQ.best_action`): (lattice (m, A), lattice
#: points kept, probe ring offsets (r, A), k_select, Nelder-Mead iterations, probes,
#: probe budget, compass offsets (c, A), compass rounds)
Search = tuple[
    NDArray[np.float64], int, NDArray[np.float64], int, int, int, int, NDArray[np.float64], int
]
#: a neighbour pool of :func:`_pool_grid`: (sa, sds, spos, lo, w, g, start)
Pool = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.intp],
    NDArray[np.float64],
    NDArray[np.float64],
    int,
    NDArray[np.intp],
]


@_jit
def _pool_grid(dz: NDArray[np.float64], sds: NDArray[np.float64], n_state: int) -> Pool:
    """The neighbour pool bucketed for :func:`_pool_knn`: a regular grid of g^A
    cells over the bounding box of the pool's scaled actions sa = dz[:, n_state:]
    (P, A) (g^A about P / POOL_CELL, one cell for A > 3), the entries by cell,
    each cell's by (d_s^2 = sds (P,), pool position) ascending (a counting
    sort by cell, then an insertion sort in each cell): (sa, sds, spos (their
    pool positions), lo (A,), cell widths w (A,), g, cell starts (g^A + 1,)),
    cell c holding [start[c], start[c + 1]), c = sum_j c_j g^j."""
    n_pool, dim = dz.shape
    n_action = dim - n_state
    g = 1
    if n_action <= 3:
        g = max(1, int((n_pool / POOL_CELL) ** (1.0 / n_action)))
    lo = np.empty(n_action)
    w = np.empty(n_action)
    for j in range(n_action):
        a_lo, a_hi = np.inf, -np.inf
        for i in range(n_pool):
            a_lo = min(a_lo, dz[i, n_state + j])
            a_hi = max(a_hi, dz[i, n_state + j])
        lo[j] = a_lo if n_pool > 0 else 0.0
        w[j] = (a_hi - a_lo) / g if n_pool > 0 and a_hi > a_lo else 1.0
    n_cell = g**n_action
    cell = np.empty(n_pool, dtype=np.intp)
    start = np.zeros(n_cell + 1, dtype=np.intp)
    for i in range(n_pool):
        c = 0
        stride = 1
        for j in range(n_action):
            cj = min(max(int((dz[i, n_state + j] - lo[j]) / w[j]), 0), g - 1)
            c += cj * stride
            stride *= g
        cell[i] = c
        start[c + 1] += 1
    for c in range(n_cell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    spos = np.empty(n_pool, dtype=np.intp)
    out_s = np.empty(n_pool)
    for i in range(n_pool):  # by cell, then by (d_s^2, position) within the cell
        c = cell[i]
        u = fill[c]
        fill[c] += 1
        s = sds[i]
        while u > start[c] and out_s[u - 1] > s:
            out_s[u] = out_s[u - 1]
            spos[u] = spos[u - 1]
            u -= 1
        out_s[u] = s
        spos[u] = i
    sa = np.empty((n_pool, n_action))
    for t in range(n_pool):
        for j in range(n_action):
            sa[t, j] = dz[spos[t], n_state + j]
    return (sa, out_s, spos, lo, w, g, start)


@_jit
def _smallest(v: NDArray[np.float64], count: int) -> NDArray[np.intp]:
    """Positions of the count smallest of v, ascending (ties: the lower position
    first), as the first count of a stable argsort."""
    out = np.empty(count, dtype=np.intp)
    val = np.empty(count)
    for t in range(count):
        out[t] = -1
        val[t] = np.inf
    for i in range(v.size):
        s = v[i]
        if s < val[count - 1] or out[count - 1] < 0:
            u = count - 1
            while u > 0 and (val[u - 1] > s or out[u - 1] < 0):
                val[u] = val[u - 1]
                out[u] = out[u - 1]
                u -= 1
            val[u] = s
            out[u] = i
    return out


@_jit
def _axis_gap(qa: float, lo: float, hi: float, eps: float) -> float:
    """Distance of qa to [lo, hi] less eps (>= 0): a lower bound despite rounding."""
    if qa < lo:
        return max(lo - qa - eps, 0.0)
    if qa > hi:
        return max(qa - hi - eps, 0.0)
    return 0.0


@_jit
def _pool_knn(
    pool: Pool,
    qa: NDArray[np.float64],
    k: int,
    out_i: NDArray[np.intp],
    out_d2: NDArray[np.float64],
    ci: NDArray[np.intp],
) -> None:
    """The k nearest pool entries to (s0, qa) in d_sa (exact), nearest first,
    into out_i (pool positions) and out_d2 (ties: the lower position first).
    The search starts from what out_i, out_d2 hold, sorted, the entries first:
    a slot holds a pool entry and its d_sa^2 as computed here (d_s^2, then the
    action terms in order), or -1 and a bound^2 that the k-th distance is
    known to lie below (inf: none); a slot still -1 at the end means fewer
    than k entries lie below that bound.
    Since d_sa^2 = d_s^2 + |za - qa|^2, a cell of :func:`_pool_grid` at box
    distance g_c from qa holds nothing nearer than g_c^2 + its first d_s^2:
    the cells are visited ring by ring (Chebyshev distance from qa's cell,
    an odometer over the ring's offsets), a cell's scan stops at the first
    entry whose d_s^2 + g_c^2 exceeds the k-th distance found, and the rings
    stop when their gap does. ci (2, A): scratch."""
    sa, sds, spos, lo, w, g, start = pool
    filled = 0
    while filled < k and out_i[filled] >= 0:
        filled += 1
    n_action = qa.size
    off = ci[1]
    cc = ci[0]
    for j in range(n_action):
        cc[j] = min(max(int(math.floor((qa[j] - lo[j]) / w[j])), 0), g - 1)
    for r in range(g):
        if r > 0:  # every cell of ring r lies beyond the block of rings < r along some axis
            gap = np.inf
            for j in range(n_action):
                eps = 1e-9 * w[j]
                if cc[j] - r >= 0:
                    gap = min(gap, max(qa[j] - (lo[j] + (cc[j] - r + 1) * w[j]) - eps, 0.0))
                if cc[j] + r <= g - 1:
                    gap = min(gap, max(lo[j] + (cc[j] + r) * w[j] - qa[j] - eps, 0.0))
            if gap == np.inf or gap * gap > out_d2[k - 1]:
                return
        for j in range(n_action):
            off[j] = max(-r, -cc[j])
        while True:
            ring = 0
            for j in range(n_action):
                ring = max(ring, abs(off[j]))
            if ring == r:
                flat = 0
                stride = 1
                box = 0.0
                for j in range(n_action):
                    cj = cc[j] + off[j]
                    flat += cj * stride
                    stride *= g
                    e = _axis_gap(qa[j], lo[j] + cj * w[j], lo[j] + (cj + 1) * w[j], 1e-9 * w[j])
                    box += e * e
                for t in range(start[flat], start[flat + 1]):
                    worst = out_d2[k - 1]
                    s = sds[t]
                    if s + box > worst:
                        break
                    for j in range(n_action):
                        d = sa[t, j] - qa[j]
                        s += d * d
                    row = spos[t]
                    if s < worst or (s == worst and row < out_i[k - 1]):
                        u = min(filled, k - 1)  # the slots past the filled ones hold the bound
                        while u > 0 and (
                            out_d2[u - 1] > s or (out_d2[u - 1] == s and out_i[u - 1] > row)
                        ):
                            out_d2[u] = out_d2[u - 1]
                            out_i[u] = out_i[u - 1]
                            u -= 1
                        out_d2[u] = s
                        out_i[u] = row
                        filled = min(filled + 1, k)
            # next offset (odometer, axis 0 fastest); inside the ring's interior along the
            # other axes, axis 0 jumps from -r to r
            j = 0
            while j < n_action:
                hi_j = min(r, g - 1 - cc[j])
                step = 1
                if j == 0 and r > 0:
                    inner = True
                    for t in range(1, n_action):
                        if abs(off[t]) == r:
                            inner = False
                            break
                    if inner and off[0] == -r:
                        step = 2 * r
                if off[j] + step <= hi_j:
                    off[j] += step
                    break
                off[j] = max(-r, -cc[j])
                j += 1
            if j == n_action:
                break


@_jit_inline
def _box_d2(
    lo: NDArray[np.float64], hi: NDArray[np.float64], nd: int, q: NDArray[np.float64], cols: int
) -> float:
    """Squared distance of q (its first cols features) to the box [lo[nd], hi[nd]]
    of a KD-tree node: sum_j max(lo_j - q_j, 0, q_j - hi_j)^2."""
    box = 0.0
    for j in range(cols):
        qj = q[j]
        a = lo[nd, j]
        if qj < a:
            box += (a - qj) * (a - qj)
        else:
            a = hi[nd, j]
            if qj > a:
                box += (qj - a) * (qj - a)
    return box


# ---------------------------------------------------------------- the dataset's index
@_jit
def _knn_index(
    z: NDArray[np.float64],
    tree: Tree,
    tree_end: int,
    head: int,
    n: int,
    q: NDArray[np.float64],
    k: int,
    out_i: NDArray[np.intp],
    out_d2: NDArray[np.float64],
    stack: NDArray[np.intp],
) -> None:
    """The k nearest alive slots (head <= slot < n) of the dataset z to q in
    its first q.size columns, nearest first: the tree over the slots below
    tree_end, then the buffer [max(tree_end, head), n) by brute force. A
    node's children get their box distances when it is opened (one pass over
    the axes for both), a leaf's points are read in tree order and only those
    within the k-th distance so far are looked up and inserted."""
    perm, nodes, lo, hi, tpts = tree
    cols = q.size
    for t in range(k):
        out_d2[t] = np.inf
        out_i[t] = -1
    worst = np.inf
    box = np.empty(stack.size)  # the squared box distance of each stacked node
    top = 0
    if tree_end > head:
        stack[0] = 0
        box[0] = 0.0
        top = 1
    while top > 0:
        top -= 1
        if box[top] > worst:
            continue
        nd = stack[top]
        left = nodes[nd, 2]
        if left >= 0:
            right = nodes[nd, 3]
            dl = _box_d2(lo, hi, left, q, cols)
            dr = _box_d2(lo, hi, right, q, cols)
            if dl <= dr:
                stack[top], box[top] = right, dr
                stack[top + 1], box[top + 1] = left, dl
            else:
                stack[top], box[top] = left, dl
                stack[top + 1], box[top + 1] = right, dr
            top += 2
            continue
        for t in range(nodes[nd, 0], nodes[nd, 1]):
            s = 0.0
            for j in range(cols):
                d = tpts[t, j] - q[j]
                s += d * d
            if s <= worst:
                row = perm[t]
                if row >= head:
                    _insert(s, row, k, out_i, out_d2)
                    worst = out_d2[k - 1]
    for row in range(max(tree_end, head), n):
        _insert(_d2(z, row, q, cols), row, k, out_i, out_d2)


@_jit
def _insert(
    s: float, row: int, k: int, out_i: NDArray[np.intp], out_d2: NDArray[np.float64]
) -> None:
    """Put row at squared distance s among the k best (ascending distance, ties:
    lower row first)."""
    if s < out_d2[k - 1] or (s == out_d2[k - 1] and row < out_i[k - 1]):
        u = k - 1
        while u > 0 and (out_d2[u - 1] > s or (out_d2[u - 1] == s and out_i[u - 1] > row)):
            out_d2[u] = out_d2[u - 1]
            out_i[u] = out_i[u - 1]
            u -= 1
        out_d2[u] = s
        out_i[u] = row


@_jit
def knn_index(
    z: NDArray[np.float64],
    tree: Tree,
    tree_end: int,
    head: int,
    n: int,
    zq: NDArray[np.float64],
    k: int,
) -> NDArray[np.intp]:
    """The k nearest alive slots of each query row zq (m, cols) in the first
    cols columns of z, nearest first (m, k); k <= the alive count."""
    m = zq.shape[0]
    out = np.empty((m, k), dtype=np.intp)
    d2 = np.empty(k)
    stack = np.empty(tree[1].shape[0] + 1, dtype=np.intp)
    for r in range(m):
        _knn_index(z, tree, tree_end, head, n, zq[r], k, out[r], d2, stack)
    return out


@_jit
def nearest_distances(
    z: NDArray[np.float64],
    tree: Tree,
    tree_end: int,
    head: int,
    n: int,
    zq: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The distance of each query row zq (m, cols) to its nearest alive slot in
    the first cols columns of z (as :func:`knn_index` with k = 1), (m,)."""
    m = zq.shape[0]
    out = np.empty(m)
    i1 = np.empty(1, dtype=np.intp)
    d1 = np.empty(1)
    stack = np.empty(tree[1].shape[0] + 1, dtype=np.intp)
    for r in range(m):
        _knn_index(z, tree, tree_end, head, n, zq[r], 1, i1, d1, stack)
        out[r] = math.sqrt(d1[0])
    return out


@_jit
def ball_index(
    z: NDArray[np.float64],
    tree: Tree,
    tree_end: int,
    head: int,
    n: int,
    q: NDArray[np.float64],
    radius: float,
) -> NDArray[np.intp]:
    """The alive slots within ``radius`` of q in the first q.size columns of z:
    the tree's in tree order, then the buffer's. A node whose farthest box
    corner, sum_j max(q_j - lo_j, hi_j - q_j)^2, is within radius^2 holds
    only points within it (rounding is monotone): its points are taken
    without a distance each; a node of at most BALL_SCAN points is read
    whole, not descended (same order: a node's points are contiguous)."""
    perm, nodes, lo, hi, tpts = tree
    cols = q.size
    r2 = radius * radius
    out = np.empty(n - head, dtype=np.intp)
    count = 0
    stack = np.empty(nodes.shape[0] + 1, dtype=np.intp)
    top = 0
    if tree_end > head:
        stack[0] = 0
        top = 1
    while top > 0:
        top -= 1
        nd = stack[top]
        if _box_d2(lo, hi, nd, q, cols) > r2:
            continue
        start, end = nodes[nd, 0], nodes[nd, 1]
        if _far_d2(lo, hi, nd, q, cols) <= r2:
            for t in range(start, end):
                row = perm[t]
                if row >= head:
                    out[count] = row
                    count += 1
            continue
        left = nodes[nd, 2]
        if left >= 0 and end - start > BALL_SCAN:  # the right child (lower positions) first
            stack[top] = left
            stack[top + 1] = nodes[nd, 3]
            top += 2
            continue
        for t in range(start, end):
            if _d2(tpts, t, q, cols) <= r2:
                row = perm[t]
                if row >= head:
                    out[count] = row
                    count += 1
    for row in range(max(tree_end, head), n):
        if _d2(z, row, q, cols) <= r2:
            out[count] = row
            count += 1
    return out[:count].copy()


@_jit_inline
def _far_d2(
    lo: NDArray[np.float64], hi: NDArray[np.float64], nd: int, q: NDArray[np.float64], cols: int
) -> float:
    """Squared distance of q (its first cols features) to the farthest corner of
    the box [lo[nd], hi[nd]]: sum_j max(q_j - lo_j, hi_j - q_j)^2."""
    far = 0.0
    for j in range(cols):
        d = max(q[j] - lo[nd, j], hi[nd, j] - q[j])
        far += d * d
    return far


@_jit
def _d2(z: NDArray[np.float64], row: int, q: NDArray[np.float64], cols: int) -> float:
    s = 0.0
    for j in range(cols):
        d = z[row, j] - q[j]
        s += d * d
    return s


# --------------------------------------------------------------------- the selection
@_jit
def _evaluate(
    a: NDArray[np.float64],
    out: NDArray[np.float64],
    dz: NDArray[np.float64],
    b: NDArray[np.float64],
    pool: Pool,
    scale_a: NDArray[np.float64],
    radius: float,
    fit: Fit,
    counts: NDArray[np.int64],
    scratch: tuple,  # type: ignore[type-arg]
) -> bool:
    """Q(s0, a) of raw actions a (m, A) into out (m,), as :class:`learner.lwr.StateQ`
    does from its pool (bucketed, see :func:`_pool_knn`); False (and out undefined)
    if some answer's k-th distance exceeds the pool radius (the pool cannot
    vouch for it). ``scratch``: the work arrays of :func:`_scratch`, whose
    ``last`` (A + 1,) holds the scaled action of the selection's last query and
    its k-th distance d_k (-1: none yet): d_k(q) <= d_k(last) + |q - last| (the
    triangle inequality) bounds each k-NN search from the start."""
    kk, k_full, h, visited2, spread_tol = fit
    work, kt, q, loc, dl, diff, d2, bb, ci, keep, last = scratch
    n_action = a.shape[1]
    dim = dz.shape[1]
    n_state = dim - n_action
    limit = radius * radius * (1 - 1e-9)
    for r in range(a.shape[0]):
        step2 = 0.0
        for j in range(n_action):
            q[j] = a[r, j] * scale_a[j]
            step2 += (q[j] - last[j]) * (q[j] - last[j])
        bound2 = np.inf
        if last[n_action] >= 0:
            bound = (last[n_action] + math.sqrt(step2)) * (1 + 1e-9)
            bound2 = bound * bound
        for i in range(kk):
            loc[i] = -1
            dl[i] = bound2
        _pool_knn(pool, q, kk, loc, dl, ci)
        if loc[kk - 1] < 0:  # fewer than kk below the bound (rounding, or a bound of 0)
            for i in range(kk):
                dl[i] = np.inf
            _pool_knn(pool, q, kk, loc, dl, ci)
        last[:n_action] = q
        last[n_action] = math.sqrt(dl[kk - 1])
        far2 = 0.0
        for i in range(kk):
            row = loc[i]
            s = 0.0
            for j in range(dim):
                d = dz[row, j] - q[j - n_state] if j >= n_state else dz[row, j]
                diff[i, j] = d
                s += d * d
            d2[i] = s
            bb[i] = b[row]
            far2 = max(far2, s)
        if far2 > limit:
            return False
        v, c = _fit_one(diff, d2, bb, kk, k_full, h, visited2, spread_tol, work, kt, keep)
        out[r] = v
        counts[c] += 1
    return True


@_jit
def _scratch(kk: int, dim: int, n_action: int) -> tuple:  # type: ignore[type-arg]
    """The work arrays of :func:`_evaluate`, made once per selection."""
    p = dim + 1
    return (
        np.empty((4 * p + 1, p)),
        np.empty((p + 1, kk)),
        np.zeros(n_action),
        np.empty(kk, dtype=np.intp),
        np.empty(kk),
        np.empty((kk, dim)),
        np.empty(kk),
        np.empty(kk),
        np.empty((2, n_action), dtype=np.intp),
        np.empty(p, dtype=np.bool_),
        np.full(n_action + 1, -1.0),
    )


@_jit
def _plateau_candidates(
    near_value: NDArray[np.float64], floor: float, budget: int
) -> NDArray[np.intp]:
    """:func:`learner.lwr.plateau_candidates`: positions, ascending, of the values
    above floor, at most budget of them (the highest first, ties in order)."""
    todo = np.flatnonzero(near_value > floor)
    if todo.size > budget:
        todo = np.sort(todo[np.argsort(-near_value[todo], kind="mergesort")[:budget]])
    return todo


@_jit
def _screen_lattice(
    lattice: NDArray[np.float64],
    keep: int,
    pool: Pool,
    b: NDArray[np.float64],
    scale_a: NDArray[np.float64],
    radius: float,
    ci: NDArray[np.intp],
) -> tuple[NDArray[np.intp], bool]:
    """Rows, ascending, of the ``keep`` lattice points (m, A) whose nearest pool
    entries (d_sa, :func:`_pool_knn`) store the most, ties in order (every row
    if keep >= m); False if a nearest entry lies beyond the pool radius (the
    pool cannot vouch for it). ci (2, A): scratch."""
    n_lat, n_action = lattice.shape
    if keep >= n_lat:
        return np.arange(n_lat), True
    near_value = np.empty(n_lat)
    i1 = np.empty(1, dtype=np.intp)
    d1 = np.empty(1)
    qa = np.empty(n_action)
    for r in range(n_lat):
        for j in range(n_action):
            qa[j] = lattice[r, j] * scale_a[j]
        i1[0] = -1
        d1[0] = np.inf
        _pool_knn(pool, qa, 1, i1, d1, ci)
        if math.sqrt(d1[0]) > radius:
            return np.arange(0), False
        near_value[r] = b[i1[0]]
    return _plateau_candidates(near_value, -np.inf, keep), True


@_jit
def _argmax(v: NDArray[np.float64]) -> int:
    best = 0
    for i in range(1, v.size):
        if v[i] > v[best]:
            best = i
    return best


@_jit
def _compass(
    best_x: NDArray[np.float64],
    best_q: float,
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    compass: NDArray[np.float64],
    rounds: int,
    args: tuple,  # type: ignore[type-arg]
) -> tuple[NDArray[np.float64], float, int]:
    """:func:`learner.selection.compass_search` from (best_x, best_q): (action,
    value, DONE), or FAR when the pool cannot vouch for an answer."""
    m, n = compass.shape
    cand = np.empty((m, n))
    q = np.empty(m)
    scale = 1.0
    for _ in range(rounds):
        for i in range(m):
            for j in range(n):
                cand[i, j] = min(max(best_x[j] + scale * compass[i, j], low[j]), high[j])
        if not _evaluate(cand, q, *args):
            return np.zeros(n), 0.0, FAR
        i = _argmax(q)
        if q[i] > best_q:
            best_x = cand[i].copy()
            best_q = q[i]
        else:
            scale *= 0.5
    return best_x, best_q, DONE


@_jit
def select(
    x: NDArray[np.float64],
    z: NDArray[np.float64],
    y: NDArray[np.float64],
    pool: NDArray[np.intp],
    zs: NDArray[np.float64],
    radius: float,
    scale_a: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    fit: Fit,
    search: Search,
    counts: NDArray[np.int64],
) -> tuple[NDArray[np.float64], float, int]:
    """The Nelder-Mead selection of :meth:`learner.lwrq.LWRQ.best_action` at
    one scaled state zs from its neighbour pool (the slots of x raw, z scaled,
    y labels with d_s <= radius, see :class:`learner.lwr.StateQ`): the
    k_select nearest states' actions and the ``lattice_keep`` lattice points
    of :func:`_screen_lattice` seed the Nelder-Mead search of
    :func:`learner.selection.nelder_mead` (``nm_iter`` iterations; each
    evaluates the reflection, then only the trial point its value asks for),
    then the plateau probes, then ``rounds`` of the compass search of
    :func:`learner.selection.compass_search` by the offsets ``compass`` (m, A)
    (the fields of ``search``, see :data:`Search`; Q's parameters ``fit``, see
    :data:`Fit`). Returns (action, value, DONE) or (-, -, FAR) when the pool
    cannot vouch for an answer (fewer than kk or k_select entries, or an
    answer beyond the radius): the caller then uses the reference path.
    Outcomes are added to counts."""
    kk = fit[0]
    lattice, lattice_keep, ring, k_select, nm_iter, probes, probe_budget, compass, rounds = search
    n_pool = pool.size
    dim = z.shape[1]
    n_action = low.size
    n_state = dim - n_action
    fail = (np.zeros(n_action), 0.0, FAR)
    if n_pool < kk or n_pool < k_select:
        return fail
    dz = np.empty((n_pool, dim))
    b = np.empty(n_pool)
    d2_s = np.empty(n_pool)
    for i in range(n_pool):
        s = 0.0
        for j in range(dim):
            v = z[pool[i], j]
            if j < n_state:
                v -= zs[j]
                s += v * v
            dz[i, j] = v
        d2_s[i] = s
        b[i] = y[pool[i]]
    sorted_pool = _pool_grid(dz, d2_s, n_state)
    near = _smallest(d2_s, k_select)  # the k_select nearest states (d_s): the search's starts
    scratch = _scratch(kk, dim, n_action)
    ci = scratch[8]
    lat_rows, ok = _screen_lattice(lattice, lattice_keep, sorted_pool, b, scale_a, radius, ci)
    if not ok:
        return fail
    n_seed = k_select + lat_rows.size
    seeds = np.empty((n_seed, n_action))
    for i in range(k_select):
        for j in range(n_action):
            seeds[i, j] = min(max(x[pool[near[i]], n_state + j], low[j]), high[j])
    for i in range(lat_rows.size):
        seeds[k_select + i] = lattice[lat_rows[i]]
    args = (dz, b, sorted_pool, scale_a, radius, fit, counts, scratch)
    q_seed = np.empty(n_seed)
    if not _evaluate(seeds, q_seed, *args):
        return fail
    i0 = _argmax(q_seed)
    best_x = seeds[i0].copy()
    best_q = q_seed[i0]
    # Nelder-Mead (learner.selection.nelder_mead, step 0.1, xtol 1e-2, ftol 1e-6)
    n = n_action
    span = high - low
    simplex = np.empty((n + 1, n))
    for v in range(n + 1):
        simplex[v] = best_x
    for j in range(n):
        d = 0.1 * span[j]
        simplex[j + 1, j] += d if best_x[j] + d <= high[j] else -d
    f = np.empty(n + 1)
    f[0] = -best_q
    tmp = np.empty(n + 1)
    if not _evaluate(simplex[1:], tmp, *args):
        return fail
    f[1:] = -tmp[:n]
    trial = np.empty((4, n))
    q1 = np.empty(1)
    for _ in range(nm_iter):
        order = np.argsort(f, kind="mergesort")
        simplex = simplex[order].copy()
        f = f[order].copy()
        xs = 0.0
        fs = 0.0
        for v in range(1, n + 1):
            fs = max(fs, abs(f[v] - f[0]))
            for j in range(n):
                xs = max(xs, abs(simplex[v, j] - simplex[0, j]) / span[j])
        if xs <= 1e-2 and fs <= 1e-6 * (1 + abs(f[0])):
            break
        if f[n] == f[0]:
            break
        centroid = np.zeros(n)
        for v in range(n):
            centroid += simplex[v]
        centroid /= n
        for t in range(4):
            for j in range(n):
                c = centroid[j] + NM_COEF[t] * (centroid[j] - simplex[n, j])
                trial[t, j] = min(max(c, low[j]), high[j])
        # the reflection, then only the trial point its value asks for
        if not _evaluate(trial[0:1], q1, *args):
            return fail
        fr = -q1[0]
        second = 1 if fr < f[0] else (-1 if fr < f[n - 1] else (2 if fr < f[n] else 3))
        if second > 0 and not _evaluate(trial[second : second + 1], q1, *args):
            return fail
        f2 = -q1[0]
        if second == 1:
            if f2 < fr:
                simplex[n], f[n] = trial[1], f2
            else:
                simplex[n], f[n] = trial[0], fr
        elif second == -1:
            simplex[n], f[n] = trial[0], fr
        elif second == 2 and f2 <= fr:
            simplex[n], f[n] = trial[2], f2
        elif second == 3 and f2 < f[n]:
            simplex[n], f[n] = trial[3], f2
        else:
            for v in range(1, n + 1):
                simplex[v] = simplex[0] + 0.5 * (simplex[v] - simplex[0])
            if not _evaluate(simplex[1:], tmp, *args):
                return fail
            f[1:] = -tmp[:n]
    i_min = 0
    for v in range(1, n + 1):
        if f[v] < f[i_min]:
            i_min = v
    if -f[i_min] > best_q:
        best_x = simplex[i_min].copy()
        best_q = -f[i_min]
    # the plateau probes: rings about the actions of the pool entries storing the most
    n_above = 0
    for i in range(n_pool):
        if b[i] > best_q:
            n_above += 1
    if n_above == 0:
        return _compass(best_x, best_q, low, high, compass, rounds, args)
    above = np.empty(n_above, dtype=np.intp)
    t = 0
    for i in range(n_pool):
        if b[i] > best_q:
            above[t] = i
            t += 1
    if n_above > probes:
        above = above[np.argsort(b[above], kind="mergesort")[n_above - probes :]]
    n_ring = ring.shape[0]
    cand = np.empty((above.size * n_ring, n))
    for c in range(above.size):
        for r in range(n_ring):
            for j in range(n):
                v = x[pool[above[c]], n_state + j] + ring[r, j]
                cand[c * n_ring + r, j] = min(max(v, low[j]), high[j])
    q = np.zeros(n)
    i1 = np.empty(1, dtype=np.intp)
    d1 = np.empty(1)
    near_value = np.empty(cand.shape[0])
    for r in range(cand.shape[0]):
        centre = above[r // n_ring]  # a candidate's ring centre bounds its nearest entry
        s = d2_s[centre]
        for j in range(n):
            q[j] = cand[r, j] * scale_a[j]
            d = dz[centre, n_state + j] - q[j]
            s += d * d
        i1[0] = centre
        d1[0] = s
        _pool_knn(sorted_pool, q, 1, i1, d1, scratch[8])
        if math.sqrt(d1[0]) > radius:
            return fail
        near_value[r] = b[i1[0]]
    todo = _plateau_candidates(near_value, best_q, probe_budget)
    if todo.size == 0:
        return _compass(best_x, best_q, low, high, compass, rounds, args)
    q_todo = np.empty(todo.size)
    if not _evaluate(cand[todo], q_todo, *args):
        return fail
    i2 = _argmax(q_todo)
    if q_todo[i2] > best_q:
        best_x = cand[todo[i2]].copy()
        best_q = q_todo[i2]
    return _compass(best_x, best_q, low, high, compass, rounds, args)


# ------------------------------------------------------- the nearest-state decision
@_jit
def nearest_state_action(
    x: NDArray[np.float64],
    z: NDArray[np.float64],
    y: NDArray[np.float64],
    tree: Tree,
    tree_end: int,
    head: int,
    n: int,
    zs: NDArray[np.float64],
    select_radius: float,
    low: NDArray[np.float64],
    high: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float]:
    """The ``neighbour`` selection of :meth:`learner.airship.AirshipUnit.best_action`
    at one scaled state zs (n_state,), by the state tree of the dataset
    (raw x, scaled z, labels y, see :func:`knn_index`): d0, the state distance
    (Eq. 3.1) of the nearest entry; of the entries with d_s <= d0 (1 + 1e-12)
    + select_radius, the one storing the most (ties: the lowest slot, the
    oldest); its action clipped to [low, high] and its value."""
    cols = zs.size
    i1 = np.empty(1, dtype=np.intp)
    d1 = np.empty(1)
    stack = np.empty(tree[1].shape[0] + 1, dtype=np.intp)
    _knn_index(z, tree, tree_end, head, n, zs, 1, i1, d1, stack)
    best = i1[0]
    radius = math.sqrt(_d2(z, best, zs, cols)) * (1 + 1e-12) + select_radius
    r2 = radius * radius
    found = -1
    perm, nodes, lo, hi, tpts = tree
    top = 0
    if tree_end > head:
        stack[0] = 0
        top = 1
    while top > 0:
        top -= 1
        nd = stack[top]
        if _box_d2(lo, hi, nd, zs, cols) > r2:
            continue
        left = nodes[nd, 2]
        if left >= 0:
            stack[top] = left
            stack[top + 1] = nodes[nd, 3]
            top += 2
            continue
        for t in range(nodes[nd, 0], nodes[nd, 1]):
            if _d2(tpts, t, zs, cols) <= r2:
                row = perm[t]
                if row >= head and (
                    found < 0 or y[row] > y[found] or (y[row] == y[found] and row < found)
                ):
                    found = row
    for row in range(max(tree_end, head), n):
        if _d2(z, row, zs, cols) <= r2:
            if found < 0 or y[row] > y[found] or (y[row] == y[found] and row < found):
                found = row
    if found < 0:  # rounding: the nearest entry itself
        found = best
    n_action = low.size
    action = np.empty(n_action)
    for j in range(n_action):
        action[j] = min(max(x[found, cols + j], low[j]), high[j])
    return action, y[found]


@_jit
def select_state(
    x: NDArray[np.float64],
    z: NDArray[np.float64],
    y: NDArray[np.float64],
    tree_sa: Tree,
    tree_s: Tree,
    tree_end: int,
    head: int,
    n: int,
    zs: NDArray[np.float64],
    za_probe: NDArray[np.float64],
    scale_a: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    fit: Fit,
    search: Search,
    counts: NDArray[np.int64],
) -> tuple[NDArray[np.float64], float, int]:
    """:func:`select` at the scaled state zs with its neighbour pool found here
    (:meth:`learner.lwr.LWR.state_pool`): the radius R, the largest kk-th
    neighbour distance (d_sa, by the dataset's tree tree_sa) of the scaled
    probe actions za_probe (m, n_action) at zs, x (1 + 1e-9); the pool, every
    alive slot with d_s <= R (by the state tree tree_s). One call per selection."""
    kk = fit[0]
    n_state = zs.size
    n_action = za_probe.shape[1]
    q = np.empty(n_state + n_action)
    q[:n_state] = zs
    out_i = np.empty(kk, dtype=np.intp)
    out_d2 = np.empty(kk)
    stack = np.empty(max(tree_sa[1].shape[0], tree_s[1].shape[0]) + 1, dtype=np.intp)
    far2 = 0.0
    for r in range(za_probe.shape[0]):
        q[n_state:] = za_probe[r]
        _knn_index(z, tree_sa, tree_end, head, n, q, kk, out_i, out_d2, stack)
        far2 = max(far2, _d2(z, out_i[kk - 1], q, q.size))
    radius = math.sqrt(far2) * (1 + 1e-9)
    pool = ball_index(z, tree_s, tree_end, head, n, zs, radius)
    return select(x, z, y, pool, zs, radius, scale_a, low, high, fit, search, counts)
