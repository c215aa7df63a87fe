"""The arrival lattice (usdfire.fields.arrival) and its stamping from fronts
(usdfire.surface.burnt_region) against closed forms."""
from __future__ import annotations

import numpy as np

from usdfire.fields.arrival import (ArrivalLattice, choose_level, lattice_bary, node_count,
                                    node_index)
from usdfire.surface.burnt_region import LatticeStamper

TRI = np.array([[0, 1, 2]])
P = np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 2, 0]])


def _bary(n, seed=0):
    r = np.random.default_rng(seed).random((n, 2))
    s = np.sqrt(r[:, 0])
    return np.stack([1 - s, s * (1 - r[:, 1]), s * r[:, 1]], 1)


def test_node_order_and_corners():
    for L in (1, 2, 5, 16):
        B = lattice_bary(L)
        assert len(B) == node_count(L)
        ij = np.rint(B[:, 1:] * L).astype(int)
        assert np.array_equal(node_index(L, ij[:, 0], ij[:, 1]), np.arange(len(B)))
        assert np.allclose(B[0], [1, 0, 0]) and np.allclose(B[-1], [0, 1, 0]) and np.allclose(B[L], [0, 0, 1])


def test_linear_field_is_exact_and_inf_is_conservative():
    """A linear arrival is reproduced to round-off at any point (linear on each
    sub-triangle); a sub-triangle with an inf node is inf inside."""
    f = lambda x: 3.0 + 0.7 * x[:, 0] - 0.2 * x[:, 1]    # noqa: E731
    for L in (1, 3, 8):
        lat = ArrivalLattice(L, f(lattice_bary(L) @ P)[None, :])
        b = _bary(500)
        assert np.allclose(lat.at(np.zeros(500, int), b), f(b @ P), atol=1e-12)
    lat = ArrivalLattice.from_vertices(TRI, np.array([0.0, 1.0, np.inf]), level=4)
    assert np.isinf(lat.values[0, 4])                    # corner 2
    assert np.isfinite(lat.values[0, 0]) and np.isinf(lat.at([0], [[0.1, 0.1, 0.8]]))[0]


def test_choose_level():
    assert choose_level(P, TRI) == 16                    # one face: the finest level
    x = np.linspace(0, 1, 101)
    X, Y = np.meshgrid(x, x)
    pts = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    idx = np.arange(101 * 101).reshape(101, 101)
    a, b, c = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    assert choose_level(pts, np.c_[a, b, c]) == 1       # edges 0.014 < diagonal/64 = 0.022


def test_stamped_circle_is_a_cone():
    """A circle of radius R(t) = s t around c stamped on one big triangle gives the
    cone T = |x - c| / s at the nodes it passed (the planar extrapolation is exact
    for a circle growing from its centre), to round-off."""
    L, s, c = 8, 0.5, np.array([0.6, 0.6, 0.0])
    st = LatticeStamper(TRI, P, np.full((1, 3), -1), L)
    st.seed(0, c, 0.01, 0.0, s)
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    nrm = np.c_[np.cos(th), np.sin(th), np.zeros(64)]
    for t in np.linspace(0.1, 1.0, 10):
        st.stamp(t, c + s * t * nrm, np.zeros(64, int), nrm, np.full(64, s))
    x = lattice_bary(L) @ P
    r = np.linalg.norm(x - c, axis=1)
    got = st.values[0]
    done = np.isfinite(got)
    assert done.sum() > 10 and np.all(r[done] <= s * 1.0 + 1e-9)
    # nearest polygon vertex vs the true circle: the 64-gon's sagitta, R (1 - cos(pi/64))
    assert np.allclose(got[done], r[done] / s, atol=0.5 * (1 - np.cos(np.pi / 64)) / s + 1e-9)
