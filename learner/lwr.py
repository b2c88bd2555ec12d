"""Action-value approximation by locally weighted regression (Sec. 3.3, Fig. 3.6).

The dataset holds feature vectors x = (s, a) (states first, then actions) and
their labels y = Q(s, a). Distances are the weighted Euclidean distances of
Eqs. (3.1)-(3.2) with a diagonal M: every feature is stored scaled by
sqrt(M_jj), so the plain Euclidean distance of the scaled coordinates z is
d_sa (all features) or d_s (the state features only).

Neighbour search. The dissertation sorts all n distances per query
(Sec. 3.3.2); here two KD-trees (:func:`learner.kernel.build_tree`, one over
z, one over the state part of z) hold the bulk of the entries, and the most recent
entries sit in a small buffer searched by brute force; the k nearest of the
union are exact. The trees are rebuilt (and dropped entries compacted away)
once the buffer or the count of dropped entries passes a threshold growing
as sqrt(n), so a single add costs O(sqrt(n)) amortised instead of a rebuild.
The dissertation's sort is kept as :func:`neighbours_by_sort`, the reference
path of tests and benchmarks.

Entries are kept in insertion order; :meth:`LWR.drop_oldest` removes the
oldest ones (the capacity policy of :class:`learner.lwrq.LWRQ`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from learner import kernel
from learner.kernel import (
    HULL_SLACK,
    OUTCOMES,
    OUTSIDE_HULL,
    RCOND,
    REG,
    REGRESSION,
    SINGULAR,
    SPREAD_FLOOR,
    TOO_FEW,
    VISITED,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: the spread tolerance tau of :class:`LWR`: a column whose weighted residual spread
#: among the neighbours is below tau x their total spread is dropped from Eq. (3.31)
SPREAD_TOL = 0.1
#: the last two columns of [K, 0] (Eqs. 3.29-3.30): the intercept column and zero
_ONE_ZERO = np.array([1.0, 0.0])
#: brute-force distance block: queries x entries per numpy call (memory bound)
_BLOCK = 1 << 18


def as_rows(name: str, value: object, width: int) -> FloatArray:
    """``value`` as a float (m, width) array (a single row may be 1-D), not
    checked for NaN / inf. Raises ValueError naming ``name`` for a wrong shape."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == width:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (m, {width}), got {arr.shape}")
    return arr


