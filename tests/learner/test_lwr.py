"""The LWR action-value approximator (Sec. 3.3, Fig. 3.6)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learner.lwr import (
    LWR,
    OUTSIDE_HULL,
    REGRESSION,
    SINGULAR,
    TOO_FEW,
    VISITED,
    neighbours_by_sort,
    plateau_candidates,
)

WEIGHTS = np.array([1.0, 4.0, 0.25])  # diagonal of M_sa (Eq. 3.2): 2 states + 1 action


def make_lwr(n: int, fn, *, h: float = 1.0, k: int = 20, seed: int = 0) -> LWR:
    rng = np.random.default_rng(seed)
    lwr = LWR(WEIGHTS, 2, h=h, k=k, visited_distance=1e-9)
    x = rng.uniform(-1, 1, (n, 3))
    lwr.append(x, fn(x))
    return lwr


def linear(x):
    return 2.0 - 3.0 * x[:, 0] + 0.5 * x[:, 1] + 7.0 * x[:, 2]


def curved(x):
    return np.sin(2 * x[:, 0]) + x[:, 1] ** 2 - np.cos(3 * x[:, 2])


def test_reproduces_a_linear_function_inside_the_hull() -> None:
    lwr = make_lwr(500, linear)
    xq = np.random.default_rng(1).uniform(-0.5, 0.5, (50, 3))
    pred = lwr.predict_detailed(lwr.scale(xq))
    assert np.all(pred.source == REGRESSION)
    # WLS with an intercept is exact for a linear function: rounding only
    np.testing.assert_allclose(pred.value, linear(xq), atol=1e-9)


def test_never_extrapolates_outside_the_hull() -> None:
    lwr = make_lwr(500, linear)
    xq = np.array([[3.0, 3.0, 3.0], [-2.5, 0.0, 0.0], [0.0, 0.0, 4.0]])
    pred = lwr.predict_detailed(lwr.scale(xq))
    assert np.all(pred.source == OUTSIDE_HULL)
    # the nearest neighbour's stored value (Fig. 3.6), found by the full sort
    nearest = neighbours_by_sort(lwr.scale(lwr.features), lwr.scale(xq), 1)[:, 0]
    np.testing.assert_array_equal(pred.value, lwr.labels[nearest])


def test_matches_an_independent_weighted_least_squares_fit() -> None:
    h = 0.8
    lwr = make_lwr(400, curved, h=h)
    xq = np.random.default_rng(2).uniform(-0.6, 0.6, (30, 3))
    pred = lwr.predict_detailed(lwr.scale(xq))
    z, zq = lwr.scale(lwr.features), lwr.scale(xq)
    nb = neighbours_by_sort(z, zq, 20)
    for i in np.flatnonzero(pred.source == REGRESSION):
        k = z[nb[i]]
        d2 = ((k - zq[i]) ** 2).sum(axis=1)
        sw = np.sqrt(np.exp(-d2 / h**2))  # Eq. (3.32), sign typo fixed
        design = np.column_stack([np.ones(20), lwr.features[nb[i]]])  # raw features + intercept
        beta = np.linalg.lstsq(design * sw[:, None], lwr.labels[nb[i]] * sw, rcond=None)[0]
        # Eq. (3.31) evaluated independently by numpy's lstsq: agreement to rounding
        assert pred.value[i] == pytest.approx(beta[0] + xq[i] @ beta[1:], abs=1e-8)
    assert np.mean(pred.source == REGRESSION) > 0.8


def test_batched_equals_single_query() -> None:
    lwr = make_lwr(300, curved)
    xq = np.random.default_rng(3).uniform(-1.2, 1.2, (40, 3))
    batched = lwr.predict_detailed(lwr.scale(xq))
    for i in range(len(xq)):
        single = lwr.predict_detailed(lwr.scale(xq[i : i + 1]))
        assert single.value[0] == pytest.approx(batched.value[i], rel=1e-12, abs=1e-12)
        assert single.source[0] == batched.source[i]
    assert {REGRESSION, OUTSIDE_HULL} <= set(batched.source.tolist())


def test_pool_path_equals_the_full_search() -> None:
    lwr = make_lwr(2000, curved, h=0.5)
    rng = np.random.default_rng(4)
    sqrt_m = np.sqrt(WEIGHTS[2])
    for s0 in rng.uniform(-1, 1, (5, 2)):
        zs = lwr.scale(np.array([*s0, 0.0]))[:2]
        a = np.linspace(-1.5, 1.5, 31)[:, None]
        xq = np.column_stack([np.broadcast_to(s0, (31, 2)), a])
        full = lwr.predict_detailed(lwr.scale(xq)).value
        # pool sized by the box corners: inside it every answer comes from the
        # pool, beyond the box some from the full index; all equal the full
        # search (same neighbours, same fit: rounding only)
        q_s = lwr.state_q(zs, np.array([[-1.0], [1.0]]) * sqrt_m)
        inside = np.abs(a[:, 0]) <= 1.0
        np.testing.assert_allclose(q_s(a[inside] * sqrt_m), full[inside], rtol=1e-12, atol=1e-12)
        assert q_s.fallbacks == 0 and 0 < q_s.idx.size < len(lwr)
        np.testing.assert_allclose(q_s(a * sqrt_m), full, rtol=1e-12, atol=1e-12)
        assert q_s.fallbacks > 0
        # every entry within the pool radius (d_s, Eq. 3.1) is in the pool
        d_s = np.sqrt(((lwr.scale(lwr.features)[:, :2] - zs) ** 2).sum(axis=1))
        assert set((lwr.slots[d_s <= q_s.radius]).tolist()) == set(q_s.idx.tolist())


def test_pool_floor_skips_only_plateaus_that_cannot_beat_it() -> None:
    lwr = make_lwr(2000, curved, h=0.5)
    sqrt_m = np.sqrt(WEIGHTS[2])
    s0 = np.array([0.2, -0.3])
    q_s = lwr.state_q(lwr.scale(np.array([*s0, 0.0]))[:2], np.array([[-1.0], [1.0]]) * sqrt_m)
    a = np.linspace(-1.5, 1.5, 61)[:, None]
    pred = lwr.predict_detailed(lwr.scale(np.column_stack([np.broadcast_to(s0, (61, 2)), a])))
    floor = float(np.median(pred.value))
    # reference: the full search's value where its nearest entry stores more
    # than the floor, -inf elsewhere (far actions beyond the pool included)
    expected = np.where(lwr.labels[pred.idx[:, 0] - lwr.slots[0]] > floor, pred.value, -np.inf)
    got = q_s(a * sqrt_m, floor)
    assert np.isinf(expected).any() and np.isfinite(expected).any()
    np.testing.assert_array_equal(np.isinf(got), np.isinf(expected))
    fin = np.isfinite(expected)
    np.testing.assert_allclose(got[fin], expected[fin], rtol=1e-12, atol=1e-12)
    # a budget keeps the 5 whose nearest entries store the most (plateaus of
    # one entry tie: the first positions)
    near_value = lwr.labels[pred.idx[:, 0] - lwr.slots[0]]
    above = np.flatnonzero(near_value > floor)
    top5 = above[np.argsort(-near_value[above], kind="stable")[:5]]  # ties: in order
    got5 = q_s(a * sqrt_m, floor, 5)
    np.testing.assert_array_equal(np.flatnonzero(np.isfinite(got5)), np.sort(top5))
    np.testing.assert_allclose(got5[top5], pred.value[top5], rtol=1e-12, atol=1e-12)


def test_fallbacks_of_fig_3_6() -> None:
    lwr = LWR(WEIGHTS, 2, h=1.0, k=5, visited_distance=0.01)
    with pytest.raises(ValueError, match="empty"):
        lwr.predict_detailed(lwr.scale(np.zeros((1, 3))))
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    lwr.append(x, np.array([1.0, 2.0, 3.0]))
    # fewer than k entries: the nearest neighbour's value
    pred = lwr.predict_detailed(lwr.scale(np.array([[0.9, 0.1, 0.0]])))
    assert pred.source[0] == TOO_FEW and pred.value[0] == 2.0
    # visited pair: its stored value (d_sa = 0.005 < 0.01 with M = diag(1, 4, .25))
    pred = lwr.predict_detailed(lwr.scale(np.array([[0.0, 1.0025, 0.0]])))
    assert pred.source[0] == VISITED and pred.value[0] == 3.0
    # k entries all with action 0: without dropping (the dissertation's Eq. 3.31)
    # K^T K is singular -> the nearest neighbour's value
    more = np.array([[1.0, 1.0, 0.0], [0.5, 0.2, 0.0]])
    lwr.append(more, np.array([4.0, 5.0]))
    plain = LWR(WEIGHTS, 2, h=1.0, k=5, visited_distance=0.01, spread_tol=0.0)
    plain.append(np.concatenate([x, more]), np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    zq = lwr.scale(np.array([[0.45, 0.25, 0.0]]))
    for pred in (plain.predict_detailed(zq), plain.predict_reference(zq)):
        assert pred.source[0] == SINGULAR and pred.value[0] == 5.0
    # with the default spread tolerance the constant action column is dropped: the
    # weighted plane through the five entries in the two states (numpy's lstsq)
    pred = lwr.predict_detailed(zq)
    assert pred.source[0] == REGRESSION
    assert pred.value[0] == pytest.approx(wls_at(lwr, zq[0], pred.idx[0], [0, 1]), abs=1e-9)


def wls_at(lwr: LWR, zq, idx, cols) -> float:
    """Eq. (3.31) by numpy's lstsq: the weighted least-squares plane through the
    entries ``idx`` in the raw feature columns ``cols`` (intercept added),
    weights of Eq. (3.32), evaluated at the scaled query zq (minimum-norm
    solution if the columns are rank deficient)."""
    z = lwr.scale(lwr.features)[idx - lwr.slots[0]]
    sw = np.sqrt(np.exp(-((z - zq) ** 2).sum(axis=1) / lwr.h**2))
    design = np.column_stack([np.ones(len(idx)), z[:, cols]])
    beta = np.linalg.lstsq(design * sw[:, None], lwr.labels[idx - lwr.slots[0]] * sw, rcond=None)[0]
    return float(beta[0] + zq[cols] @ beta[1:])


def degenerate_lwr(kind: str, seed: int = 0) -> tuple[LWR, np.ndarray]:
    """20 entries in 2 states + 2 actions with a degenerate column, and a query
    that shares the degeneracy: ``constant`` (the first action is 0.3 for all),
    ``duplicated`` (the second action repeats the first), ``action-block`` (both
    actions are a linear function of the states, as along a demonstration)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (21, 4))
    if kind == "constant":
        x[:, 2] = 0.3
    elif kind == "duplicated":
        x[:, 3] = x[:, 2]
    else:
        x[:, 2] = 0.5 * x[:, 0] - 0.2 * x[:, 1] + 0.1
        x[:, 3] = -x[:, 0] + 0.7 * x[:, 1]
    y = np.sin(2 * x[:, 0]) + x[:, 1] ** 2 + 0.5 * x[:, 2] - 0.3 * x[:, 3]
    lwr = LWR(np.array([1.0, 2.0, 0.5, 0.25]), 2, h=1.0, k=20, visited_distance=1e-9)
    lwr.append(x[:20], y[:20])
    query = x[20] * 0.5 + x[:20].mean(axis=0) * 0.5  # inside the neighbours' hull
    if kind == "constant":
        query[2] = 0.3
    elif kind == "duplicated":
        query[3] = query[2]
    else:
        query[2:] = [0.5 * query[0] - 0.2 * query[1] + 0.1, -query[0] + 0.7 * query[1]]
    return lwr, lwr.scale(query[None, :])


