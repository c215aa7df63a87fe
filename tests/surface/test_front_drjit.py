"""The Dr.Jit front step (usdfire.surface.front_drjit) against the numpy reference (FrontSolver).

Both solvers start from the same seeds and take the same sub-steps (each its own
max_dt, which must agree too) on a sphere (closed, every crossing), a bumpy plane
with open borders, slope, wind and a varying fuel (pinning, the full speed law, the
fuel interpolation), and two fronts that meet and merge (repairs through the
reference's numpy path). After the steps they hold the same vertices in the same
polyline order: faces, polyline ids and pinned flags equal; positions and
directions within 1e-9 and the stamped arrival field (which vertices were reached,
and when) within 1e-9 s. The tolerance: both are float64 with the same operations,
a few in another order (reductions, fused kernels), which leaves ~1e-14 per step;
a topological decision taken differently (an insertion, a kill) would change the
vertex count or the faces, which are compared exactly.

The same holds on the bench's 100 k-triangle plane through the merging of 25 fronts
(heavy: ~6 s).

The pipeline with a fine lattice (a coarse mesh, whose burnt region is stamped
inside faces from the front after each sub-step) gives the same fronts and the
same lattice with either backend.
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.surface.meshes import fuel_of, grid_plane, ignition_on, seeded_solver
from usdfire.backend import dr
from usdfire.fields.speed import SpeedModel
from usdfire.surface.front import FrontSolver
from usdfire.surface.front_drjit import DrJitFrontSolver, make_front_solver
from usdfire.surface.pipeline import simulate_fuel, vertex_fuel_term
from usdfire.surface.topology import build_topology

TOL = 1e-9    # stage units and seconds: float64 round-off carried over <= 60 steps


def _sphere():
    m = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(m.vertices, float), np.asarray(m.faces)


def _bumpy():
    return grid_plane(40, 2.0, jitter=0.25, height=lambda x, y: 0.05 * np.sin(4 * x) * np.cos(3 * y))


def _case(name):
    plain = SpeedModel(base=0.05)
    if name == "sphere":
        return _sphere(), [np.array([0.0, 0.0, 1.0])], 40, plain, None
    if name == "bumpy":
        P, F = _bumpy()
        wind = lambda x, t: np.broadcast_to([0.4, 0.1 * np.cos(t), 0.0], x.shape)  # noqa: E731
        sm = SpeedModel(base=0.05, wind_factor=0.8, slope_factor=1.5, up=np.array([0.0, 0.3, 0.954]),
                        wind=wind)
        dens = 1.0 + 0.5 * np.sin(3 * P[:, 0])
        return (P, F), [np.array([0.85, -0.2, 0.0])], 40, sm, dens
    return grid_plane(40, 2.0, jitter=0.2), [np.array([-0.15, 0.0, 0.0]), np.array([0.15, 0.0, 0.0])], 60, \
        plain, None


@pytest.mark.parametrize("name", ["sphere", "bumpy", "merging"])
def test_drjit_step_equals_numpy(name):
    (P, F), seeds, steps, speed, dens = _case(name)
    a = seeded_solver(FrontSolver, P, F, seeds, speed, dens)
    b = seeded_solver(DrJitFrontSolver, P, F, seeds, speed, dens)
    for _ in range(steps):
        dta, dtb = a.max_dt(), b.max_dt()
        assert abs(dta - dtb) <= 1e-12 * dta
        a.step(dta)
        b.step(dta)
    assert b.drjit_steps == steps
    assert a.n == b.n and a.repairs == b.repairs and a.vertex_steps == b.vertex_steps
    assert np.array_equal(a.face, b.face) and np.array_equal(a.loop, b.loop)
    assert np.array_equal(a.pinned, b.pinned)
    assert np.abs(a.pos - b.pos).max() <= TOL and np.abs(a.dirv - b.dirv).max() <= TOL
    fin = np.isfinite(a.arrival)
    assert np.array_equal(fin, np.isfinite(b.arrival))
    assert np.abs(a.arrival[fin] - b.arrival[fin]).max() <= TOL
    assert fin.sum() > 50                                        # the fronts stamped ground
    if name == "merging":
        assert a.repairs > 0 and b.fallbacks > 0 and a.loop.max() == 0   # merged into one front
    if name == "bumpy":
        assert a.pinned.any()                                    # the border was reached


def test_pipeline_lattice_same_with_either_backend():
    # a coarse mesh: the burnt region is stamped inside faces from the front (lattice level > 1)
    P, F = grid_plane(6, 2.0, jitter=0.1)
    fuel = fuel_of(P, F)
    ig = ignition_on(P, F, [[0.1, 0.05, 0.0]])
    frames = np.linspace(0.0, 6.0, 4)
    res = [simulate_fuel(fuel, [ig], SpeedModel(base=0.05), frames, front_backend=b) for b in ("numpy", "drjit")]
    assert res[0].lattice.level > 1
    assert res[0].substeps == res[1].substeps > 0
    for fa, fb in zip(res[0].fronts, res[1].fronts):
        assert np.array_equal(fa.counts, fb.counts)
        assert np.abs(fa.points - fb.points).max(initial=0.0) <= TOL
    la, lb = res[0].lattice.values, res[1].lattice.values
    assert np.array_equal(np.isfinite(la), np.isfinite(lb)) and np.isfinite(la).any()
    assert np.abs(la[np.isfinite(la)] - lb[np.isfinite(lb)]).max() <= TOL


def test_backend_choice():
    P, F = grid_plane(6, 2.0)
    topo = build_topology(P, F)
    fv = vertex_fuel_term(fuel_of(P, F))
    assert type(make_front_solver(topo, fv, SpeedModel(base=0.05))) is FrontSolver      # small mesh
    assert type(make_front_solver(topo, fv, SpeedModel(base=0.05), backend="drjit")) is DrJitFrontSolver
    with pytest.raises(ValueError, match="backend 'cuda'"):
        make_front_solver(topo, fv, SpeedModel(base=0.05), backend="cuda")


def test_state_upload_compiles_nothing():
    # The LLVM backend specialises a kernel on its inputs' alignment: state arrays built
    # straight from numpy buffers (aligned anyhow) would compile the step's kernels again
    # after an upload, so every run and every repair would pay ~80 ms. Rounds of
    # numpy -> Dr.Jit hand-overs, from buffers shifted by 8 bytes each round, must find
    # every kernel of the steps after them in the kernel cache.
    P, F = grid_plane(30, 2.0, jitter=0.2)
    b = seeded_solver(DrJitFrontSolver, P, F, [np.array([0.0, 0.0, 0.0])], SpeedModel(base=0.05))
    for _ in range(3):
        b.step(b.max_dt())                   # compiles the step's kernels once
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        missed = 0
        for r in range(4):
            for name in ("pos", "dirv", "arrival"):
                a = np.asarray(getattr(b, name))              # hands the state to numpy
                buf = np.zeros(a.size + 1)[r % 2:r % 2 + a.size].reshape(a.shape)
                buf[...] = a
                setattr(b, name, buf)
            dr.kernel_history()
            b.step(b.max_dt())
            missed += sum(1 for e in dr.kernel_history()
                          if e.get("type") == dr.KernelType.JIT and not e.get("cache_hit"))
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert b.fallbacks == 0 and missed == 0


@pytest.mark.heavy
def test_drjit_step_equals_numpy_on_the_bench_plane():
    # the bench's surface: a gently bumpy plane of 100 k triangles, 5 x 5 fronts grown
    # until they have merged into one (repairs through the reference's path)
    P, F = grid_plane(224, 1.0, height=lambda x, y: 0.02 * np.sin(6 * (x + 0.5)) * np.cos(5 * (y + 0.5)))
    c = (np.arange(5) + 0.5) / 5 - 0.5
    seeds = [np.array([x, y, 0.0]) for x in c for y in c]
    speed = SpeedModel(base=0.05)
    a = seeded_solver(FrontSolver, P, F, seeds, speed)
    b = seeded_solver(DrJitFrontSolver, P, F, seeds, speed)
    while a.t < 2.2:                         # radius 0.11 > half the seed spacing: merged
        dt = a.max_dt()
        assert abs(b.max_dt() - dt) <= 1e-12 * dt
        a.step(dt)
        b.step(dt)
    assert a.repairs >= 5 and a.repairs == b.repairs and b.drjit_steps > 50
    assert a.n == b.n and np.array_equal(a.face, b.face) and np.array_equal(a.loop, b.loop)
    assert np.abs(a.pos - b.pos).max() <= TOL
    fin = np.isfinite(a.arrival)
    assert np.array_equal(fin, np.isfinite(b.arrival))
    assert np.abs(a.arrival[fin] - b.arrival[fin]).max() <= TOL
