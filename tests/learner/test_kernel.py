"""The compiled kernels (learner/kernel.py) against their numpy references:
the fit of Fig. 3.6 (``LWR._fit``), the neighbour index (the dissertation's
sort), and the action selection (``LWRQ.best_action_reference``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learner import LWRQ, kernel
from learner.lwr import (
    LWR,
    OUTSIDE_HULL,
    REGRESSION,
    SINGULAR,
    neighbours_by_sort,
    plateau_candidates,
    sq_dist,
)

#: values of the two implementations agree to this (rounding, different order of sums)
TOL = 1e-9


def neighbour_sets(seed: int, m: int, dim: int, kind: str) -> tuple[np.ndarray, ...]:
    """m random neighbour sets of 20 (offsets, squared distances, labels), with
    the degeneracy ``kind``: none, a constant column, a duplicated column, a
    column of tiny spread near the tolerance, or offsets on a line."""
    rng = np.random.default_rng(seed)
    diff = rng.normal(0, 0.3, (m, 20, dim))
    if kind == "constant":
        diff[:, :, 1] = rng.normal(0, 0.3, (m, 1))
    elif kind == "duplicated":
        diff[:, :, -1] = diff[:, :, 0]
    elif kind == "tiny":
        diff[:, :, 2] = rng.normal(0, 1, (m, 1)) * 0.1 + rng.normal(0, 0.02, (m, 20))
    elif kind == "line":
        diff = rng.normal(0, 0.3, (m, 20, 1)) * rng.normal(0, 1, (m, 1, dim))
        diff += rng.normal(0, 1e-3, diff.shape)
    diff += rng.normal(0, 0.2, (m, 1, dim))  # the query off the sets' centres: some outside
    d2 = np.einsum("mkd,mkd->mk", diff, diff)
    b = np.sin(3 * diff[:, :, 0]) + diff.sum(axis=2) + rng.normal(0, 0.1, (m, 20))
    return diff, d2, b


@pytest.mark.parametrize("kind", ["none", "constant", "duplicated", "tiny", "line"])
@pytest.mark.parametrize("spread_tol", [0.0, 0.2])
def test_compiled_fit_equals_the_numpy_reference(kind: str, spread_tol: float) -> None:
    diff, d2, b = neighbour_sets(1, 400, 5, kind)
    lwr = LWR(np.ones(5), 3, h=0.4, k=20, visited_distance=0.05, spread_tol=spread_tol)
    ref_v, ref_c = lwr._fit(diff, d2, b)
    got_v, got_c = kernel.fit_rows(diff, d2, b, 20, 0.4, 0.05**2, spread_tol)
    np.testing.assert_array_equal(got_c, ref_c)
    np.testing.assert_allclose(got_v, ref_v, rtol=0, atol=TOL)
    # every branch of Fig. 3.6 that the sets can reach is exercised
    if kind in ("constant", "duplicated") and spread_tol == 0:
        assert SINGULAR in ref_c  # the dissertation's fit cannot regress on these
    elif kind == "line" and spread_tol == 0:
        assert np.all(ref_c == OUTSIDE_HULL)  # every query lies off the line
    else:
        assert REGRESSION in ref_c
    if kind in ("none", "tiny"):
        assert OUTSIDE_HULL in ref_c


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(25, 400), h=st.floats(0.2, 2.0))
def test_compiled_predict_equals_the_reference_on_random_data(seed: int, n: int, h: float) -> None:
    """Bandwidths from a tenth of the data's extent up (a tinier h leaves one
    entry with weight, see test_lwr's tiny-bandwidth case)."""
    rng = np.random.default_rng(seed)
    lwr = LWR(np.array([1.0, 4.0, 0.25, 2.0]), 2, h=h, k=12, visited_distance=1e-3)
    x = rng.uniform(-1, 1, (n, 4))
    x[: n // 3, 3] = 0.5  # a third of the entries share an action: degenerate neighbours
    lwr.append(x, np.cos(x).sum(axis=1))
    xq = rng.uniform(-1.3, 1.3, (30, 4))
    zq = lwr.scale(xq)
    got, ref = lwr.predict_detailed(zq), lwr.predict_reference(zq)
    np.testing.assert_array_equal(got.idx, ref.idx)
    np.testing.assert_array_equal(got.source, ref.source)
    np.testing.assert_allclose(got.value, ref.value, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(got.w, ref.w, rtol=1e-12, atol=0)
    # the one-call path (search and fit compiled together) gives the same values and counts
    lwr.reset_outcomes()
    values = lwr.predict_values(zq)
    np.testing.assert_allclose(values, ref.value, rtol=TOL, atol=TOL)
    np.testing.assert_array_equal(lwr.outcomes, np.bincount(ref.source, minlength=5))
    # from raw states and actions (the scaling in the kernel too): the same values, counted
    lwr.reset_outcomes()
    pairs = lwr.predict_pairs(xq[:, :2], xq[:, 2:])
    assert pairs is not None
    np.testing.assert_array_equal(pairs, values)
    np.testing.assert_array_equal(lwr.outcomes, np.bincount(ref.source, minlength=5))


@pytest.mark.parametrize("bad", ["states", "actions"])
def test_predict_pairs_rejects_a_nan_and_counts_nothing(bad: str) -> None:
    rng = np.random.default_rng(5)
    lwr = LWR(np.ones(4), 2, h=0.5, k=8, visited_distance=0.0)
    lwr.append(rng.uniform(-1, 1, (100, 4)), rng.normal(size=100))
    s, a = rng.uniform(-1, 1, (3, 2)), rng.uniform(-1, 1, (3, 2))
    (s if bad == "states" else a)[2, 1] = np.inf
    assert lwr.predict_pairs(s, a) is None
    assert lwr.outcomes.sum() == 0


@pytest.mark.parametrize("leaf", [1, 8, 32, 5000])
def test_tree_knn_equals_the_sort_at_any_leaf_size(leaf: int) -> None:
    """The tree's k-NN (nearest first, ties by the lower slot) is exact for any
    leaf size, a leaf holding the whole dataset included."""
    rng = np.random.default_rng(leaf)
    z = rng.uniform(-1, 1, (3000, 8))
    z[:300] = np.round(z[:300], 1)  # coarse coordinates: ties in distance
    zq = np.vstack([rng.uniform(-1.2, 1.2, (40, 8)), np.round(rng.uniform(-1, 1, (10, 8)), 1)])
    tree = kernel.build_tree(z, leaf)
    got = kernel.knn_index(z, tree, len(z), 0, len(z), zq, 20)
    d2 = sq_dist(zq, z)
    ref = np.lexsort((np.broadcast_to(np.arange(len(z)), d2.shape), d2), axis=1)[:, :20]
    np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("leaf", [1, 8, 32])
def test_tree_lays_each_node_out_right_child_first(leaf: int) -> None:
    """:func:`learner.kernel.build_tree`: a node's points are contiguous, its
    right child's (the points >= the split) before its left child's, the
    points in tree order are pts[perm], and each box bounds its node's points."""
    rng = np.random.default_rng(leaf)
    pts = rng.uniform(-1, 1, (2000, 3))
    pts[:200] = np.round(pts[:200], 1)  # repeated coordinates
    perm, nodes, lo, hi, tpts = kernel.build_tree(pts, leaf)
    np.testing.assert_array_equal(np.sort(perm), np.arange(len(pts)))
    np.testing.assert_array_equal(tpts, pts[perm])
    for nd, (start, end, left, right) in enumerate(nodes):
        block = pts[perm[start:end]]
        assert (block >= lo[nd]).all() and (block <= hi[nd]).all()
        if left >= 0:
            assert nodes[right, 0] == start and nodes[right, 1] == nodes[left, 0]
            assert nodes[left, 1] == end
        else:
            assert end - start <= leaf or (np.ptp(block, axis=0) == 0).all()


def ball_by_walk(
    z: np.ndarray, tree: kernel.Tree, tree_end: int, head: int, n: int, q: np.ndarray, r: float
) -> list[int]:
    """The ball search's order spelled out: the leaves by a depth-first walk,
    right child first, each leaf's points in position order, then the buffer;
    d^2 summed over the features in order (the kernel's rounding)."""

    def d2(p: np.ndarray) -> float:
        s = 0.0
        for j in range(q.size):
            s += (p[j] - q[j]) * (p[j] - q[j])
        return s

    perm, nodes, _, _, _ = tree
    out, stack = [], [0] if tree_end > head else []
    while stack:
        start, end, left, right = nodes[stack.pop()]
        if left >= 0:
            stack += [left, right]
            continue
        out += [int(p) for p in perm[start:end] if p >= head and d2(z[p]) <= r * r]
    return out + [row for row in range(max(tree_end, head), n) if d2(z[row]) <= r * r]


def test_ball_search_equals_a_walk_of_the_leaves() -> None:
    """:meth:`learner.lwr.LWR.states_within` (:func:`learner.kernel.ball_index`,
    which takes a node inside the ball whole and reads small nodes whole): the
    same slots in the same order as a walk of the tree's leaves testing every
    point, at radii from a few entries to the whole dataset, exact ties on the
    boundary included, with a buffer and dropped entries."""
    rng = np.random.default_rng(11)
    lwr = LWR(np.ones(5), 3, h=1.0, k=5, visited_distance=0.0)
    x = rng.uniform(-1, 1, (4000, 5))
    x[:1000, :3] = np.round(x[:1000, :3], 1)  # ties in distance
    lwr.append(x, rng.normal(size=4000))
    lwr.append(rng.uniform(-1, 1, (50, 5)), rng.normal(size=50))  # stays in the buffer
    lwr.drop_oldest(30)
    assert lwr._tree_end < lwr._n and lwr._head > 0
    z = np.ascontiguousarray(lwr._z[:, :3])
    for q in [rng.uniform(-1.2, 1.2, 3), np.round(rng.uniform(-1, 1, 3), 1), np.zeros(3)]:
        for r in [0.05, 0.1, 0.3, 0.5, 1.0, 4.0]:
            want = ball_by_walk(z, lwr._tree_s, lwr._tree_end, lwr._head, lwr._n, q, r)
            got = lwr.states_within(q, r)
            np.testing.assert_array_equal(got, want)


def test_index_equals_the_sort_with_a_buffer_and_dropped_entries() -> None:
    rng = np.random.default_rng(3)
    lwr = LWR(np.ones(3), 2, h=1.0, k=9, visited_distance=0.0)
    lwr.append(rng.uniform(-1, 1, (3000, 3)), rng.normal(size=3000))
    lwr.append(rng.uniform(-1, 1, (40, 3)), rng.normal(size=40))  # stays in the buffer
    lwr.drop_oldest(25)
    assert lwr._tree_end < lwr._n and lwr._head > 0
    zq = rng.uniform(-1.2, 1.2, (50, 3))
    z = lwr.scale(lwr.features)
    np.testing.assert_array_equal(lwr.neighbours(zq) - lwr.slots[0], neighbours_by_sort(z, zq, 9))


def test_state_distances_equal_a_brute_force_minimum() -> None:
    """:meth:`learner.lwr.LWR.state_distances` (one compiled call for the
    airship learner's "surge first") against min_i |z_s,i - z_s| over every
    alive entry, with a buffer of unindexed entries and dropped ones."""
    rng = np.random.default_rng(8)
    lwr = LWR(np.array([1.0, 4.0, 0.25]), 2, h=1.0, k=5, visited_distance=0.0)
    lwr.append(rng.uniform(-1, 1, (2000, 3)), rng.normal(size=2000))
    lwr.append(rng.uniform(-1, 1, (30, 3)), rng.normal(size=30))  # stays in the buffer
    lwr.drop_oldest(20)
    assert lwr._tree_end < lwr._n and lwr._head > 0
    zs = lwr.scale(rng.uniform(-1.5, 1.5, (40, 3)))[:, :2]
    z = lwr.scale(lwr.features)[:, :2]
    want = np.sqrt(sq_dist(zs, z).min(axis=1))
    np.testing.assert_allclose(lwr.state_distances(zs), want, rtol=1e-12, atol=0)


@pytest.mark.parametrize("n_action", [1, 2, 3, 4])
@pytest.mark.parametrize("size", [1, 30, 700])
def test_pool_search_equals_a_full_sort(n_action: int, size: int) -> None:
    """The bucketed neighbour pool (:func:`learner.kernel._pool_grid`,
    :func:`learner.kernel._pool_knn`) against every d_sa^2 = d_s^2 + |za - qa|^2
    sorted by (distance, position): the same positions and distances, bit for
    bit, for queries inside, on and far outside the pool's action box, with
    duplicated entries (exact ties) and a constant action column."""
    rng = np.random.default_rng(size + n_action)
    sa = rng.uniform(-1, 1, (size, n_action))
    sa[: size // 5] = sa[size // 5 : 2 * (size // 5)]  # duplicates: ties broken by position
    if n_action > 1:
        sa[:, -1] = 0.25  # a constant column: one cell wide
    sds = np.sort(rng.uniform(0, 0.5, size))
    sds[: size // 5] = sds[size // 5 : 2 * (size // 5)]
    spos = rng.permutation(size)  # the entries' pool positions
    dz = np.empty((size, 3 + n_action))
    dz[:, :3] = rng.normal(size=(size, 3))  # state offsets: not read by the grid
    dz[spos, 3:], sds_at = sa, np.empty(size)
    sds_at[spos] = sds
    pool = kernel._pool_grid(dz, sds_at, 3)
    queries = np.concatenate(
        [rng.uniform(-1.2, 1.2, (40, n_action)), sa[:5], rng.uniform(-9, 9, (5, n_action))]
    )
    scratch = np.empty((2, n_action), dtype=np.intp)

    def search(qa: np.ndarray, k: int, bound2: float) -> tuple[np.ndarray, np.ndarray]:
        out_i, out_d2 = np.full(k, -1, dtype=np.intp), np.full(k, bound2)
        kernel._pool_knn(pool, qa, k, out_i, out_d2, scratch)
        return out_i, out_d2

    for k in sorted({1, min(20, size), size}):
        for qa in queries:
            out_i, out_d2 = search(qa, k, np.inf)
            d2 = sds.copy()
            for j in range(n_action):  # the kernel's order of sums
                d2 += (sa[:, j] - qa[j]) ** 2
            want = np.lexsort((spos, d2))[:k]
            np.testing.assert_array_equal(out_i, spos[want])
            np.testing.assert_array_equal(out_d2, d2[want])
            kth = d2[want[-1]]
            if kth > 0:  # a start bound above the k-th distance: the same answer; below: a gap
                out_i, out_d2 = search(qa, k, kth * (1 + 1e-12))
                np.testing.assert_array_equal(out_i, spos[want])
                np.testing.assert_array_equal(out_d2, d2[want])
                out_i, _ = search(qa, k, kth * 0.999)
                assert out_i[-1] == -1
            if k == 1:  # seeded with any entry (the farthest, the answer, a tie): the same answer
                for seed in {int(np.argmax(d2)), int(want[0]), int(np.argmin(d2))}:
                    out_i, out_d2 = np.array([spos[seed]]), np.array([d2[seed]])
                    kernel._pool_knn(pool, qa, 1, out_i, out_d2, scratch)
                    np.testing.assert_array_equal(out_i, spos[want])
                    np.testing.assert_array_equal(out_d2, d2[want])


def test_evaluations_bounded_by_the_last_query_equal_unbounded_ones() -> None:
    """:func:`learner.kernel._evaluate` bounds each k-NN by the last query's
    (d_k(q) <= d_k(last) + |q - last|): a batch, each query after the other,
    gives the values and Fig. 3.6 outcomes of each query alone (no bound); so
    does a wrong start (a last query 0.01 away whose k-th distance is said to
    be 0), whose bounded search finds fewer than k entries and is repeated
    unbounded."""
    rng = np.random.default_rng(4)
    dz = rng.normal(0, 0.3, (300, 5))  # 3 state offsets, 2 scaled actions
    d2_s = (dz[:, :3] ** 2).sum(axis=1)
    b = np.sin(3 * dz[:, 3]) + dz[:, 4] + rng.normal(0, 0.1, 300)
    pool = kernel._pool_grid(dz, d2_s, 3)
    actions, scale_a = rng.uniform(-1.2, 1.2, (40, 2)), np.ones(2)
    fit = (20, 20, 0.4, 0.05**2, 0.2)

    def evaluate(a: np.ndarray, last: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        out, counts = np.empty(len(a)), np.zeros(5, dtype=np.int64)
        scratch = kernel._scratch(20, 5, 2)
        if last is not None:
            scratch[10][:] = last  # the scratch's last query and its k-th distance
        assert kernel._evaluate(a, out, dz, b, pool, scale_a, 1e9, fit, counts, scratch)
        return out, counts

    alone = [evaluate(a[None], None) for a in actions]
    want = np.array([v[0] for v, _ in alone])
    batch, counts = evaluate(actions, None)
    np.testing.assert_array_equal(batch, want)
    np.testing.assert_array_equal(counts, np.sum([c for _, c in alone], axis=0))
    assert counts[REGRESSION] and counts[OUTSIDE_HULL]  # both kinds of answer are compared
    for a, (v, c) in zip(actions, alone, strict=True):
        wrong = evaluate(a[None], np.array([*(a + 0.01), 0.0]))
        np.testing.assert_array_equal(wrong[0], v)
        np.testing.assert_array_equal(wrong[1], c)


@pytest.mark.parametrize("count", [1, 10, 50])
def test_smallest_equals_a_stable_sort(count: int) -> None:
    """The selection's k_select nearest states (:func:`learner.kernel._smallest`):
    the first ``count`` of numpy's stable argsort, ties (repeated values) in order."""
    rng = np.random.default_rng(count)
    v = rng.choice(rng.uniform(0, 1, 30), 50)  # 50 values of 30: many exact ties
    np.testing.assert_array_equal(kernel._smallest(v, count), np.argsort(v, kind="stable")[:count])


@pytest.mark.parametrize("budget", [0, 3, 16, 150, 500])
@pytest.mark.parametrize("floor", [-np.inf, 0.5])
def test_plateau_candidates_equal_the_reference(floor: float, budget: int) -> None:
    """The lattice seeds' screen and the probes' budget in the compiled selection
    (:func:`learner.kernel._plateau_candidates`): the numpy reference's positions,
    :func:`learner.lwr.plateau_candidates` (pinned by hand in test_lwr). 400 values
    of 11, the floor among them: ties in order (an unstable sort fails here) and a
    value equal to the floor left out."""
    rng = np.random.default_rng(budget)
    v = rng.choice(np.linspace(0, 1, 11), 400)
    want = plateau_candidates(v, floor, budget)
    np.testing.assert_array_equal(kernel._plateau_candidates(v, floor, budget), want)


def assert_same_selection(learner: LWRQ, states: np.ndarray) -> None:
    """Compiled and numpy selections: the compiled value is the reference Q at
    its action (to TOL); the same action and value in most states; where
    they differ, Q ties between actions (a dropped action column makes Q
    flat along it) and rounding decided a comparison of the search, whose
    paths then part: the values stay within 1e-3 of the stored values' range."""
    same = 0
    span = np.ptp(learner.values)
    for s in states:
        a, value = learner.best_action(s)
        a_ref, value_ref = learner.best_action_reference(s)
        q_ref = learner.lwr.predict_reference(learner.lwr.scale(np.concatenate([s, a])[None]))
        assert q_ref.value[0] == pytest.approx(value, abs=TOL)
        assert abs(value - value_ref) <= 1e-3 * span
        same += bool(np.allclose(a, a_ref, rtol=0, atol=TOL) and abs(value - value_ref) <= TOL)
    assert same >= 2 * len(states) / 3


def bench_learner(n: int, uniform: bool, seed: int = 2) -> LWRQ:
    from server.cli.benchmarks.learner import _learner

    return _learner(n, seed=seed, uniform=uniform)


@pytest.mark.parametrize("uniform", [False, True])
def test_compiled_selection_equals_the_reference_on_the_bench_datasets(uniform: bool) -> None:
    from server.cli.benchmarks.learner import _states

    learner = bench_learner(3000, uniform)
    rng = np.random.default_rng(11)
    states = rng.uniform(-0.9, 0.9, (25, 6)) if uniform else _states(rng, 25)
    actions = rng.uniform(-1, 1, (25, 2))
    got = learner.explain(states, actions)
    ref = learner.lwr.predict_reference(learner.lwr.scale(np.column_stack([states, actions])))
    np.testing.assert_array_equal(got.source, ref.source)
    np.testing.assert_allclose(got.value, ref.value, rtol=0, atol=TOL)
    assert_same_selection(learner, states)


def test_seeds_only_selection_evaluates_the_seeds_and_the_first_simplex() -> None:
    """``compiled_selection(s, seeds_only=True)`` (the bench's fixed cost): Q at the
    k_select neighbour actions, the LATTICE_KEEP screened lattice points and the
    action_dim other corners of the first simplex, no more (10 + 16 + 2 here); its value
    is the reference Q at its action, and the whole selection, which starts from the
    same points, never returns less."""
    from learner.lwrq import LATTICE_KEEP
    from server.cli.benchmarks.learner import _states

    learner = bench_learner(3000, False)
    for s in _states(np.random.default_rng(4), 10):
        a, value, done, counts = learner.compiled_selection(s, seeds_only=True)
        assert done
        assert counts.sum() == learner.k_select + LATTICE_KEEP + learner.action_dim
        q_ref = learner.lwr.predict_reference(learner.lwr.scale(np.concatenate([s, a])[None]))
        assert q_ref.value[0] == pytest.approx(value, abs=TOL)
        assert learner.best_action(s)[1] >= value


def test_compiled_selection_equals_the_reference_on_a_trained_airship_unit() -> None:
    from learner.airship import AirshipLearner
    from server.cli.reproduce_ch6 import RECORDINGS
    from server.learning.training import load_demonstration
    from server.recording.store import recording_path

    demo = load_demonstration(recording_path(RECORDINGS, "demo-waypoint-xp7_0"))
    trained = AirshipLearner()
    trained.train([demo])
    unit = trained.longitudinal
    params = {**LWRQ.params(unit), "selector": "nelder-mead"}  # its LWRQ part
    learner = LWRQ(**params)
    learner.lwr.append(unit.lwr.features, unit.lwr.labels)
    rng = np.random.default_rng(5)
    rows = rng.choice(len(unit), 30, replace=False)
    states, actions = unit.states[rows], unit.actions[rows]
    span = unit.action_high - unit.action_low
    shifted = np.clip(
        actions + rng.uniform(-0.05, 0.05, actions.shape) * span, unit.action_low, unit.action_high
    )
    got = unit.explain(states, shifted)
    ref = unit.lwr.predict_reference(unit.lwr.scale(np.column_stack([states, shifted])))
    np.testing.assert_array_equal(got.source, ref.source)
    np.testing.assert_allclose(got.value, ref.value, rtol=0, atol=TOL)
    assert np.mean(got.source == REGRESSION) > 0.5
    assert_same_selection(learner, states[:15])


def nearest_state_reference(unit: object, s: np.ndarray) -> tuple[np.ndarray, float]:
    """The ``neighbour`` selection by the dataset's index calls and numpy (the
    path the compiled :func:`learner.kernel.nearest_state_action` replaces):
    the sorted slots within d0 (1 + 1e-12) + select_radius, the first highest value."""
    from learner.airship import AirshipUnit

    assert isinstance(unit, AirshipUnit)
    lwr = unit.lwr
    zs = lwr.scale(np.concatenate([s, np.zeros(unit.action_dim)]))[: unit.state_dim]
    nearest = lwr.state_neighbours(zs[None, :], 1)[0]
    d0 = float(np.linalg.norm(lwr.scaled_at(nearest)[0, : unit.state_dim] - zs))
    slots = np.sort(lwr.states_within(zs, d0 * (1 + 1e-12) + unit.select_radius))
    if slots.size == 0:
        slots = nearest
    values = lwr.value_at(slots)
    best = int(np.argmax(values))
    action = lwr.features_at(slots[best : best + 1])[0, unit.state_dim :]
    return np.clip(action, unit.action_low, unit.action_high), float(values[best])


@pytest.fixture(scope="module")
def trained() -> object:
    from learner.airship import AirshipLearner
    from server.cli.reproduce_ch6 import RECORDINGS
    from server.learning.training import load_demonstration
    from server.recording.store import recording_path

    learner = AirshipLearner()
    learner.train([load_demonstration(recording_path(RECORDINGS, "demo-waypoint-xp7_0"))])
    return learner


@pytest.mark.parametrize("select_radius", [0.0, 0.05])
def test_compiled_nearest_state_equals_the_reference_on_a_trained_unit(
    trained: object, select_radius: float
) -> None:
    """Bit for bit, at stored states (exact ties: every entry of a state), near
    them and far away, with ties in value made on purpose; after drops and
    with a buffer of unindexed entries too."""
    from learner.airship import AirshipLearner

    assert isinstance(trained, AirshipLearner)
    rng = np.random.default_rng(3)
    for unit in trained.copy().units.values():
        unit.select_radius = select_radius
        states = unit.states
        rows = rng.choice(len(unit), min(40, len(unit)), replace=False)
        queries = np.concatenate(
            [
                states[rows],
                states[rows] + rng.normal(0, 0.02, (rows.size, unit.state_dim)),
                rng.normal(0, 3, (10, unit.state_dim)),
            ]
        )
        dup = unit.lwr.features[rows[:10]].copy()
        dup[:, unit.state_dim :] += 0.1  # same states, other actions, the same values
        for stage in ("trained", "ties", "dropped"):
            if stage == "ties":
                unit.lwr.append(dup, unit.lwr.labels[rows[:10]])
            if stage == "dropped":
                unit.lwr.drop_oldest(len(unit) // 4)
            for s in queries:
                a, value = unit.best_action(s)
                a_ref, value_ref = nearest_state_reference(unit, s)
                np.testing.assert_array_equal(a, a_ref)
                assert value == value_ref


def test_compiled_nearest_state_flies_the_reference_flight(
    trained: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A practice flight (held exploratory offset) with the compiled decision and
    with the reference one: the same applied actions and rewards, bit for bit."""
    from learner.airship import AirshipLearner, AirshipUnit
    from learner.airship.controller import Exploration
    from learner.airship.practice import fly
    from sim import make_task

    assert isinstance(trained, AirshipLearner)
    task = make_task("waypoint-x+7.0")
    exploration = Exploration(20.0, 30.0, {"longitudinal": (0.05, -0.02)})
    ours = fly(trained, task, exploration)
    monkeypatch.setattr(AirshipUnit, "best_action", nearest_state_reference)
    ref = fly(trained, task, exploration)
    assert ours.return_ == ref.return_
    for name in ("longitudinal", "lateral"):
        for got, want in zip(ours.log.arrays(name), ref.log.arrays(name), strict=True):
            np.testing.assert_array_equal(got, want)