@pytest.mark.parametrize("kind", ["constant", "duplicated", "action-block"])
def test_degenerate_neighbours_still_regress(kind: str) -> None:
    """A constant column, duplicated columns or a rank-deficient action block
    make K^T K singular (the dissertation's Eq. 3.31 falls back); with the
    degenerate columns dropped the query is answered by regression, equal to
    numpy's minimum-norm lstsq of the weighted system on all columns (the
    query shares the degeneracy, so its prediction is unique) within 1e-9."""
    lwr, zq = degenerate_lwr(kind)
    plain = LWR(lwr.feature_weights, 2, h=1.0, k=20, visited_distance=1e-9, spread_tol=0.0)
    plain.append(lwr.features, lwr.labels)
    assert plain.predict_reference(zq).source[0] == SINGULAR
    for pred in (lwr.predict_detailed(zq), lwr.predict_reference(zq)):
        assert pred.source[0] == REGRESSION
        expected = wls_at(lwr, zq[0], pred.idx[0], [0, 1, 2, 3])
        assert pred.value[0] == pytest.approx(expected, abs=1e-9)


def test_a_query_off_a_constant_column_ignores_it() -> None:
    """The neighbours all have the first action 0.3, the query 0.6: the column
    is dropped, so the value is the weighted plane in the other three columns
    (lstsq), and the query is not thrown out of the hull for it."""
    lwr, zq = degenerate_lwr("constant")
    zq = zq.copy()
    zq[0, 2] = 0.6 * np.sqrt(lwr.feature_weights[2])
    pred = lwr.predict_detailed(zq)
    assert pred.source[0] == REGRESSION
    assert pred.value[0] == pytest.approx(wls_at(lwr, zq[0], pred.idx[0], [0, 1, 3]), abs=1e-9)


