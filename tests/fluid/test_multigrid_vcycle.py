"""The fused V-cycle kernels against the cycle composed from the plain operators.

The reference builds the same cycle from :func:`linsolve.jacobi_sweep` and
:func:`linsolve.neg_laplacian` (the unfused kernels) with numpy restriction
(sum of the 8 children × 1/2), injection and the coarse pseudo-inverse; the
fused one folds the first sweep, the residual into the restriction and the
prolongation into the first post-sweep. Both are float32 with different
summation orders: agreement to 1e-5 of max|z| is round-off (the cycle is a
contraction, errors do not grow).
"""
from __future__ import annotations

import numpy as np
import pytest

from usdfire.backend import Float, dr, from_numpy
from usdfire.fluid import multigrid as mg
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.linsolve import jacobi_sweep, neg_laplacian


def _reference(grids, b, level=0):
    g = grids[level]
    if level == len(grids) - 1:
        A = mg.coarse_matrix(g)
        return from_numpy(Float, np.linalg.pinv(A, hermitian=True) @ np.array(b, dtype=np.float64))
    w = mg.OMEGA
    x = dr.zeros(Float, g.n)
    for _ in range(2):
        x = (1 - w) * x + w * jacobi_sweep(g, x, b)
    r = np.array(b - neg_laplacian(g, x, None)).reshape(g.shape)
    nx, ny, nz = g.shape
    rc = 0.5 * r.reshape(nx // 2, 2, ny // 2, 2, nz // 2, 2).sum(axis=(1, 3, 5))
    e = np.array(_reference(grids, from_numpy(Float, rc), level + 1)).reshape(rc.shape)
    x = x + from_numpy(Float, np.repeat(np.repeat(np.repeat(e, 2, 0), 2, 1), 2, 2))
    for _ in range(2):
        x = (1 - w) * x + w * jacobi_sweep(g, x, b)
    return x


@pytest.mark.parametrize("bc", ["fixed", "periodic"])
@pytest.mark.parametrize("shape", [(16, 16, 8), (32, 16, 16)])
def test_fused_vcycle_equals_composed_reference(bc, shape):
    g = FluidGrid(shape, 0.1, (0.0, 0.0, 0.0), bc)
    rng = np.random.default_rng(3)
    b = rng.standard_normal(g.n).astype(np.float32)
    b -= b.mean()
    V = mg.VCycle(g)
    assert V.grids[-1].n <= mg.DENSE_MAX and len(V.grids) >= 2
    z = np.array(V(Float(b)))
    ref = np.array(_reference(V.grids, Float(b)))
    assert np.abs(z - ref).max() <= 1e-5 * np.abs(ref).max()


def test_vcycle_is_symmetric():
    # PCG needs a symmetric preconditioner: <V a, b> = <a, V b> to float32 round-off
    g = FluidGrid((16, 16, 16), 0.1, (0.0, 0.0, 0.0), "fixed")
    rng = np.random.default_rng(5)
    a, b = (rng.standard_normal(g.n).astype(np.float32) for _ in range(2))
    V = mg.VCycle(g)
    va, vb = np.array(V(Float(a))), np.array(V(Float(b)))
    assert abs(va @ b - a @ vb) <= 1e-5 * abs(va @ b)