def check_array(name: str, value: object, width: int) -> FloatArray:
    """``value`` as a finite float (m, width) array (a single row may be 1-D).

    Raises ValueError naming ``name`` for a wrong shape or a NaN / inf.
    """
    arr = as_rows(name, value, width)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def sq_dist(zq: FloatArray, z: FloatArray) -> FloatArray:
    """Squared Euclidean distances between rows, (m, D) x (n, D) -> (m, n),
    blocked so memory stays bounded (the one distance formula of this module)."""
    m, n = zq.shape[0], z.shape[0]
    out = np.empty((m, n))
    step = max(1, _BLOCK // max(1, n * zq.shape[1]))
    for i in range(0, m, step):
        diff = zq[i : i + step, None, :] - z[None, :, :]
        np.einsum("mnd,mnd->mn", diff, diff, out=out[i : i + step])
    return out


def neighbours_by_sort(z: FloatArray, zq: FloatArray, k: int) -> IntArray:
    """The dissertation's neighbour search (Sec. 3.3.2): all distances to the
    query, fully sorted (quicksort), the first k taken. Reference path only."""
    d2 = sq_dist(zq, z)
    return np.argsort(d2, axis=1, kind="quicksort")[:, :k]


def count_outcomes(source: NDArray[np.integer]) -> dict[str, int]:
    """How many of the outcome codes ``source`` (e.g. ``Prediction.source``)
    are each Fig. 3.6 outcome, by name (:data:`OUTCOMES`)."""
    counts = np.bincount(np.asarray(source, dtype=np.intp).reshape(-1), minlength=len(OUTCOMES))
    return dict(zip(OUTCOMES, (int(c) for c in counts), strict=True))


@dataclass(frozen=True)
class Prediction:
    """Batched outcome of Fig. 3.6: ``value`` (m,), ``source`` (m,) one of the
    outcome codes, the neighbours used ``idx`` (m, k') (dataset slots, nearest
    first) and their kernel weights ``w`` (m, k') = exp(-d^2/h^2) (Eq. 3.32)."""

    value: FloatArray
    source: NDArray[np.int8]
    idx: IntArray
    w: FloatArray


def _cholesky(g: FloatArray) -> tuple[FloatArray, NDArray[np.bool_] | None]:
    """Batched Cholesky factors of symmetric (m, q, q) matrices; a matrix that
    rounding made indefinite gets zeros and True in the returned mask (None:
    every factorisation succeeded)."""
    try:
        return np.asarray(np.linalg.cholesky(g), dtype=np.float64), None
    except np.linalg.LinAlgError:
        out, failed = np.zeros_like(g), np.zeros(g.shape[0], dtype=bool)
        for i in range(g.shape[0]):
            try:
                out[i] = np.linalg.cholesky(g[i])
            except np.linalg.LinAlgError:
                failed[i] = True
        return out, failed


class LWR:
    """Locally weighted regression over a growing dataset (Sec. 3.3).

    Parameters
    ----------
    feature_weights:
        diagonal of M_sa in Eq. (3.2), one positive weight per feature
        (states first); typically 1 / (anticipated max)^2 (Sec. 3.1).
    n_state:
        how many leading features are the state (for d_s, Eq. 3.1).
    h:
        Gaussian kernel bandwidth in units of d_sa, w = exp(-d^2/h^2) (Eq. 3.32,
        whose printed exponent lacks the minus sign).
    k:
        neighbours per local model (Sec. 3.3.2: 20).
    visited_distance:
        a query closer than this (d_sa) to an entry counts as that visited
        pair and gets its stored value (Fig. 3.6); 0 means exact matches only.
    spread_tol:
        tau, the spread below which a column is dropped from the local model
        (default :data:`SPREAD_TOL`; 0 keeps every column: the plain Eq. 3.31
        of the dissertation, singular on degenerate neighbours).

    Degenerate neighbours. The local model is fitted in K = [(z_i - z_q) / r, 1],
    the scaled offsets divided by the neighbourhood radius r = max_i |z_i - z_q|.
    Taking the intercept first and then the columns in order (states, then
    actions), column j is dropped when its weighted residual sum of squares,
    after the intercept and the kept columns before it (d_j, the j-th
    pivot^2 of the Cholesky factor of K^T W K), is at most tau^2 times the
    total, the weighted sum of squares of all offsets about their weighted
    mean:

        d_j <= tau^2 sum_l sum_i w_i (k_il - kbar_l)^2,  kbar_l = sum_i w_i k_il / sum_i w_i.

    A constant feature (d = 0 after the intercept), the second of duplicated
    columns, an action that is a function of the state along a
    demonstration (a rank-deficient action block) carry no information the
    neighbours can fit. The test is relative to the neighbours' own spread,
    so it depends neither on the data's scale, nor on how the kernel
    concentrates the weights, nor on how far the query lies (a far query
    is still caught by the hull); in an isotropic neighbourhood of D columns
    each holds 1/D of the total, kept for tau^2 < 1/D. The tolerance is at
    least (SPREAD_FLOOR r)^2 sum_i w_i: a spread below that fraction of the
    radius is rounding, whatever the weights (it bounds the condition of
    K^T W K). A dropped column gets
    slope 0 (the limit of an infinite ridge on it: Eq. 3.31 on the remaining
    columns), and it is dropped from the elliptic hull too (Eqs. 3.29-3.30
    on the same columns: x_p^T (K_S^T K_S)^-1 x_p <= max_i h_ii): the query's
    offset along a direction the neighbours do not span is neither fitted
    nor tested. If no column is kept there is no local model: singular. The
    kept columns are fitted exactly (no shrinkage: a linear function is
    still reproduced to rounding), with pivots bounded below, so K^T W K
    (and K^T K, which dominates it as w_i <= 1) stays positive definite.
    """

    def __init__(
        self,
        feature_weights: FloatArray,
        n_state: int,
        *,
        h: float,
        k: int,
        visited_distance: float,
        spread_tol: float = SPREAD_TOL,
    ) -> None:
        m = np.asarray(feature_weights, dtype=np.float64)
        if m.ndim != 1 or m.size < 1 or not np.all(np.isfinite(m)) or np.any(m <= 0):
            raise ValueError(f"feature weights must be a 1-D array of positive numbers, got {m}")
        if not 0 < int(n_state) <= m.size:
            raise ValueError(f"n_state must lie in 1..{m.size}, got {n_state}")
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"bandwidth h must be positive, got {h}")
        if int(k) < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        if not (np.isfinite(visited_distance) and visited_distance >= 0):
            raise ValueError(f"visited distance must be >= 0, got {visited_distance}")
        if not (np.isfinite(spread_tol) and 0 <= spread_tol < 1):
            raise ValueError(f"spread tolerance must lie in [0, 1), got {spread_tol}")
        self.feature_weights = m
        self.n_state = int(n_state)
        self.h = float(h)
        self.k = int(k)
        self.visited_distance = float(visited_distance)
        self.spread_tol = float(spread_tol)
        self._sqrt_m = np.sqrt(m)
        dim = m.size
        self._x = np.empty((1024, dim))  # raw features, slots [head, n) alive
        self._z = np.empty((1024, dim))  # scaled by sqrt(M): d_sa is Euclidean here
        self._y = np.empty(1024)  # labels Q(s, a)
        self._head = 0  # first alive slot: slots < head were dropped (oldest first)
        self._n = 0  # slots in use
        self._tree_end = 0  # slots [0, tree_end) are in the trees
        self._tree_sa = self._tree_s = kernel.build_tree(np.empty((0, 1)), kernel.LEAF_S)
        #: Fig. 3.6 outcomes counted since construction or reset, by code
        self.outcomes = np.zeros(len(OUTCOMES), dtype=np.int64)

    # ----------------------------------------------------------------- data
    @property
    def dim(self) -> int:
        return int(self.feature_weights.size)

    def __len__(self) -> int:
        return self._n - self._head

    @property
    def fit_params(self) -> tuple[int, int, float, float, float]:
        """Fig. 3.6's parameters as the compiled kernels take them
        (:data:`learner.kernel.Fit`): (kk = min(k, len), k, h, visited
        distance^2, spread tolerance)."""
        return min(self.k, len(self)), self.k, self.h, self.visited_distance**2, self.spread_tol

    @property
    def features(self) -> FloatArray:
        """The alive feature rows (len, dim), oldest first (a copy)."""
        return self._x[self._head : self._n].copy()

    @property
    def labels(self) -> FloatArray:
        """The alive labels (len,), oldest first (a copy)."""
        return self._y[self._head : self._n].copy()

    @property
    def slots(self) -> IntArray:
        """The alive slots, oldest first (valid until the next add or drop)."""
        return np.arange(self._head, self._n)

    def scale(self, x: FloatArray) -> FloatArray:
        """Raw features (m, dim) -> scaled coordinates z = x sqrt(M)."""
        return x * self._sqrt_m

    def value_at(self, slots: IntArray) -> FloatArray:
        """Stored labels of slots."""
        return self._y[slots].copy()

    def features_at(self, slots: IntArray) -> FloatArray:
        """Raw feature rows of slots."""
        return self._x[slots].copy()

    def scaled_at(self, slots: IntArray) -> FloatArray:
        """Scaled feature rows z of slots."""
        return self._z[slots].copy()

    def set_values(self, slots: IntArray, values: FloatArray) -> None:
        """Overwrite stored labels (Eqs. 3.33-3.34 act on stored entries)."""
        self._y[slots] = values

    def append(self, x: FloatArray, y: FloatArray) -> None:
        """Append entries (m, dim) with labels (m,); no sparsification here."""
        m = x.shape[0]
        if self._n + m > self._x.shape[0]:
            self._grow(self._n + m)
        self._x[self._n : self._n + m] = x
        self._z[self._n : self._n + m] = self.scale(x)
        self._y[self._n : self._n + m] = y
        self._n += m
        self._maybe_rebuild()

    def drop_oldest(self, count: int) -> None:
        """Remove the ``count`` oldest entries."""
        self._head = min(self._n, self._head + int(count))
        self._maybe_rebuild()

    def _grow(self, size_needed: int) -> None:
        """Enlarge the arrays, slots unchanged (the trees stay valid)."""
        size = self._x.shape[0]
        while size < size_needed:
            size *= 2
        for name in ("_x", "_z", "_y"):
            old = getattr(self, name)
            new = np.empty((size,) + old.shape[1:])
            new[: self._n] = old[: self._n]
            setattr(self, name, new)

    def _maybe_rebuild(self) -> None:
        """Rebuild once the buffer or the dropped prefix passes 4 sqrt(n) (>= 64)."""
        limit = max(64, 4 * int(np.sqrt(len(self))))
        if self._n - self._tree_end > limit or self._head > min(limit, self._tree_end // 2):
            self.rebuild()

    def rebuild(self) -> None:
        """Compact the dropped slots away and put every entry in the trees."""
        if self._head > 0:
            alive = len(self)
            for name in ("_x", "_z", "_y"):
                arr = getattr(self, name)
                arr[:alive] = arr[self._head : self._n].copy()
            self._n, self._head = alive, 0
        self._tree_end = self._n
        z = self._z[: self._n]
        self._tree_sa = kernel.build_tree(z, kernel.LEAF_SA)
        self._tree_s = kernel.build_tree(np.ascontiguousarray(z[:, : self.n_state]), kernel.LEAF_S)

    # ------------------------------------------------------------ neighbours
    def _knn(self, zq: FloatArray, k: int, state_only: bool) -> IntArray:
        """Slots of the k nearest alive entries per query row, nearest first
        (d_s of Eq. 3.1 if ``state_only``, else d_sa of Eq. 3.2). Exact."""
        cols = self.n_state if state_only else self.dim
        tree = self._tree_s if state_only else self._tree_sa
        zq = np.ascontiguousarray(zq[:, :cols], dtype=np.float64)
        k = min(k, len(self))
        return kernel.knn_index(self._z, tree, self._tree_end, self._head, self._n, zq, k)

    def neighbours(self, zq: FloatArray, k: int | None = None) -> IntArray:
        """The k (default: self.k) nearest entries in d_sa (Eq. 3.2) of scaled
        queries (m, dim)."""
        return self._knn(zq, self.k if k is None else k, state_only=False)

    def state_neighbours(self, zs: FloatArray, k: int) -> IntArray:
        """The k nearest entries in d_s (Eq. 3.1) of scaled states (m, n_state)."""
        return self._knn(zs, k, state_only=True)

    def state_distances(self, zs: FloatArray) -> FloatArray:
        """d_s (Eq. 3.1) from each scaled state zs (m, n_state) to the nearest
        alive entry, in one compiled call; the dataset must not be empty."""
        zs = np.ascontiguousarray(zs, dtype=np.float64)
        return kernel.nearest_distances(
            self._z, self._tree_s, self._tree_end, self._head, self._n, zs
        )

    def states_within(self, zs: FloatArray, radius: float) -> IntArray:
        """Slots of the alive entries with d_s <= radius (Eq. 3.1) of one scaled
        state zs (n_state,): the state tree's in tree order, then the buffer's
        (:func:`learner.kernel.ball_index`)."""
        zs = np.ascontiguousarray(zs, dtype=np.float64)
        return kernel.ball_index(
            self._z, self._tree_s, self._tree_end, self._head, self._n, zs, float(radius)
        )

    def nearest_state_action(
        self, s: FloatArray, select_radius: float, low: FloatArray, high: FloatArray
    ) -> tuple[FloatArray, float]:
        """Of the alive entries within ``select_radius`` (d_s, Eq. 3.1) beyond the
        state distance d0 of the entry nearest the raw state s (n_state,) (d0 (1 +
        1e-12): exact ties), the one storing the most (ties: the oldest): its
        action clipped to [low, high] and its value, in one compiled call
        (:func:`learner.kernel.nearest_state_action`). The dataset must not be empty."""
        zs = s * self._sqrt_m[: self.n_state]
        a, value = kernel.nearest_state_action(
            self._x, self._z, self._y, self._tree_s, self._tree_end, self._head, self._n, zs,
            float(select_radius), low, high,
        )  # fmt: skip
        return a, float(value)

    def state_pool(self, zs: FloatArray, za_probe: FloatArray) -> tuple[float, IntArray]:
        """The neighbour pool of one scaled state zs (see :class:`StateQ`): its
        radius R, the largest k-th neighbour distance (d_sa) of the scaled probe
        actions za_probe (m, n_action) at zs, and the slots with d_s <= R."""
        zq = np.concatenate([np.broadcast_to(zs, (za_probe.shape[0], zs.size)), za_probe], axis=1)
        d = self._z[self.neighbours(zq)[:, -1]] - zq
        radius = float(np.sqrt(np.einsum("md,md->m", d, d).max())) * (1 + 1e-9)
        return radius, self.states_within(zs, radius)

    def state_q(self, zs: FloatArray, za_probe: FloatArray) -> StateQ:
        """Q(s0, .) at one scaled state zs for batches of actions, the pool sized
        by the scaled probe actions za_probe (m, n_action), see :class:`StateQ`."""
        return StateQ(self, zs, za_probe)

    # ------------------------------------------------------------ prediction
    def predict_detailed(self, zq: FloatArray, idx: IntArray | None = None) -> Prediction:
        """Fig. 3.6 for scaled queries zq (m, dim) and their k nearest slots
        ``idx`` (found here when None), by the compiled kernel
        (:func:`learner.kernel.predict_slots`; :meth:`predict_reference` is its
        numpy reference). The outcomes are counted in :attr:`outcomes`. The
        dataset must not be empty."""
        if len(self) == 0:
            raise ValueError("the dataset is empty: no action-value to predict")
        if idx is None:
            idx = self.neighbours(zq)
        value, source, d2 = kernel.predict_slots(
            self._z, self._y, idx, zq, self.k, self.h, self.visited_distance**2, self.spread_tol
        )
        self.outcomes += np.bincount(source, minlength=len(OUTCOMES))
        return Prediction(value, source, idx, np.exp(-d2 / self.h**2))

    def predict_values(self, zq: FloatArray) -> FloatArray:
        """The values of :meth:`predict_detailed` for scaled queries zq (m, dim),
        neighbour search and fit in one compiled call
        (:func:`learner.kernel.predict_index`); counted in :attr:`outcomes`."""
        if len(self) == 0:
            raise ValueError("the dataset is empty: no action-value to predict")
        return kernel.predict_index(
            self._z, self._y, self._tree_sa, self._tree_end, self._head, self._n, zq,
            *self.fit_params, self.outcomes,
        )  # fmt: skip

    def predict_pairs(self, s: FloatArray, a: FloatArray) -> FloatArray | None:
        """:meth:`predict_values` of raw states s (m, n_state) and actions a (m,
        dim - n_state), scaling included, in one compiled call
        (:func:`learner.kernel.predict_pairs`); None (nothing counted) if s or a
        holds a NaN or inf. The dataset must not be empty."""
        value = kernel.predict_pairs(
            s, a, self._sqrt_m, self._z, self._y, *self._tree_sa, self._tree_end, self._head,
            self._n, *self.fit_params, self.outcomes,
        )  # fmt: skip
        return value if value.size == s.shape[0] else None

    def predict_reference(self, zq: FloatArray, idx: IntArray | None = None) -> Prediction:
        """:meth:`predict_detailed` in numpy (:meth:`_fit`): the reference of
        the compiled kernel (not counted in :attr:`outcomes`)."""
        if len(self) == 0:
            raise ValueError("the dataset is empty: no action-value to predict")
        if idx is None:
            idx = self.neighbours(zq)
        diff = self._z[idx] - zq[:, None, :]  # (m, k, dim)
        d2 = np.einsum("mkd,mkd->mk", diff, diff)
        value, source = self._fit(diff, d2, self._y[idx])
        return Prediction(value, source, idx, np.exp(-d2 / self.h**2))

    def outcome_counts(self) -> dict[str, int]:
        """Fig. 3.6 outcomes of every prediction since the last
        :meth:`reset_outcomes` (or construction), by name (:data:`OUTCOMES`)."""
        return dict(zip(OUTCOMES, (int(c) for c in self.outcomes), strict=True))

    def reset_outcomes(self) -> None:
        """Zero the outcome counters of :meth:`outcome_counts`."""
        self.outcomes[:] = 0

    def _fit(
        self, diff: FloatArray, d2: FloatArray, b: FloatArray
    ) -> tuple[FloatArray, NDArray[np.int8]]:
        """The approximation of Fig. 3.6 from each query's neighbours, in any
        order: offsets diff = z_i - z_q (m, k', dim), squared distances d2
        (m, k') and labels b (m, k'). Returns (values, outcome codes).

        visited pair (nearest d_sa <= visited distance) -> its stored value;
        fewer than k entries -> nearest neighbour's value; else K = [z_i - z_q, 1]
        (the offsets divided by the neighbourhood radius, and the intercept
        column), less the columns dropped for their spread (see :class:`LWR`);
        a query outside the elliptic hull, x_p^T (K^T K)^-1 x_p > max_i h_ii
        (Eqs. 3.29-3.30, with x_p = (0, ..., 0, 1)), or K^T K or K^T W K
        singular -> the nearest neighbour's value; else
        y_p = x_p (K^T W K)^-1 K^T W b (Eq. 3.31).
        The regression weights are exp(-(d^2 - d_1^2)/h^2): the Gaussian of
        Eq. (3.32) divided by its largest value, which leaves Eq. (3.31)
        unchanged and keeps a small h from underflowing.
        """
        m, kk = d2.shape
        rows = np.arange(m)
        near = d2.argmin(axis=1)
        d2_min = d2[rows, near]
        value = b[rows, near]  # nearest neighbour's value: every fallback
        if kk < self.k:
            return value, np.where(d2_min <= self.visited_distance**2, VISITED, TOO_FEW).astype(
                np.int8
            )
        fit = np.flatnonzero(d2_min > self.visited_distance**2)
        if fit.size < m:  # visited pairs keep their stored value
            source = np.full(m, VISITED, dtype=np.int8)
            if fit.size:
                value[fit], source[fit] = self._regress(diff[fit], d2[fit], b[fit], value[fit])
            return value, source
        return self._regress(diff, d2, b, value)

    def _regress(
        self, diff: FloatArray, d2: FloatArray, b: FloatArray, nearest: FloatArray
    ) -> tuple[FloatArray, NDArray[np.int8]]:
        """Eqs. 3.29-3.31 on the kept columns (see :class:`LWR`) for queries
        that are no visited pair (see :meth:`_fit`); ``nearest`` holds the
        nearest neighbour's value, the fallback."""
        f, kk, dim = diff.shape
        p = dim + 1
        # one Cholesky for both systems, (p+1) x (p+1) each, G = Y^T Y + e e^T:
        #   Y = [K, 0]        -> [[K^T K, 0], [0, 1]]: lev_q = 1 / L_pp^2
        #   Y = W^1/2 [K, b]  -> [[K^T W K, K^T W b], [b^T W K, b^T W b + 1]]: last row
        #       y = L^-1 K^T W b, the intercept beta_p = y_p / L_pp (Eq. 3.31); the
        #       corner stays positive: b^T W b - y^T y is a weighted residual sum of squares
        y = np.empty((2 * f, kk, p + 1))
        kmat = y[:f, :, :p]
        # K: the offsets over the neighbourhood radius (> 0: no visited pair), and 1
        np.multiply(diff, 1.0 / np.sqrt(d2.max(axis=1))[:, None, None], out=y[:f, :, :dim])
        y[:f, :, dim:] = _ONE_ZERO
        sw = np.exp((d2.min(axis=1)[:, None] - d2) * (0.5 / self.h**2))  # sqrt of the weights
        np.multiply(kmat, sw[:, :, None], out=y[f:, :, :p])
        np.multiply(b, sw, out=y[f:, :, p])
        g = np.matmul(y.transpose(0, 2, 1), y)  # Eqs. 3.29-3.31
        # the columns dropped for their weighted spread: zero rows and columns
        order = [dim, *range(dim)]  # intercept first
        g1 = g[f:, :p, :p]
        # the weighted sum of squares of the offsets about their weighted mean, all columns
        total = (
            np.einsum("mjj->m", g1[:, :dim, :dim])
            - np.einsum("mj,mj->m", g1[:, :dim, dim], g1[:, :dim, dim]) / g1[:, dim, dim]
        )
        tol = self.spread_tol**2 * total + SPREAD_FLOOR**2 * g1[:, dim, dim]
        keep = kept_columns(g1[:, order][:, :, order], np.where(self.spread_tol > 0, tol, 0.0))
        mask = np.ones((f, p + 1))
        mask[:, :dim] = keep[:, 1:]
        mask = np.concatenate([mask, mask])
        g *= mask[:, :, None] * mask[:, None, :]
        step = p + 2  # flat stride of a (p+1) x (p+1) diagonal: views, no copies
        diag = g.reshape(2 * f, -1)[:, ::step]
        scale = diag[:, :p].max(axis=1)
        diag[:, :dim] += scale[:, None] * (1.0 - mask[:, :dim])  # a dropped column: 0 ... 0, s
        diag[:, :p] += (REG * scale)[:, None]
        diag[:, p] += 1.0
        chol, failed = _cholesky(g)
        pivots = chol.reshape(2 * f, -1)[:, : p * step : step]
        singular = pivots.min(axis=1) ** 2 <= RCOND * scale
        if failed is not None:
            singular |= failed
        bad = singular[:f] | singular[f:] | ~keep[:, 1:].any(axis=1)  # no slope left
        lev_q = 1.0 / np.where(bad, 1.0, pivots[:f, -1]) ** 2  # x_p^T (K^T K)^-1 x_p
        beta = chol[f:, p, p - 1] / np.where(bad, 1.0, pivots[f:, -1])  # y_p
        # mean h_ii = (kept columns + 1) / k <= max_i h_ii <= 1: inside below, outside above
        outside = lev_q > 1 + HULL_SLACK
        inside = lev_q <= mask[:f, :p].sum(axis=1) / kk
        check = np.flatnonzero(~inside & ~outside & ~bad)
        if check.size:
            km = kmat[check] * mask[check, None, :p]
            inv0 = np.linalg.inv(g[check, :p, :p])  # (K^T K)^-1 on the kept columns
            h_ii = np.einsum("mki,mki->mk", np.matmul(km, inv0), km)  # hat matrix diagonal
            outside[check] = lev_q[check] > h_ii.max(axis=1) * (1 + HULL_SLACK)
        code = np.where(bad, SINGULAR, np.where(outside, OUTSIDE_HULL, REGRESSION)).astype(np.int8)
        return np.where(code == REGRESSION, beta, nearest), code


def kept_columns(g: FloatArray, tol: FloatArray) -> NDArray[np.bool_]:
    """Which columns of symmetric positive semi-definite (m, p, p) matrices to
    keep, column 0 always: column j is dropped when its pivot^2 in the
    Cholesky factorisation of the kept columns before it is at most tol (m,)
    (the residual sum of squares of column j after them); tol <= 0 keeps all."""
    m, p, _ = g.shape
    keep = np.ones((m, p), dtype=bool)
    if not np.any(tol > 0):
        return keep
    low = np.zeros_like(g)
    for j in range(p):
        lj = low[:, j, :j]
        d = g[:, j, j] - np.einsum("mt,mt->m", lj, lj)
        if j:
            keep[:, j] = (d > tol) | (tol <= 0)
        piv = np.sqrt(np.where(keep[:, j] & (d > 0), d, 1.0))
        if j + 1 < p:
            col = g[:, j + 1 :, j] - np.einsum("mit,mt->mi", low[:, j + 1 :, :j], lj)
            col /= piv[:, None]
            low[:, j + 1 :, j] = np.where(keep[:, j, None], col, 0.0)
        low[:, j, j] = np.where(keep[:, j], piv, 0.0)
    return keep


class StateQ:
    """Q(s0, a) of one state s0 at many actions a: the action selection's
    evaluator in numpy (the reference of :func:`learner.kernel.select`), equal
    to :meth:`LWR.predict_reference` on (s0, a) but searching
    neighbours in a pool of the entries near s0 in d_s (Eq. 3.1).

    The pool radius R is the largest k-th neighbour distance (d_sa, Eq. 3.2)
    of some probe actions (the action box's lattice: its corners are the
    farthest from the data), found by the dataset's own index; the pool is
    every entry with d_s <= R. Any entry outside has d_s > R, hence d_sa > R,
    so a pool answer whose k-th distance is at most R is the exact k-NN of the
    whole dataset; the others go to the dataset's index. R is set by the data
    near s0, not by a count of entries. In the pool,
    d_sa^2 = d_s^2 + |za - za_i|^2 is the Euclidean distance of the lifted
    point (za, 0) to (za_i, d_s,i), so one small KD-tree over the lifted pool
    answers the k-NN searches. Valid while the dataset does not change.
    """

    def __init__(self, lwr: LWR, zs: FloatArray, za_probe: FloatArray) -> None:
        if len(lwr) == 0:
            raise ValueError("the dataset is empty: no action-value to predict")
        self._lwr = lwr
        self.z_state = np.array(zs, dtype=np.float64)
        self.fallbacks = 0  # queries the pool could not vouch for (full index)
        self.evaluations = 0  # batched fitted evaluations (calls without a floor)
        self._k = min(lwr.k, len(lwr))
        self.radius, idx = lwr.state_pool(self.z_state, za_probe)
        z = lwr.scaled_at(idx)
        self.idx = idx  # the pool's slots
        self._dz = z  # z_i - (z_s, 0): offsets in the state part, actions in the rest
        self._dz[:, : lwr.n_state] -= self.z_state
        self._d2_s = d2_s = np.einsum(
            "pd,pd->p", self._dz[:, : lwr.n_state], self._dz[:, : lwr.n_state]
        )
        self._b = lwr.value_at(idx)
        self._tree: cKDTree | None = None
        if idx.size >= self._k:
            lifted = np.column_stack([z[:, lwr.n_state :], np.sqrt(d2_s)])
            self._tree = cKDTree(lifted, balanced_tree=False, compact_nodes=False)

    def nearest_states(self, count: int) -> IntArray:
        """Slots of the ``count`` entries nearest s0 in d_s (Eq. 3.1), nearest
        first: from the pool when it holds that many (then it holds the
        nearest ones), else from the dataset's index."""
        if count > self.idx.size:
            return self._lwr.state_neighbours(self.z_state[None, :], count)[0]
        part = np.argpartition(self._d2_s, count - 1)[:count] if count < self.idx.size else None
        part = np.arange(self.idx.size) if part is None else part
        return self.idx[part[np.argsort(self._d2_s[part], kind="stable")]]

    def entries_above(self, value: float, limit: int) -> IntArray:
        """Slots of the (at most ``limit`` highest) pool entries whose stored
        value exceeds ``value``: the only nearest-neighbour plateaus (Fig. 3.6
        fallbacks) on the slice that could beat an action of that value."""
        above = np.flatnonzero(self._b > value)
        if above.size > limit:
            above = above[np.argsort(self._b[above], kind="stable")[-limit:]]
        return self.idx[above]

    def _pairs(self, za: FloatArray) -> FloatArray:
        """Scaled queries (s0, a) of scaled actions za (m, n_action)."""
        zs = np.broadcast_to(self.z_state, (za.shape[0], self.z_state.size))
        return np.concatenate([zs, za], axis=1)

    def _full(self, za: FloatArray) -> FloatArray:
        """Q(s0, a) by the dataset's index (:meth:`LWR.predict_reference`)."""
        pred = self._lwr.predict_reference(self._pairs(za))
        self._lwr.outcomes += np.bincount(pred.source, minlength=len(OUTCOMES))
        return pred.value

    def __call__(
        self, za: FloatArray, floor: float | None = None, budget: int | None = None
    ) -> FloatArray:
        """Q(s0, a) for scaled actions za (m, n_action).

        With a ``floor``, only the actions whose nearest entry stores more
        than the floor are evaluated (at most ``budget`` of them: those whose
        nearest entries store the most, ties in order), the others get -inf:
        the plateau probes of action selection look for Fig. 3.6 fallbacks
        above the floor.
        """
        m = za.shape[0]
        if floor is not None:
            near_value = self.nearest_values(za)
            todo = plateau_candidates(near_value, floor, budget)
            value = np.full(m, -np.inf)
            if todo.size:
                value[todo] = self(za[todo])
            return value
        self.evaluations += 1
        if self._tree is None:
            self.fallbacks += m
            return self._full(za)
        lwr, k = self._lwr, self._k
        lifted = np.concatenate([za, np.zeros((m, 1))], axis=1)
        loc = np.asarray(self._tree.query(lifted, k)[1], dtype=np.intp).reshape(-1, k)
        diff = self._dz[loc]
        diff[:, :, lwr.n_state :] -= za[:, None, :]
        d2 = np.einsum("mkd,mkd->mk", diff, diff)
        value, source = lwr._fit(diff, d2, self._b[loc])
        far = d2.max(axis=1) > self.radius**2 * (1 - 1e-9)
        lwr.outcomes += np.bincount(source[~far], minlength=len(OUTCOMES))
        far = np.flatnonzero(far)
        if far.size:  # an entry outside the pool may be nearer: ask the full index
            value[far] = self._full(za[far])
            self.fallbacks += far.size
        return value

    def nearest_values(self, za: FloatArray) -> FloatArray:
        """Stored value of the nearest entry (d_sa) of each (s0, a), scaled
        actions za (m, n_action)."""
        if self._tree is not None:
            lifted = np.concatenate([za, np.zeros((za.shape[0], 1))], axis=1)
            d1, near = self._tree.query(lifted, 1)
            value = self._b[np.asarray(near, dtype=np.intp).reshape(-1)]
            far = np.flatnonzero(np.reshape(d1, -1) > self.radius)
        else:
            value, far = np.empty(za.shape[0]), np.arange(za.shape[0])
        if far.size:  # beyond R an entry outside the pool may be nearer
            lwr = self._lwr
            value[far] = lwr._y[lwr.neighbours(self._pairs(za[far]), 1)[:, 0]]
        return value


def plateau_candidates(near_value: FloatArray, floor: float, budget: int | None) -> IntArray:
    """Positions, ascending, of the actions whose nearest entries store more
    than ``floor`` (``near_value``), at most ``budget`` of them (the highest
    first, ties in order): the probes worth evaluating for a plateau above
    ``floor``, or with ``floor`` -inf the lattice points worth a Q evaluation as
    seeds (where no neighbour action is near, Q is the nearest entry's stored
    value, a plateau of Fig. 3.6; elsewhere it is close to it)."""
    todo = np.flatnonzero(near_value > floor)
    if budget is not None and todo.size > budget:
        todo = np.sort(todo[np.argsort(-near_value[todo], kind="stable")[:budget]])
    return todo