def test_spread_tolerance_drops_only_columns_below_it() -> None:
    """A column spread over +-s (in units of the neighbourhood radius) is kept
    above the tolerance and dropped below it (kept_columns on K^T K)."""
    from learner.lwr import kept_columns

    t = np.linspace(-1, 1, 20)
    for spread, kept in ((0.05, True), (0.01, False)):
        k = np.column_stack([np.ones(20), spread * t, np.cos(3 * t)])
        g = (k.T @ k)[None]
        keep = kept_columns(g, np.array([0.03**2 * 20]))
        # rms of spread * t is spread * 0.61: above 0.03 for 0.05, below for 0.01
        assert keep[0].tolist() == [True, kept, True]


def test_too_few_entries_still_fall_back() -> None:
    lwr, zq = degenerate_lwr("constant")
    small = LWR(lwr.feature_weights, 2, h=1.0, k=25, visited_distance=1e-9)
    small.append(lwr.features, lwr.labels)
    pred = small.predict_detailed(zq)
    nearest = neighbours_by_sort(lwr.scale(lwr.features), zq, 1)[0, 0]
    assert pred.source[0] == TOO_FEW and pred.value[0] == lwr.labels[nearest]


def test_outcomes_are_counted_until_a_reset() -> None:
    from learner.lwr import count_outcomes

    lwr = make_lwr(500, linear)
    xq = np.random.default_rng(6).uniform(-1.5, 1.5, (40, 3))
    pred = lwr.predict_detailed(lwr.scale(xq))
    counts = count_outcomes(pred.source)
    assert counts == lwr.outcome_counts()
    assert counts["regression"] + counts["outside_hull"] == 40 and counts["outside_hull"] > 0
    lwr.reset_outcomes()
    lwr.predict_detailed(lwr.scale(xq[:3]))
    assert sum(lwr.outcome_counts().values()) == 3


