"""Continuous state-action Q-learning with the LWR approximator (Sec. 3.1-3.4).

:class:`LWRQ` ties together the dataset and approximator of Sec. 3.3
(:mod:`learner.lwr`), the action selection of Sec. 3.2
(:mod:`learner.selection`) and the action-value update of Sec. 3.4
(Eqs. 3.33-3.34), with online sparsification by a distance threshold and a
capacity limit (Sec. 3.1).

Capacity policy: when the dataset is full, each new entry replaces the
*oldest* entry (first in, first out). Old entries carry values learned from the
earliest, least informed updates, and a FIFO drop keeps every add O(1).

Empty dataset: the public :meth:`LWRQ.predict` and :meth:`LWRQ.best_action`
raise ValueError (there is no value to give). Inside :meth:`LWRQ.update` the
Fig. 3.6 convention holds: Q = 0 on an empty dataset, so the first update
learns from the immediate reward alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from learner import kernel, persistence
from learner.lwr import (
    LWR,
    OUTCOMES,
    FloatArray,
    Prediction,
    StateQ,
    as_rows,
    check_array,
    plateau_candidates,
)
from learner.lwrq_params import LWRQParams
from learner.selection import (
    compass_search,
    lattice,
    nelder_mead,
    quadratic_1d,
    quadratic_2d,
    ring_offsets,
)

SELECTORS = ("nelder-mead", "quadratic")
#: lattice points that seed the direct search: those whose nearest entries store the most
LATTICE_KEEP = 16
#: Nelder-Mead iterations of the direct search
NM_ITER = 4
#: most entries whose rings of actions are probed after the Nelder-Mead search
PROBES = 32
#: radii of the probe rings about an entry's action, x (high - low)
PROBE_RADII = (0.03, 0.08)
#: most probe actions evaluated (those whose nearest entries store the most)
PROBE_BUDGET = 64
#: first step of the compass search that ends a selection, x (high - low)
COMPASS_STEP = 0.05
#: rounds of that compass search (a round that finds nothing better halves the step)
COMPASS_ROUNDS = 4


class LWRQ:
    """Q-learning over continuous states and actions (Sec. 3.1-3.4).

    Parameters
    ----------
    state_dim, action_dim:
        sizes of s and a (airship longitudinal unit: 6 and 2, Ch. 6.1).
    state_weights, action_weights:
        the diagonal of M_sa (Eq. 3.2; its state part is M_s of Eq. 3.1),
        positive, in 1 / (state or action unit)^2 — Sec. 3.1 uses
        1 / (anticipated max)^2, making every scaled feature O(1).
    h:
        Gaussian kernel bandwidth in scaled distance units (Eq. 3.32).
    k:
        neighbours per local regression (Sec. 3.3.2: 20).
    k_select:
        neighbours whose actions seed action selection (Sec. 3.2.2: 10).
    alpha, gamma:
        learning and discount rates of Eqs. (3.33)-(3.34).
    action_low, action_high:
        actuator limits, in action units (scalar or one per action).
    sparsify_distance:
        d_sa below which a pair counts as visited (Fig. 3.6): its stored entry
        is updated instead of adding a new one (Sec. 3.1).
    capacity:
        maximum number of entries (oldest dropped first, see module doc).
    selector:
        "nelder-mead" (any action_dim, Sec. 3.2.2) or "quadratic"
        (action_dim 1 or 2, Sec. 3.2.1).

    The arguments are validated by :class:`learner.lwrq_params.LWRQParams`.
    """

    #: the selector names this class implements
    selectors: tuple[str, ...] = SELECTORS

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        *,
        state_weights: Any,
        action_weights: Any,
        h: float,
        k: int = 20,
        k_select: int = 10,
        alpha: float,
        gamma: float,
        action_low: Any,
        action_high: Any,
        sparsify_distance: float,
        capacity: int,
        selector: str = "nelder-mead",
    ) -> None:
        p = LWRQParams(
            state_dim=state_dim,
            action_dim=action_dim,
            state_weights=state_weights,
            action_weights=action_weights,
            h=h,
            k=k,
            k_select=k_select,
            alpha=alpha,
            gamma=gamma,
            action_low=action_low,
            action_high=action_high,
            sparsify_distance=sparsify_distance,
            capacity=capacity,
            selector=selector,
        )
        if p.selector not in self.selectors:
            raise ValueError(f"selector must be one of {self.selectors}, got {selector!r}")
        if p.selector == "quadratic" and p.action_dim > 2:
            raise ValueError("the quadratic selector handles 1 or 2 actions (Sec. 3.2.1)")
        self.state_dim, self.action_dim = p.state_dim, p.action_dim
        sw, aw = np.array(p.state_weights), np.array(p.action_weights)
        self.alpha, self.gamma = p.alpha, p.gamma
        self.action_low, self.action_high = np.array(p.action_low), np.array(p.action_high)
        self.k_select, self.capacity, self.selector = p.k_select, p.capacity, p.selector
        self._lattice = lattice(self.action_low, self.action_high)  # Nelder-Mead seeds
        # pool probes: the box corners on the lattice (farthest from the data), else all of it
        corner = np.all(
            (self._lattice == self.action_low) | (self._lattice == self.action_high), axis=1
        )
        self._probes = self._lattice[corner] if corner.any() else self._lattice
        self._ring = ring_offsets(self.action_low, self.action_high, PROBE_RADII)
        self._compass = ring_offsets(self.action_low, self.action_high, (COMPASS_STEP,))[1:]
        self._sparsify_distance = p.sparsify_distance
        self.lwr = LWR(
            np.concatenate([sw, aw]), self.state_dim, h=h, k=k, visited_distance=sparsify_distance
        )
        self._scale_a = np.sqrt(aw)  # raw -> scaled actions (Eq. 3.2)
        self._za_probe = self._probes * self._scale_a

    # -------------------------------------------------------------- params
    @property
    def h(self) -> float:
        return self.lwr.h

    @property
    def k(self) -> int:
        return self.lwr.k

    @property
    def sparsify_distance(self) -> float:
        """d_sa within which an added pair updates the stored one; Q's visited test
        (Fig. 3.6) uses the LWR's own ``visited_distance``, equal to it unless a
        subclass sets it apart."""
        return self._sparsify_distance

    @property
    def state_weights(self) -> FloatArray:
        return self.lwr.feature_weights[: self.state_dim].copy()

    @property
    def action_weights(self) -> FloatArray:
        return self.lwr.feature_weights[self.state_dim :].copy()

    def params(self) -> dict[str, Any]:
        """Every constructor argument, JSON-ready (the learner file header)."""
        return {
            "state_dim": self.state_dim,
            "action_dim": self.action_dim,
            "state_weights": self.state_weights.tolist(),
            "action_weights": self.action_weights.tolist(),
            "h": self.h,
            "k": self.k,
            "k_select": self.k_select,
            "alpha": self.alpha,
            "gamma": self.gamma,
            "action_low": self.action_low.tolist(),
            "action_high": self.action_high.tolist(),
            "sparsify_distance": self.sparsify_distance,
            "capacity": self.capacity,
            "selector": self.selector,
        }

    def __len__(self) -> int:
        return len(self.lwr)

    @property
    def states(self) -> FloatArray:
        """Stored states (len, state_dim), oldest first."""
        return self.lwr.features[:, : self.state_dim]

    @property
    def actions(self) -> FloatArray:
        """Stored actions (len, action_dim), oldest first."""
        return self.lwr.features[:, self.state_dim :]

    @property
    def values(self) -> FloatArray:
        """Stored action-values (len,), oldest first."""
        return self.lwr.labels

    # ---------------------------------------------------------------- data
    def _pairs(self, states: Any, actions: Any) -> FloatArray:
        s = check_array("states", states, self.state_dim)
        a = check_array("actions", actions, self.action_dim)
        if s.shape[0] != a.shape[0]:
            raise ValueError(f"{s.shape[0]} states but {a.shape[0]} actions")
        return np.concatenate([s, a], axis=1)

    def add(self, states: Any, actions: Any, values: Any) -> None:
        """Add labelled entries (states (m, S), actions (m, A), values (m,)).

        In order, each entry closer than ``sparsify_distance`` (d_sa) to a
        stored one (Sec. 3.1) overwrites that entry's value; any other is
        appended, dropping the oldest entry when the dataset is full.
        """
        x = self._pairs(states, actions)
        y = np.asarray(values, dtype=np.float64).reshape(-1)
        if y.shape[0] != x.shape[0]:
            raise ValueError(f"{x.shape[0]} state-action pairs but {y.shape[0]} values")
        if not np.all(np.isfinite(y)):
            raise ValueError("values contain NaN or inf")
        self._add(x, y)

    def _add(self, x: FloatArray, y: FloatArray) -> None:
        z = self.lwr.scale(x)
        r2 = self.sparsify_distance**2
        fast = len(self.lwr) + x.shape[0] <= self.capacity
        if fast and len(self.lwr) > 0:  # no entry visits a stored one
            d = self.lwr.scaled_at(self.lwr.neighbours(z, 1)[:, 0]) - z
            fast = bool(np.all(np.einsum("md,md->m", d, d) > r2))
        if fast and x.shape[0] > 1:  # nor an earlier entry of the same batch
            tree = cKDTree(z)
            d1, _ = tree.query(z, [2])
            fast = bool(np.all(d1[:, 0] ** 2 > r2))
        if fast:  # nothing visited and room for all: one append
            self.lwr.append(x, y)
            return
        for xi, yi, zi in zip(x, y, z, strict=True):
            self._add_one(xi, float(yi), zi)

    def _add_one(self, x: FloatArray, y: float, z: FloatArray) -> None:
        if len(self.lwr) > 0:
            slot = self.lwr.neighbours(z[None, :], 1)[0, :1]
            d = self.lwr.scaled_at(slot)[0] - z
            if d @ d <= self.sparsify_distance**2:
                self.lwr.set_values(slot, np.array([y]))
                return
        if len(self.lwr) >= self.capacity:
            self.lwr.drop_oldest(len(self.lwr) - self.capacity + 1)
        self.lwr.append(x[None, :], np.array([y]))

    # ---------------------------------------------------------- prediction
    def predict(self, states: Any, actions: Any) -> FloatArray:
        """Q(s, a) for each row (Sec. 3.3.2, Fig. 3.6); raises on an empty dataset."""
        s = as_rows("states", states, self.state_dim)
        a = as_rows("actions", actions, self.action_dim)
        if s.shape[0] != a.shape[0]:
            raise ValueError(f"{s.shape[0]} states but {a.shape[0]} actions")
        if len(self.lwr) == 0:
            self._pairs(states, actions)  # a NaN or inf is named first
            raise ValueError("the dataset is empty: no action-value to predict")
        value = self.lwr.predict_pairs(s, a)
        if value is None:
            bad = "actions" if np.isfinite(s).all() else "states"
            raise ValueError(f"{bad} contains NaN or inf")
        return value

    def explain(self, states: Any, actions: Any) -> Prediction:
        """The Fig. 3.6 outcome per row (value, which branch, neighbours, weights)."""
        x = self._pairs(states, actions)
        if len(self.lwr) == 0:
            raise ValueError("the dataset is empty: no action-value to predict")
        return self.lwr.predict_detailed(self.lwr.scale(x))

    def outcome_counts(self) -> dict[str, int]:
        """Fig. 3.6 outcomes of every Q evaluation (predictions, explanations,
        updates and action selections) since the last :meth:`reset_outcomes`,
        by name (:data:`learner.lwr.OUTCOMES`)."""
        return self.lwr.outcome_counts()

    def reset_outcomes(self) -> None:
        """Zero the counters of :meth:`outcome_counts`."""
        self.lwr.reset_outcomes()

    def q_of_state(self, state: Any) -> Any:
        """Q(s0, .) for one state as a batched callable actions (m, A) -> (m,):
        neighbours are searched among the entries near s0 (exact, see
        :class:`learner.lwr.StateQ`, also for its optional ``floor``)."""
        return self._q_of_state(check_array("state", state, self.state_dim)[0])[0]

    def _q_of_state(self, s: FloatArray) -> tuple[Any, StateQ]:
        zs = self.lwr.scale(np.concatenate([s, np.zeros(self.action_dim)]))[: self.state_dim]
        scale_a = np.sqrt(self.action_weights)
        q_s = self.lwr.state_q(zs, self._probes * scale_a)

        def q_of(
            actions: FloatArray, floor: float | None = None, budget: int | None = None
        ) -> FloatArray:
            return q_s(actions * scale_a, floor, budget)

        return q_of, q_s

    def best_action(self, state: Any) -> tuple[NDArray[np.float64], float]:
        """max_a Q(s, a) and its argmax within the actuator limits (Sec. 3.2).

        Fewer than k_select entries: the nearest state's action (Fig. 3.5).
        "quadratic": Sec. 3.2.1 from the k_select nearest states' actions.
        "nelder-mead": the bounded search of :func:`learner.selection.nelder_mead`
        (``NM_ITER`` iterations) seeded with those actions (Eq. 3.20) and the
        ``LATTICE_KEEP`` points of a lattice of the action box whose nearest
        entries store the most (:func:`learner.lwr.plateau_candidates`); then
        probes among the stored values above the result: for the ``PROBES``
        entries near s storing the most above it, rings of actions about theirs
        (:func:`learner.selection.ring_offsets`), evaluated only where the
        nearest entry stores more than the result (at most ``PROBE_BUDGET`` of
        them, highest first): restarts where Q is likely high, and the
        nearest-neighbour plateaus of Fig. 3.6 that a simplex cannot see (a
        plateau sits next to its entry's action, not always on it); last, a
        compass search (:func:`learner.selection.compass_search`,
        ``COMPASS_ROUNDS`` rounds from ``COMPASS_STEP``) polishes the result.
        Raises ValueError on an empty dataset.
        """
        s = check_array("state", state, self.state_dim)[0]
        if len(self.lwr) == 0:
            raise ValueError("the dataset is empty: no best action")
        if self.selector == "nelder-mead" and len(self.lwr) >= self.k_select:
            a, value, done, counts = self.compiled_selection(s)
            if done:
                self.lwr.outcomes += counts
                return a, value
        return self.best_action_reference(s)

    def compiled_selection(
        self, s: FloatArray, seeds_only: bool = False
    ) -> tuple[FloatArray, float, bool, NDArray[np.int64]]:
        """The "nelder-mead" selection of :meth:`best_action` in one kernel call
        (:func:`learner.kernel.select_state`) at the state s (state_dim,), with at
        least k_select entries: (action, value, whether the neighbour pool vouched
        for it (not with fewer entries), the Fig. 3.6 outcome counts of its Q
        evaluations). ``seeds_only``: no Nelder-Mead iteration, probe or compass
        round, the best of the seeds and of the first simplex about the best seed
        (the bench's fixed cost)."""
        nm_iter, probes, rounds = (0, 0, 0) if seeds_only else (NM_ITER, PROBES, COMPASS_ROUNDS)
        lwr = self.lwr
        counts = np.zeros(len(OUTCOMES), dtype=np.int64)
        search = (self._lattice, LATTICE_KEEP, self._ring, self.k_select, nm_iter, probes,
                  PROBE_BUDGET, self._compass, rounds)  # fmt: skip
        a, value, status = kernel.select_state(
            lwr._x, lwr._z, lwr._y, lwr._tree_sa, lwr._tree_s, lwr._tree_end, lwr._head,
            lwr._n, s * lwr._sqrt_m[: self.state_dim], self._za_probe, self._scale_a,
            self.action_low, self.action_high, lwr.fit_params, search, counts,
        )  # fmt: skip
        return a, float(value), status == kernel.DONE, counts

    def best_action_reference(self, state: Any) -> tuple[NDArray[np.float64], float]:
        """:meth:`best_action` in numpy (:class:`learner.lwr.StateQ` and
        :mod:`learner.selection`): the reference of the compiled selection
        (:func:`learner.kernel.select`), and its path when the neighbour pool
        cannot vouch for an answer."""
        s = check_array("state", state, self.state_dim)[0]
        if len(self.lwr) == 0:
            raise ValueError("the dataset is empty: no best action")
        q_of, q_s = self._q_of_state(s)
        return self._select(q_of, q_s)

    def _select(self, q_of: Any, q_s: StateQ) -> tuple[NDArray[np.float64], float]:
        """The selection of :meth:`best_action` with Q(s, .) evaluated by
        ``q_of(actions, floor=None, budget=None)`` (see :class:`learner.lwr.StateQ`; the
        benchmarks pass the dissertation's sort-based evaluation)."""
        slots = q_s.nearest_states(min(self.k_select, len(self)))
        low, high = self.action_low, self.action_high
        starts = np.clip(self.lwr.features_at(slots)[:, self.state_dim :], low, high)
        if len(self.lwr) < self.k_select:
            return starts[0].copy(), float(q_of(starts[:1])[0])
        if self.selector == "quadratic":
            pick = quadratic_1d if self.action_dim == 1 else quadratic_2d
            return pick(q_of, starts, low, high)
        near_value = q_s.nearest_values(self._lattice * self._scale_a)
        kept = plateau_candidates(near_value, -np.inf, LATTICE_KEEP)
        seeds = np.concatenate([starts, self._lattice[kept]])
        a, value = nelder_mead(q_of, seeds, low, high, max_iter=NM_ITER)
        above = q_s.entries_above(value, PROBES)
        if above.size:
            centres = self.lwr.features_at(above)[:, self.state_dim :]
            cand = np.clip(centres[:, None, :] + self._ring, low, high).reshape(-1, self.action_dim)
            q = q_of(cand, value, PROBE_BUDGET)
            if q.max() > value:
                a, value = cand[int(np.argmax(q))].copy(), float(q.max())
        return compass_search(q_of, a, value, low, high, self._compass, COMPASS_ROUNDS)

    def greedy_action(self, state: Any) -> NDArray[np.float64]:
        """The best action (for the stage runners)."""
        return self.best_action(state)[0]

    def random_action(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """A uniformly random action within the limits (ε-greedy exploration)."""
        return rng.uniform(self.action_low, self.action_high)

    # -------------------------------------------------------------- update
    def update(self, s: Any, a: Any, r: float, s_next: Any) -> float:
        """One continuous Q-learning step (Sec. 3.4, Fig. 3.7); returns the new Q.

        Q(s,a) <- Q(s,a) + alpha [r + gamma max_a' Q(s',a') - Q(s,a)] (Eq. 3.33),
        stored at the visited entry (the nearest, if within ``sparsify_distance``;
        Q(s,a) is then its stored value) or as a new entry; then each neighbour used
        in predicting Q(s,a) moves towards it, b_i <- b_i + alpha w_i (Q - b_i)
        (Eq. 3.34, w_i of Eq. 3.32). On an empty dataset Q = 0 (Fig. 3.6).
        """
        x = self._pairs(s, a)
        s_next_arr = check_array("s_next", s_next, self.state_dim)
        if x.shape[0] != 1 or s_next_arr.shape[0] != 1:
            raise ValueError("update takes one transition (s, a, r, s_next)")
        if not np.isfinite(r):
            raise ValueError(f"reward must be finite, got {r}")
        z = self.lwr.scale(x)
        pred = self.lwr.predict_detailed(z) if len(self.lwr) else None
        q_sa = 0.0 if pred is None else float(pred.value[0])
        visited = False  # the pair's own entry: the nearest, within the sparsify distance
        if pred is not None:
            d = self.lwr.scaled_at(pred.idx[0, :1])[0] - z[0]
            visited = bool(d @ d <= self.sparsify_distance**2)
            if visited:
                q_sa = float(self.lwr.value_at(pred.idx[0, :1])[0])
        q_next = self.best_action(s_next_arr)[1] if len(self.lwr) else 0.0
        q_new = q_sa + self.alpha * (float(r) + self.gamma * q_next - q_sa)
        if pred is None:
            self._add_one(x[0], q_new, z[0])
            return q_new
        idx, w = pred.idx[0], pred.w[0]
        others = idx[1:] if visited else idx
        b = self.lwr.value_at(others)
        self.lwr.set_values(others, b + self.alpha * w[1 if visited else 0 :] * (q_new - b))
        if visited:
            self.lwr.set_values(idx[:1], np.array([q_new]))
        else:
            if len(self.lwr) >= self.capacity:
                self.lwr.drop_oldest(len(self.lwr) - self.capacity + 1)
            self.lwr.append(x, np.array([q_new]))
        return q_new

    # --------------------------------------------------------- persistence
    def save(self, path: str | Path) -> None:
        """Write the learner to one file (parameters + dataset), see :mod:`learner.persistence`."""
        persistence.write(
            path,
            "lwrq",
            self.params(),
            {"features": self.lwr.features, "labels": self.lwr.labels},
        )

    @classmethod
    def load(cls, path: str | Path) -> LWRQ:
        """Read a learner written by :meth:`save`; ValueError if the file is not one."""
        params, arrays = persistence.read(path, "lwrq", ("features", "labels"))
        try:
            learner = cls(**params)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: bad learner parameters: {exc}") from exc
        dim = learner.state_dim + learner.action_dim
        feats, labels = arrays["features"], arrays["labels"]
        if feats.ndim != 2 or feats.shape[1] != dim or labels.shape != (feats.shape[0],):
            raise ValueError(
                f"{path}: dataset shapes {feats.shape}, {labels.shape} do not fit {dim} features"
            )
        if not (np.all(np.isfinite(feats)) and np.all(np.isfinite(labels))):
            raise ValueError(f"{path}: dataset contains NaN or inf")
        if feats.shape[0] > learner.capacity:
            raise ValueError(f"{path}: {feats.shape[0]} entries exceed capacity {learner.capacity}")
        learner.lwr.append(feats, labels)
        return learner
