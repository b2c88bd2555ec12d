"""Action selection (Sec. 3.2) on known functions."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from learner.selection import (
    compass_search,
    convex_hull_2d,
    lattice,
    nelder_mead,
    quadratic_1d,
    quadratic_2d,
    ring_offsets,
)

LOW2, HIGH2 = np.array([-1.0, -1.0]), np.array([1.0, 1.0])


def concave_2d(a):
    # maximum 2.0 at (0.3, -0.2); Hessian [[-2, 0.5], [0.5, -1]] negative definite
    x, y = a[:, 0] - 0.3, a[:, 1] + 0.2
    return 2.0 - x * x - 0.5 * y * y + 0.5 * x * y


def test_quadratic_1d_hits_the_vertex_of_a_parabola() -> None:
    q_of = lambda a: 1.0 - (a[:, 0] - 0.25) ** 2  # noqa: E731
    nb = np.array([[-0.5], [0.0], [0.1], [0.6], [0.9]])
    a, value = quadratic_1d(q_of, nb, np.array([-1.0]), np.array([1.0]))
    # Eq. (3.7) on an exact parabola: a_opt = -c1 / (2 c2) = 0.25, rounding only
    assert a[0] == pytest.approx(0.25, abs=1e-12)
    assert value == pytest.approx(1.0, abs=1e-12)


def test_quadratic_1d_outside_the_range_takes_an_extended_bound() -> None:
    q_of = lambda a: -((a[:, 0] - 2.0) ** 2)  # noqa: E731
    nb = np.array([[0.0], [0.2], [0.5]])
    a, _ = quadratic_1d(q_of, nb, np.array([-1.0]), np.array([1.0]))
    # Eqs. (3.8), (3.12): a_high = 0.5 + 0.2 * 0.5 = 0.6
    assert a[0] == pytest.approx(0.6, abs=1e-12)


def test_quadratic_2d_hits_the_stationary_point() -> None:
    rng = np.random.default_rng(0)
    nb = rng.uniform(-0.6, 0.8, (10, 2))
    a, value = quadratic_2d(concave_2d, nb, LOW2, HIGH2)
    # Eq. (3.15) on an exact quadratic, inside the hull: the maximiser itself
    np.testing.assert_allclose(a, [0.3, -0.2], atol=1e-9)
    assert value == pytest.approx(2.0, abs=1e-12)


def test_quadratic_2d_outside_the_hull_searches_its_edges() -> None:
    corners = np.array([[-0.9, -0.9], [-0.5, -0.9], [-0.5, -0.5], [-0.9, -0.5]])
    nb = np.concatenate([corners, np.random.default_rng(2).uniform(-0.85, -0.55, (6, 2))])
    a, value = quadratic_2d(concave_2d, nb, LOW2, HIGH2)
    # the maximiser (0.3, -0.2) is outside the hull extended by 20 %, which
    # spans [-0.94, -0.46]^2: the best point is on its boundary, and no
    # neighbour or hull point beats it
    assert np.all(a >= -0.94 - 1e-12) and np.all(a <= -0.46 + 1e-12)
    assert np.isclose(a, -0.46).any()
    ext = np.stack(np.meshgrid(np.linspace(-0.94, -0.46, 97), np.linspace(-0.94, -0.46, 97)), -1)
    assert value >= concave_2d(ext.reshape(-1, 2)).max() - 1e-3


def test_convex_hull_matches_scipy() -> None:
    pts = np.random.default_rng(1).normal(size=(40, 2))
    ours = convex_hull_2d(pts)
    ref = pts[ConvexHull(pts).vertices]  # qhull, counter-clockwise
    assert {tuple(p) for p in ours} == {tuple(p) for p in ref}
    edges = np.roll(ours, -1, axis=0) - ours
    cross = (
        edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
        - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    )
    assert np.all(cross > 0)  # counter-clockwise


def test_nelder_mead_finds_the_maximum_of_a_concave_q() -> None:
    starts = np.array([[-0.8, 0.7], [0.9, 0.9]])
    calls = []

    def q_of(a):
        calls.append(len(a))
        return concave_2d(a)

    a, value = nelder_mead(q_of, starts, LOW2, HIGH2, max_iter=200, xtol=1e-6, ftol=1e-12)
    np.testing.assert_allclose(a, [0.3, -0.2], atol=1e-4)
    assert value == pytest.approx(2.0, abs=1e-8)
    # batched: one call per iteration (4 trial points) plus the starts and the simplex
    assert max(calls) <= 4 and len(calls) <= 2 + 200 * 2


def test_nelder_mead_respects_the_limits() -> None:
    q_of = lambda a: a[:, 0] + 2 * a[:, 1]  # noqa: E731  increasing: maximum at the corner
    a, value = nelder_mead(q_of, np.array([[0.0, 0.0]]), LOW2, HIGH2, max_iter=200)
    np.testing.assert_allclose(a, [1.0, 1.0], atol=1e-2)
    assert np.all(a <= 1.0) and value <= 3.0


def test_lattice() -> None:
    grid = lattice(LOW2, HIGH2)
    assert grid.shape == (49, 2) and {tuple(p) for p in grid} >= {(-1.0, -1.0), (0.0, 0.0)}
    assert lattice(LOW2[:1], HIGH2[:1]).shape == (7, 1)
    assert lattice(-np.ones(3), np.ones(3)).shape == (27, 3)
    big = lattice(-np.ones(6), np.ones(6))
    assert big.shape == (13, 6) and np.all(np.abs(big) <= 0.5)


def test_ring_offsets() -> None:
    low, high = np.array([-1.0, 0.0]), np.array([1.0, 4.0])
    off = ring_offsets(low, high, (0.1, 0.2))
    assert off.shape == (17, 2)
    np.testing.assert_array_equal(off[0], [0.0, 0.0])  # the action itself first
    # 8 unit directions x r (high - low): (0.2 cos t, 0.4 sin t) for r = 0.1
    unit = off[1:9] / (0.1 * (high - low))
    np.testing.assert_allclose(np.linalg.norm(unit, axis=1), 1.0, rtol=1e-12)
    assert len({tuple(np.round(u, 9)) for u in unit}) == 8
    np.testing.assert_allclose(off[9:], 2 * off[1:9], rtol=1e-12)
    assert ring_offsets(-np.ones(5), np.ones(5), (0.1,)).shape == (11, 5)  # 2A axis points


def test_nelder_mead_stops_on_a_plateau() -> None:
    calls = []

    def q_of(a):
        calls.append(len(a))
        return np.full(len(a), 0.5)  # one nearest-neighbour plateau (Fig. 3.6)

    starts = np.array([[0.2, 0.1], [-0.3, 0.4]])
    a, value = nelder_mead(q_of, starts, LOW2, HIGH2)
    # the starts and the simplex are evaluated, then the flat simplex stops it
    assert calls == [2, 2] and value == 0.5
    np.testing.assert_array_equal(a, starts[0])


def test_compass_search_moves_to_better_actions_and_halves_its_step() -> None:
    """Q = -|a - (0.3, 0)|^2 from a = (0, 0), axis offsets 0.2: round 1 moves to
    (0.2, 0) (Q -0.01), round 2 finds nothing better (0.4: -0.01 is not more),
    round 3 with offsets 0.1 moves to (0.3, 0), Q = 0 (hand-worked)."""

    def q_of(a: np.ndarray) -> np.ndarray:
        return -np.sum((a - np.array([0.3, 0.0])) ** 2, axis=1)

    offsets = 0.2 * np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    a, value = compass_search(q_of, np.zeros(2), -0.09, LOW2, HIGH2, offsets, 3)
    np.testing.assert_allclose(a, [0.3, 0.0], rtol=0, atol=1e-15)
    assert value == pytest.approx(0.0, abs=1e-15)
    a, value = compass_search(q_of, np.zeros(2), -0.09, LOW2, HIGH2, offsets, 1)
    np.testing.assert_allclose(a, [0.2, 0.0], rtol=0, atol=1e-15)
    assert value == pytest.approx(-0.01, abs=1e-15)