def test_tiny_bandwidth_does_not_underflow() -> None:
    # h = 5e-6 (Sec. 3.5.3.1): the Gaussian of every neighbour underflows to 0; the
    # normalised weights put all weight on the nearest entry, no column spreads
    # under them: no local model, the nearest neighbour's value (no NaN)
    lwr = make_lwr(500, linear, h=5e-6)
    xq = np.random.default_rng(5).uniform(-0.5, 0.5, (10, 3))
    pred = lwr.predict_detailed(lwr.scale(xq))
    assert np.all(pred.w == 0.0)
    assert np.all(pred.source == SINGULAR)
    np.testing.assert_array_equal(pred.value, lwr.labels[pred.idx[:, 0] - lwr.slots[0]])
    # an h at which the weights spread again gives the linear function back
    lwr.h = 0.5
    pred = lwr.predict_detailed(lwr.scale(xq))
    assert np.all(pred.source == REGRESSION)
    np.testing.assert_allclose(pred.value, linear(xq), atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    n0=st.integers(1, 300),
    adds=st.lists(st.integers(1, 90), min_size=1, max_size=6),
    drops=st.lists(st.integers(0, 120), min_size=1, max_size=6),
    seed=st.integers(0, 2**16),
)
def test_incremental_index_equals_the_sort(n0, adds, drops, seed) -> None:
    """Adds into the buffer, drops of the oldest, rebuilds: the k nearest are
    always those of the dissertation's full sort of the alive entries."""
    rng = np.random.default_rng(seed)
    lwr = LWR(WEIGHTS, 2, h=1.0, k=7, visited_distance=0.0)
    lwr.append(rng.uniform(-1, 1, (n0, 3)), rng.normal(size=n0))
    for add, drop in zip(adds, drops, strict=False):
        lwr.append(rng.uniform(-1, 1, (add, 3)), rng.normal(size=add))
        lwr.drop_oldest(drop)
        if len(lwr) == 0:
            continue
        zq = lwr.scale(rng.uniform(-1, 1, (5, 3)))
        z = lwr.scale(lwr.features)
        got = lwr.neighbours(zq) - lwr.slots[0]
        np.testing.assert_array_equal(got, neighbours_by_sort(z, zq, min(7, len(lwr))))
        got_s = lwr.state_neighbours(zq[:, :2], 3) - lwr.slots[0]
        np.testing.assert_array_equal(
            got_s, neighbours_by_sort(z[:, :2], zq[:, :2], min(3, len(lwr)))
        )
        d_s = np.sqrt(((z[:, :2] - zq[0, :2]) ** 2).sum(axis=1))
        within = lwr.states_within(zq[0, :2], 0.5) - lwr.slots[0]
        np.testing.assert_array_equal(np.sort(within), np.flatnonzero(d_s <= 0.5))


