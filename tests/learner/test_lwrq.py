"""LWRQ: action selection (Sec. 3.2), update (Eqs. 3.33-3.34), sparsification,
capacity (Sec. 3.1) and persistence."""

import numpy as np
import pytest

from learner import LWRQ
from learner.lwr import REGRESSION

LOW, HIGH = np.array([-1.0, -2.0]), np.array([1.0, 2.0])


def concave_q(s, a):
    """Q with its maximiser at a* = (0.4 s0, -0.5 + s1), inside the limits."""
    return 3.0 + s[:, 0] - (a[:, 0] - 0.4 * s[:, 0]) ** 2 - 0.25 * (a[:, 1] + 0.5 - s[:, 1]) ** 2


def make(selector="nelder-mead", action_dim=2, n=4000, seed=0, **kw) -> LWRQ:
    rng = np.random.default_rng(seed)
    low, high = LOW[:action_dim], HIGH[:action_dim]
    params = dict(
        state_weights=[1.0, 1.0],
        action_weights=(1 / high) ** 2,
        h=0.3,
        alpha=0.2,
        gamma=0.9,
        action_low=low,
        action_high=high,
        sparsify_distance=1e-6,
        capacity=100_000,
        selector=selector,
    )
    params.update(kw)
    learner = LWRQ(2, action_dim, **params)
    if n:
        s = rng.uniform(-1, 1, (n, 2))
        a = rng.uniform(low, high, (n, action_dim))
        full = np.column_stack([a, np.zeros(n)])[:, :2] if action_dim == 1 else a
        learner.add(s, a, concave_q(s, full))
    return learner


@pytest.mark.parametrize(
    ("selector", "action_dim"),
    [("nelder-mead", 2), ("quadratic", 2), ("quadratic", 1), ("nelder-mead", 1)],
)
def test_selectors_find_the_maximiser_of_a_concave_q(selector, action_dim) -> None:
    learner = make(selector, action_dim)
    rng = np.random.default_rng(7)
    g = [
        np.linspace(lo, hi, 61) for lo, hi in zip(LOW[:action_dim], HIGH[:action_dim], strict=False)
    ]
    grid = np.stack(np.meshgrid(*g), -1).reshape(-1, action_dim)
    for s in rng.uniform(-0.7, 0.7, (10, 2)):
        a, value = learner.best_action(s)
        assert np.all(a >= LOW[:action_dim]) and np.all(a <= HIGH[:action_dim])
        assert value == pytest.approx(learner.predict(s, a)[0], abs=1e-12)
        q_grid = learner.predict(np.broadcast_to(s, (len(grid), 2)), grid)
        # the approximated Q is within a few % of its range of the grid's best
        assert q_grid.max() - value <= 0.05 * np.ptp(q_grid)
        # and close to the true maximiser in the true Q (a random action loses ~30 %)
        full = np.column_stack([grid, np.zeros(len(grid))])[:, :2]
        true_grid = concave_q(np.broadcast_to(s, (len(grid), 2)), full)
        chosen = concave_q(s[None], np.array([[*a, 0.0][:2]]))[0]
        assert true_grid.max() - chosen <= 0.05 * np.ptp(true_grid)


