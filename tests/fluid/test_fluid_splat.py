"""The emitter splat: its sparse path (few points: sums over the touched cells, one scatter)
and its dense path (one bincount over the lattice) give the same bits, on every lattice."""
import numpy as np
import pytest

from usdfire.fluid import sources as src
from usdfire.fluid.grid import FluidGrid
from usdfire.backend import Float, from_numpy


@pytest.mark.parametrize("bc", ["fixed", "periodic"])
def test_sparse_and_dense_splat_are_bit_identical(bc, monkeypatch):
    g = FluidGrid((32, 24, 16), 0.1, (0.0, 0.0, 0.0), bc)
    rng = np.random.default_rng(0)
    n = 200                                  # 1600 corners of 12288 cells: the sparse path
    X = src.to_grid_units(g, rng.uniform(-0.2, 3.5, (n, 3)))   # some outside the box (clamped)
    vals = [from_numpy(Float, rng.normal(size=n)) for _ in range(2)]
    for lattice in (None, 0, 1, 2):
        sparse = [np.array(a) for a in src.splat(g, X, vals, lattice)]
        monkeypatch.setattr(src, "DENSE_SPLAT", 10 ** 9)
        dense = [np.array(a) for a in src.splat(g, X, vals, lattice)]
        monkeypatch.setattr(src, "DENSE_SPLAT", 4)
        for a, b in zip(sparse, dense):
            assert np.array_equal(a, b)
        assert np.abs(sparse[0]).sum() > 0