def test_bad_parameters() -> None:
    with pytest.raises(ValueError, match="feature weights"):
        LWR(np.array([1.0, -1.0]), 1, h=1.0, k=3, visited_distance=0.0)
    with pytest.raises(ValueError, match="bandwidth"):
        LWR(WEIGHTS, 2, h=0.0, k=3, visited_distance=0.0)
    with pytest.raises(ValueError, match="n_state"):
        LWR(WEIGHTS, 4, h=1.0, k=3, visited_distance=0.0)


def test_plateau_candidates_keep_the_highest_stored_values_ties_in_order() -> None:
    """By hand: above the floor, at most the budget, the highest first with ties in
    position order, returned ascending; floor -inf is the lattice seeds' screen."""
    near_value = np.array([0.5, 2.0, -1.0, 2.0, 0.7, 2.0, 0.7])
    # the three 2.0 first, then the first 0.7 of two; returned in position order
    np.testing.assert_array_equal(plateau_candidates(near_value, -np.inf, 3), [1, 3, 5])
    np.testing.assert_array_equal(plateau_candidates(near_value, -np.inf, 4), [1, 3, 4, 5])
    np.testing.assert_array_equal(plateau_candidates(near_value, -np.inf, 7), np.arange(7))
    np.testing.assert_array_equal(plateau_candidates(near_value, -np.inf, 9), np.arange(7))
    assert plateau_candidates(near_value, -np.inf, 0).size == 0
    np.testing.assert_array_equal(plateau_candidates(near_value, 0.6, None), [1, 3, 4, 5, 6])
    np.testing.assert_array_equal(plateau_candidates(near_value, 0.6, 4), [1, 3, 4, 5])