def test_empty_dataset() -> None:
    learner = make(n=0)
    with pytest.raises(ValueError, match="empty"):
        learner.predict([0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="empty"):
        learner.best_action([0.0, 0.0])
    # Fig. 3.6: Q = 0 on an empty dataset, so Eq. (3.33) gives alpha r
    assert learner.update([0, 0], [0, 0], -2.0, [0.1, 0]) == pytest.approx(0.2 * -2.0)
    assert len(learner) == 1


def test_update_eq_3_33_and_smoothing_eq_3_34() -> None:
    learner = make(n=3000, seed=2)
    s, a, r, s_next = np.array([0.1, -0.2]), np.array([0.3, 0.4]), -1.5, np.array([0.12, -0.2])
    explained = learner.explain(s, a)
    q_sa = explained.value[0]
    assert explained.source[0] == REGRESSION
    q_next = learner.best_action(s_next)[1]
    before = learner.values
    q_new = learner.update(s, a, r, s_next)
    # Eq. (3.33)
    assert q_new == pytest.approx(q_sa + 0.2 * (r + 0.9 * q_next - q_sa), abs=1e-12)
    assert len(learner) == 3001 and learner.values[-1] == q_new
    # Eq. (3.34) on the 20 neighbours that predicted Q(s, a), the rest untouched
    nb = explained.idx[0] - learner.lwr.slots[0]
    after = learner.values[:-1]
    expected = before[nb] + 0.2 * explained.w[0] * (q_new - before[nb])
    np.testing.assert_allclose(after[nb], expected, rtol=1e-14)
    rest = np.setdiff1d(np.arange(3000), nb)
    np.testing.assert_array_equal(after[rest], before[rest])


def test_visited_pair_updates_in_place() -> None:
    learner = make(n=0, sparsify_distance=0.05)
    learner.add([[0, 0], [1, 1]], [[0, 0], [0.5, 0.5]], [1.0, 2.0])
    q = learner.update([0.01, 0], [0, 0.02], 1.0, [1, 1])
    assert len(learner) == 2
    # too few entries: Q(s,a) = 1 (the visited entry), max Q(s') = value at nearest = 2
    assert q == pytest.approx(1.0 + 0.2 * (1.0 + 0.9 * 2.0 - 1.0))
    assert learner.values[0] == q


def test_sparsification_and_capacity() -> None:
    learner = make(n=0, sparsify_distance=0.1, capacity=50)
    rng = np.random.default_rng(3)
    s = rng.uniform(-1, 1, (40, 2))
    a = rng.uniform(LOW, HIGH, (40, 2))
    learner.add(s, a, np.arange(40.0))
    n = len(learner)
    # entries within 0.1 (d_sa) of stored ones overwrite their values, add nothing
    learner.add(s + 0.01, a, 100 + np.arange(40.0))
    assert len(learner) == n
    assert np.all(learner.values >= 100)
    # full: the oldest go first, the length stays at capacity
    more_s = np.column_stack([10.0 + np.arange(200.0), np.zeros(200)])  # 1 apart
    learner.add(more_s, np.zeros((200, 2)), np.arange(200.0))
    assert len(learner) == 50
    np.testing.assert_array_equal(learner.values, np.arange(150.0, 200.0))
    for i in range(30):
        learner.update(more_s[i] + 5, [0.5, 0.5], 0.0, more_s[i] + 5)
        assert len(learner) == 50
    stored = np.column_stack([learner.states, learner.actions])
    gaps = np.sqrt(((stored[:, None] - stored[None]) ** 2 * np.r_[1, 1, 1, 0.25]).sum(-1))
    assert gaps[np.triu_indices(50, 1)].min() > 0.1


def test_save_load_round_trip(tmp_path) -> None:
    learner = make(n=2500, seed=4, sparsify_distance=0.02)
    for i in range(5):
        learner.update([0.1 * i, 0], [0, 0], -1.0, [0.1 * i + 0.1, 0])
    path = tmp_path / "learner.npz"
    learner.save(path)
    loaded = LWRQ.load(path)
    assert loaded.params() == learner.params()
    rng = np.random.default_rng(5)
    s, a = rng.uniform(-1.2, 1.2, (100, 2)), rng.uniform(LOW, HIGH, (100, 2))
    np.testing.assert_array_equal(loaded.predict(s, a), learner.predict(s, a))
    for state in s[:5]:
        a1, v1 = learner.best_action(state)
        a2, v2 = loaded.best_action(state)
        np.testing.assert_array_equal(a1, a2)
        assert v1 == v2


def test_corrupt_and_foreign_files(tmp_path) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="not a readable learner file"):
        LWRQ.load(bad)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(ValueError, match="no header"):
        LWRQ.load(foreign)
    learner = make(n=30)
    good = tmp_path / "good.npz"
    learner.save(good)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ValueError, match=str(truncated.name)):
        LWRQ.load(truncated)
    from learner import QTable

    with pytest.raises(ValueError, match="'lwrq' learner, expected 'qtable'"):
        QTable.load(good)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda q: q.predict([0.0, 0.0, 0.0], [0.0, 0.0]), "states must have shape"),
        (lambda q: q.predict([[0.0, 0.0]], [[0.0, np.nan]]), "actions contains NaN"),
        (lambda q: q.predict(np.zeros((3, 2)), np.zeros((2, 2))), "3 states but 2 actions"),
        (lambda q: q.add(np.zeros((2, 2)), np.zeros((2, 2)), [1.0]), "2 state-action pairs but 1"),
        (lambda q: q.add(np.zeros((1, 2)), np.zeros((1, 2)), [np.inf]), "values contain NaN"),
        (lambda q: q.update([0, 0], [0, 0], np.nan, [0, 0]), "reward must be finite"),
        (lambda q: q.best_action([np.nan, 0]), "state contains NaN"),
    ],
)
def test_bad_input_names_the_problem_and_changes_nothing(call, message) -> None:
    learner = make(n=100)
    before = learner.values
    with pytest.raises(ValueError, match=message):
        call(learner)
    np.testing.assert_array_equal(learner.values, before)


def test_bad_parameters() -> None:
    with pytest.raises(ValueError, match="selector"):
        make(n=0, selector="simplex")
    with pytest.raises(ValueError, match="quadratic selector handles 1 or 2"):
        LWRQ(
            1,
            3,
            state_weights=1,
            action_weights=1,
            h=1,
            alpha=0.1,
            gamma=0.9,
            action_low=-1,
            action_high=1,
            sparsify_distance=0,
            capacity=10,
            selector="quadratic",
        )
    with pytest.raises(ValueError, match="action_high"):
        make(n=0, action_low=[0, 0], action_high=[1, 0])
    with pytest.raises(ValueError, match="state_weights must have 2"):
        make(n=0, state_weights=[1, 1, 1])


def test_selection_on_the_pool_equals_selection_on_the_full_search() -> None:
    """best_action's pool evaluator against LWRQ.explain (the full search) as
    the evaluator of the same selection: same action, same value."""
    from learner.lwr import plateau_candidates

    learner = make(n=5000, seed=6)
    for s in np.random.default_rng(8).uniform(-0.9, 0.9, (6, 2)):

        def reference(actions, floor=None, budget=None, s=s):
            pred = learner.explain(np.broadcast_to(s, (len(actions), 2)), actions)
            if floor is None:
                return pred.value
            near_value = learner.lwr.value_at(pred.idx[:, 0])
            out = np.full(len(actions), -np.inf)
            todo = plateau_candidates(near_value, floor, budget)
            out[todo] = pred.value[todo]
            return out

        a, value = learner.best_action(s)
        _, q_s = learner._q_of_state(s)
        a_ref, value_ref = learner._select(reference, q_s)
        # same neighbours and fits: rounding only (1e-12)
        np.testing.assert_allclose(a, a_ref, rtol=0, atol=1e-12)
        assert value == pytest.approx(value_ref, abs=1e-12)
