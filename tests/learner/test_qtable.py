"""Tabular Q-learning (Eq. 2.7) on the car-house example of Fig. 2.4."""

import numpy as np
import pytest

from learner import QTable, epsilon_greedy

# Fig. 2.4(d), rows left / stop / right, columns s1..s6 (printed to 4 decimals).
FIG_2_4_D = np.array(
    [
        [8.1902, 8.1902, 8.8780, 9.4200, 9.8000, 10.0000],
        [8.1902, 8.8780, 9.4200, 9.8000, 10.0000, 9.8000],
        [8.8780, 9.4200, 9.8000, 10.0000, 9.8000, 9.8000],
    ]
)
# Reward of the block entered, read off Fig. 2.4: +0.6 for entering s3
# (Fig. 2.4(c)); the rest follow from the fixed point of (d), e.g.
# Q(s5, stop) = 1.0 + 0.9 * 10 = 10 gives r(s5) = 1.0.
REWARD = np.array([0.2, 0.4, 0.6, 0.8, 1.0, 0.8])
LEFT, STOP, RIGHT = 0, 1, 2


def car_step(s: int, a: int) -> tuple[float, int]:
    """The car moves one block (walls at s1 and s6) and earns the new block's reward."""
    s_next = int(np.clip(s + (a - 1), 0, 5))
    return float(REWARD[s_next]), s_next


def test_first_update_is_fig_2_4_c() -> None:
    # Fig. 2.4(c): Q[s2, right] <- 0 + 0.2 (0.6 + 0.9 * 0 - 0) = 0.12
    table = QTable(6, 3, alpha=0.2, gamma=0.9)
    r, s_next = car_step(1, RIGHT)
    assert (r, s_next) == (0.6, 2)
    assert table.update(1, RIGHT, r, s_next) == pytest.approx(0.12, abs=1e-15)
    assert np.count_nonzero(table.q) == 1


def test_car_house_converges_to_fig_2_4_d() -> None:
    table = QTable(6, 3, alpha=0.2, gamma=0.9)
    rng = np.random.default_rng(0)
    for _ in range(2000):  # episodes of 10 moves from a random block
        s = int(rng.integers(6))
        for _ in range(10):
            a = epsilon_greedy(table, s, 0.5, rng)
            r, s_next = car_step(s, a)
            table.update(s, a, r, s_next)
            s = s_next
    # the figure prints 4 decimals: 5e-5 rounding; the fixed point is reached
    # to well below that after 20 000 moves
    np.testing.assert_allclose(table.q.T, FIG_2_4_D, atol=1e-4)
    # greedy policy drives the car to the house (s5) and keeps it there
    assert [table.best_action(s) for s in range(6)] == [RIGHT] * 4 + [STOP, LEFT]


def test_epsilon_greedy_is_seeded() -> None:
    table = QTable(4, 5, alpha=0.5, gamma=0.5)
    a = [epsilon_greedy(table, 0, 0.7, np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(1)
    picks = [epsilon_greedy(table, 0, 1.0, rng) for _ in range(2000)]
    # epsilon = 1: uniform over 5 actions, each ~400 +- 4 sigma (sigma ~ 18)
    assert np.all(np.abs(np.bincount(picks, minlength=5) - 400) < 80)
    assert epsilon_greedy(table, 0, 0.0, rng) == 0


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda t: t.update(6, 0, 1.0, 0), "s=6"),
        (lambda t: t.update(0, -1, 1.0, 0), "a=-1"),
        (lambda t: t.update(0, 0, float("nan"), 0), "reward"),
        (lambda t: t.update(0, 0, 1.0, 1.5), "s_next"),
        (lambda t: epsilon_greedy(t, 0, 1.5, np.random.default_rng(0)), "epsilon"),
    ],
)
def test_bad_input_names_the_problem(call, message) -> None:
    table = QTable(6, 3, alpha=0.2, gamma=0.9)
    with pytest.raises((ValueError, TypeError), match=message):
        call(table)
    assert not table.q.any()


def test_bad_rates() -> None:
    with pytest.raises(ValueError, match="alpha"):
        QTable(2, 2, alpha=1.5, gamma=0.9)
    with pytest.raises(ValueError, match="gamma"):
        QTable(2, 2, alpha=0.5, gamma=-0.1)
