"""The three stages (Sec. 3.1) and the return (Eq. 2.1)."""

import numpy as np
import pytest

from learner import (
    LWRQ,
    QTable,
    demonstrate,
    epsilon_greedy,
    explore,
    mission,
    replay,
    undiscounted_return,
)

REWARD = np.array([0.2, 0.4, 0.6, 0.8, 1.0, 0.8])  # the car-house example, Fig. 2.4


class CarHouse:
    """env_step(action) -> (reward, next_state) of Fig. 2.4 (walls at s1, s6)."""

    def __init__(self, s0: int) -> None:
        self.s = s0

    def __call__(self, a: int) -> tuple[float, int]:
        self.s = int(np.clip(self.s + a - 1, 0, 5))
        return float(REWARD[self.s]), self.s


def test_undiscounted_return_is_eq_2_1() -> None:
    assert undiscounted_return([0.5, -1.0, 2.0]) == 1.5
    assert undiscounted_return([]) == 0.0
    with pytest.raises(ValueError, match="finite"):
        undiscounted_return([1.0, np.nan])


def test_demonstration_replay_settles_and_mission_follows_it() -> None:
    pilot = lambda s: 2 if s < 4 else 1  # noqa: E731  right until the house, then stop
    demo = demonstrate(CarHouse(0), 0, 8, pilot)
    assert [t.a for t in demo.transitions] == [2, 2, 2, 2, 1, 1, 1, 1]
    assert demo.ret == pytest.approx(0.4 + 0.6 + 0.8 + 1.0 + 4 * 1.0)
    table = QTable(6, 3, alpha=0.2, gamma=0.9)
    report = replay(
        table,
        [demo.transitions],
        lambda ts: np.array([table.q[t.s, t.a] for t in ts]),
        tol=1e-6,
        max_passes=500,
    )
    assert report.settled and report.passes < 500
    assert np.max(np.abs(report.history[-1] - report.history[-2])) <= 1e-6
    # along the demonstration the values settle at the fixed point of Eq. (2.7):
    # Q(s5, stop) = 1 / (1 - 0.9) = 10, Q(s4, right) = 1 + 0.9 * 10 = 10 (Fig. 2.4(d))
    assert table.q[4, 1] == pytest.approx(10.0, abs=1e-4)
    assert table.q[3, 2] == pytest.approx(10.0, abs=1e-4)
    run = mission(table, CarHouse(0), 0, 8)
    assert [t.a for t in run.transitions] == [2, 2, 2, 2, 1, 1, 1, 1]
    assert run.ret == pytest.approx(demo.ret)


def test_exploration_is_seeded() -> None:
    runs = []
    for _ in range(2):
        table = QTable(6, 3, alpha=0.2, gamma=0.9)
        ep = explore(table, CarHouse(2), 2, 200, epsilon=0.4, rng=np.random.default_rng(11))
        runs.append(([(t.s, t.a, t.s_next) for t in ep.transitions], table.q.copy()))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    actions = np.array([a for _, a, _ in runs[0][0]])
    assert set(actions.tolist()) == {0, 1, 2}
    with pytest.raises(ValueError, match="epsilon"):
        epsilon_greedy(QTable(2, 2, alpha=0.1, gamma=0.1), 0, 1.1, np.random.default_rng(0))


class Line:
    """A 1-D point: s' = s + a, r = -|s'| (in the spirit of Sec. 3.5.3)."""

    def __init__(self, s0: float) -> None:
        self.s = s0

    def __call__(self, a):
        self.s = float(self.s + float(np.asarray(a).reshape(-1)[0]))
        return -abs(self.s), np.array([self.s])


def test_continuous_stages_with_lwrq() -> None:
    learner = LWRQ(
        1,
        1,
        state_weights=1.0,
        action_weights=1.0,
        h=0.3,
        alpha=0.5,
        gamma=0.9,
        action_low=-0.5,
        action_high=0.5,
        sparsify_distance=0.01,
        capacity=5000,
        selector="quadratic",
    )
    pilot = lambda s: np.array([float(np.clip(-0.25 * s[0], -0.5, 0.5))])  # noqa: E731
    demos = [demonstrate(Line(s0), np.array([s0]), 12, pilot) for s0 in (-2.0, -1.0, 1.0, 2.0)]

    def value_of(ts):
        return learner.predict(np.array([t.s for t in ts]), np.array([t.a for t in ts]))

    report = replay(learner, [d.transitions for d in demos], value_of, tol=1e-3, max_passes=40)
    assert report.history.shape[1] == 48
    # Fig. 4.15: the replayed values settle (the change per pass shrinks)
    change = np.abs(np.diff(report.history, axis=0)).max(axis=1)
    assert change[-1] < 0.1 * change[0]
    ep = explore(learner, Line(1.5), np.array([1.5]), 60, epsilon=0.4, rng=np.random.default_rng(0))
    assert all(-0.5 <= float(t.a[0]) <= 0.5 for t in ep.transitions)
    run = mission(learner, Line(1.5), np.array([1.5]), 12)
    assert len(run.transitions) == 12
    assert np.isfinite(run.ret)
