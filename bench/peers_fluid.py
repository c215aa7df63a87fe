"""Stable-fluids smoke step: usdfire.fluid vs PhiFlow (numpy backend) vs Taichi (CPU), side by side.

The same problem on every side, in one process:

* unit box, n³ cells (h = 1/n), closed free-slip walls, up = +y;
* smoke density 1 and temperature ambient + 100 K inside a ball of radius 0.1
  at (0.5, 0.2, 0.5); buoyancy β = 1 unit/s² per K along +y; dt = 0.01 s;
* one step = buoyancy force, first-order semi-Lagrangian self-advection of the
  face velocities (Euler backtrace, trilinear), pressure projection with
  exactly ``CG_ITERS`` conjugate-gradient iterations (warm-started from the
  previous pressure), then semi-Lagrangian advection of smoke and temperature.

A fixed CG iteration count makes the work identical: the tools define their
tolerances differently (usdfire: ‖r‖₂/‖b‖₂; PhiFlow: per-cell max-norm), so a
tolerance-driven solve would compare convergence criteria, not speed.
Also timed alone: the advection part (3 face components + 2 scalars).

PhiFlow 3.4's numpy backend overflows int32 when building the 64³ Poisson
matrix (``NumPyBackend.ravel_multi_index`` casts the int64 linear index back
to int32); :func:`_patch_phiflow` keeps that index int64 (a bug fix that
changes no arithmetic) and is recorded in the notes.

Rows carry ``group`` (which comparison), ``tool`` and ``peer_of`` so that the
harness can print ratio = peer time / usdfire time.
"""

import time
import warnings

import numpy as np

from bench.common import PeakMemory, dr_sync, skipped_row, time_left, timeit_stats

CG_ITERS = 96
DT = 0.01
BETA = 1.0
AMBIENT = 293.0
HOT = 100.0


def _blob(n: int) -> np.ndarray:
    x = (np.arange(n) + 0.5) / n
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    return (((X - 0.5) ** 2 + (Y - 0.2) ** 2 + (Z - 0.5) ** 2) < 0.1 ** 2).astype(np.float32)


# --------------------------------------------------------------------------- usdfire
class Usdfire:
    """usdfire's step with plain CG: the same algorithm and iteration count as Taichi's."""
    name = "usdfire"
    multigrid = False

    def __init__(self, n: int, cg_iters: int = CG_ITERS):
        from usdfire.fluid.grid import FluidGrid
        from usdfire.fluid.solver import FluidParams, FluidSolver
        self.grid = FluidGrid(shape=(n, n, n), h=1.0 / n, lo=(0.0, 0.0, 0.0), boundary="fixed")
        params = FluidParams(viscosity=0.0, buoyancy=BETA, cooling=0.0, ambient=AMBIENT,
                             gravity=(0.0, -9.81, 0.0), scheme="semi-lagrangian", trace="euler",
                             pressure_tol=0.0, pressure_max_iter=cg_iters,
                             pressure_multigrid=self.multigrid)
        self.solver = FluidSolver(self.grid, params)
        b = _blob(n)
        self.solver.set_scalars(density=b, temperature=AMBIENT + HOT * b)
        self.iters = 0

    def step(self):
        st = self.solver.step(DT)
        self.iters = st.pressure_iterations
        dr_sync()

    def advect(self):
        from usdfire.backend import dr
        from usdfire.fluid import advect as adv
        s, g = self.solver, self.grid
        u = adv.advect_velocity(g, s.u, DT, "semi-lagrangian", "euler")
        d = adv.advect_scalar(g, s.density, s.u, DT, "semi-lagrangian", "euler")
        t = adv.advect_scalar(g, s.temperature, s.u, DT, "semi-lagrangian", "euler")
        dr.eval(u, d, t)
        dr_sync()


class UsdfireMG(Usdfire):
    """usdfire's default solver: CG preconditioned by a multigrid V-cycle, ``CG_ITERS`` iterations
    (far more converged than plain CG after as many; a separate comparison)."""
    name = "usdfire"
    multigrid = True


# --------------------------------------------------------------------------- taichi
_TI = {}


def _taichi():
    """Import and initialise Taichi once (CPU, or CUDA when usdfire runs on CUDA)."""
    if "ti" not in _TI:
        import taichi as ti
        from usdfire.backend import BACKEND
        ti.init(arch=ti.cuda if BACKEND == "cuda" else ti.cpu, default_fp=ti.f32,
                log_level=ti.WARN, offline_cache=True)
        _TI["ti"] = ti
        _TI["k"] = _taichi_kernels(ti)
    return _TI["ti"], _TI["k"]


def _taichi_kernels(ti):
    """Taichi kernels of the MAC-grid smoke step (same layout as usdfire.fluid.grid)."""

    @ti.func
    def sample(f: ti.template(), ox: ti.f32, oy: ti.f32, oz: ti.f32, p: ti.math.vec3) -> ti.f32:
        n = ti.Vector(f.shape)
        q = ti.Vector([p[0] - ox, p[1] - oy, p[2] - oz])
        q = ti.math.clamp(q, 0.0, ti.cast(n - 1, ti.f32))
        b = ti.min(ti.cast(ti.floor(q), ti.i32), n - 2)
        w = q - ti.cast(b, ti.f32)
        r = 0.0
        for di, dj, dk in ti.static(ti.ndrange(2, 2, 2)):
            wt = (w[0] if di else 1 - w[0]) * (w[1] if dj else 1 - w[1]) * (w[2] if dk else 1 - w[2])
            r += wt * f[b[0] + di, b[1] + dj, b[2] + dk]
        return r

    @ti.func
    def vel(u: ti.template(), v: ti.template(), w: ti.template(), p: ti.math.vec3) -> ti.math.vec3:
        return ti.Vector([sample(u, 0.0, 0.5, 0.5, p), sample(v, 0.5, 0.0, 0.5, p),
                          sample(w, 0.5, 0.5, 0.0, p)])

    @ti.kernel
    def buoyancy(v: ti.template(), T: ti.template(), dt: ti.f32, beta: ti.f32, amb: ti.f32):
        for i, j, k in v:
            if j > 0:
                v[i, j, k] += dt * beta * (0.5 * (T[i, j - 1, k] + T[i, j, k]) - amb)

    @ti.kernel
    def advect(q: ti.template(), out: ti.template(), u: ti.template(), v: ti.template(),
               w: ti.template(), ox: ti.f32, oy: ti.f32, oz: ti.f32, axis: ti.i32, dt_h: ti.f32):
        for i, j, k in q:
            x = ti.Vector([i + ox, j + oy, k + oz])
            p = x - dt_h * vel(u, v, w, x)
            r = sample(q, ox, oy, oz, p)
            if axis >= 0:  # wall faces of a velocity component stay 0
                if ti.Vector([i, j, k])[axis] == 0:
                    r = 0.0
            out[i, j, k] = r

    @ti.kernel
    def divergence(u: ti.template(), v: ti.template(), w: ti.template(), d: ti.template(), inv_h: ti.f32):
        nx, ny, nz = d.shape
        for i, j, k in d:
            up = u[i + 1, j, k] if i + 1 < nx else 0.0
            vp = v[i, j + 1, k] if j + 1 < ny else 0.0
            wp = w[i, j, k + 1] if k + 1 < nz else 0.0
            d[i, j, k] = (up - u[i, j, k] + vp - v[i, j, k] + wp - w[i, j, k]) * inv_h

    @ti.kernel
    def neg_laplacian(x: ti.template(), ax: ti.template()):
        nx, ny, nz = x.shape
        for i, j, k in x:
            c = x[i, j, k]
            acc = 0.0
            if i > 0:
                acc += c - x[i - 1, j, k]
            if i + 1 < nx:
                acc += c - x[i + 1, j, k]
            if j > 0:
                acc += c - x[i, j - 1, k]
            if j + 1 < ny:
                acc += c - x[i, j + 1, k]
            if k > 0:
                acc += c - x[i, j, k - 1]
            if k + 1 < nz:
                acc += c - x[i, j, k + 1]
            ax[i, j, k] = acc

    @ti.kernel
    def scale_into(src: ti.template(), dst: ti.template(), s: ti.f32):
        for I in ti.grouped(src):
            dst[I] = s * src[I]

    @ti.kernel
    def subtract_gradient(u: ti.template(), v: ti.template(), w: ti.template(), q: ti.template(),
                          inv_h: ti.f32):
        for i, j, k in q:
            if i > 0:
                u[i, j, k] -= (q[i, j, k] - q[i - 1, j, k]) * inv_h
            if j > 0:
                v[i, j, k] -= (q[i, j, k] - q[i, j - 1, k]) * inv_h
            if k > 0:
                w[i, j, k] -= (q[i, j, k] - q[i, j, k - 1]) * inv_h

    return dict(buoyancy=buoyancy, advect=advect, divergence=divergence, neg_laplacian=neg_laplacian,
                scale_into=scale_into, subtract_gradient=subtract_gradient)


class Taichi:
    name = "taichi"

    def __init__(self, n: int):
        ti, k = _taichi()
        from taichi.linalg import LinearOperator, MatrixFreeCG
        self.ti, self.k, self.n, self.h = ti, k, n, 1.0 / n
        self._cg, self._op = MatrixFreeCG, LinearOperator(k["neg_laplacian"])
        sh = (n, n, n)
        f = lambda: ti.field(ti.f32, shape=sh)  # noqa: E731
        self.u, self.v, self.w = f(), f(), f()
        self.u2, self.v2, self.w2 = f(), f(), f()
        self.d, self.T, self.d2, self.T2 = f(), f(), f(), f()
        self.div, self.b, self.q = f(), f(), f()
        blob = _blob(n)
        self.d.from_numpy(blob)
        self.T.from_numpy(AMBIENT + HOT * blob)
        self.iters = CG_ITERS

    def _advect_all(self):
        k, s = self.k, DT / self.h
        k["advect"](self.u, self.u2, self.u, self.v, self.w, 0.0, 0.5, 0.5, 0, s)
        k["advect"](self.v, self.v2, self.u, self.v, self.w, 0.5, 0.0, 0.5, 1, s)
        k["advect"](self.w, self.w2, self.u, self.v, self.w, 0.5, 0.5, 0.0, 2, s)

    def _advect_scalars(self):
        k, s = self.k, DT / self.h
        k["advect"](self.d, self.d2, self.u, self.v, self.w, 0.5, 0.5, 0.5, -1, s)
        k["advect"](self.T, self.T2, self.u, self.v, self.w, 0.5, 0.5, 0.5, -1, s)

    def step(self):
        k = self.k
        k["buoyancy"](self.v, self.T, DT, BETA, AMBIENT)
        self._advect_all()
        self.u, self.u2, self.v, self.v2, self.w, self.w2 = self.u2, self.u, self.v2, self.v, self.w2, self.w
        k["divergence"](self.u, self.v, self.w, self.div, 1.0 / self.h)
        k["scale_into"](self.div, self.b, -self.h * self.h)      # h²(−∇²) q = −h² div
        self._cg(self._op, self.b, self.q, tol=0.0, maxiter=CG_ITERS, quiet=True)
        k["subtract_gradient"](self.u, self.v, self.w, self.q, 1.0 / self.h)
        self._advect_scalars()
        self.d, self.d2, self.T, self.T2 = self.d2, self.d, self.T2, self.T
        self.ti.sync()

    def advect(self):
        self._advect_all()
        self._advect_scalars()
        self.ti.sync()


# --------------------------------------------------------------------------- phiflow
def _patch_phiflow() -> bool:
    """Keep phiml's numpy ``ravel_multi_index`` in int64 when the index space exceeds int32."""
    from phiml.backend._numpy_backend import NumPyBackend
    if getattr(NumPyBackend, "_usdfire_patched", False):
        return True

    def ravel_multi_index(self, multi_index, shape, mode="undefined"):
        mode = mode if isinstance(mode, int) else {"undefined": "raise", "periodic": "wrap", "clamp": "clip"}[mode]
        idx_first = np.transpose(multi_index, (-1,) + tuple(range(self.ndims(multi_index) - 1)))
        result = np.ravel_multi_index(idx_first, shape, mode="wrap" if isinstance(mode, int) else mode)
        if int(np.prod([int(s) for s in shape], dtype=np.float64)) < 2 ** 31:
            result = result.astype(multi_index.dtype)
        if isinstance(mode, int):
            outside = self.any((multi_index < 0) | (multi_index >= shape), -1)
            result = self.where(outside, mode, result)
        return result

    NumPyBackend.ravel_multi_index = ravel_multi_index
    NumPyBackend._usdfire_patched = True
    return True


class PhiFlow:
    name = "phiflow-numpy"

    def __init__(self, n: int):
        warnings.filterwarnings("ignore")
        _patch_phiflow()
        from phi import flow as pf
        from phiml import math as pm
        self.pf, self.pm = pf, pm
        bounds = pf.Box(x=1, y=1, z=1)
        self.v = pf.StaggeredGrid(0, pf.extrapolation.ZERO, x=n, y=n, z=n, bounds=bounds)
        ball = pf.Sphere(center=pf.vec(x=0.5, y=0.2, z=0.5), radius=0.1)
        self.s = pf.CenteredGrid(ball, pf.extrapolation.BOUNDARY, x=n, y=n, z=n, bounds=bounds)
        self.T = pf.CenteredGrid(ball, pf.extrapolation.BOUNDARY, x=n, y=n, z=n, bounds=bounds) * HOT + AMBIENT
        self.p = None
        self.iters = 0

    def step(self):
        pf, pm = self.pf, self.pm
        buoy = pf.resample((self.T - AMBIENT) * pf.vec(x=0, y=BETA, z=0), to=self.v)
        v = self.v + DT * buoy
        v = pf.advect.semi_lagrangian(v, v, DT)
        solve = pf.Solve("CG", 0, 0, max_iterations=CG_ITERS, x0=self.p, suppress=[pm.NotConverged])
        with pm.SolveTape() as tape:
            v, self.p = pf.fluid.make_incompressible(v, (), solve)
        self.iters = int(np.max(tape[0].iterations.numpy())) if len(tape) else -1
        self.s = pf.advect.semi_lagrangian(self.s, v, DT)
        self.T = pf.advect.semi_lagrangian(self.T, v, DT)
        self.v = v

    def advect(self):
        pf = self.pf
        v = pf.advect.semi_lagrangian(self.v, self.v, DT)
        s = pf.advect.semi_lagrangian(self.s, self.v, DT)
        T = pf.advect.semi_lagrangian(self.T, self.v, DT)
        return v, s, T          # numpy backend: eager, the work is done on return


# --------------------------------------------------------------------------- driver
def _measure(tool_cls, n: int, warmup: int, repeat: int, prep_steps: int) -> list[dict]:
    """One tool at one size: the full step, then the advection part alone (same state)."""
    rows = []
    t0 = time.perf_counter()
    with PeakMemory() as pm:
        tool = tool_cls(n)
        for _ in range(prep_steps):       # a moving flow, so advection and projection do real work
            tool.step()
        setup = time.perf_counter() - t0
        st = timeit_stats(tool.step, warmup=warmup, repeat=repeat)
    mem = pm.delta_mb
    sa = timeit_stats(tool.advect, warmup=1, repeat=max(repeat, 2))
    cells = n ** 3
    for what, s in (("step", st), ("advect", sa)):
        rows.append({
            "kernel": (f"smoke step (SL advect + buoyancy + {CG_ITERS} CG iters)" if what == "step"
                       else "SL advection (3 face comps + 2 scalars)"),
            "size": f"{n}^3",
            "throughput": cells / s["median"] / 1e6,
            "unit": "Mcell/s",
            "seconds": s["median"],
            "spread": s["spread"],
            "repeat": len(s["times"]),
            "peak_mem_mb": mem,
            "bound_fraction": None,
            "tool": tool_cls.name,
            "group": f"fluid-{what}",
            "notes": (f"CG iters/step {tool.iters}; setup+prep {setup:.1f}s" if what == "step" else "")
            + ("; phiml int64 index patch" if tool_cls is PhiFlow and what == "step" else ""),
        })
    return rows


def _interleaved_steps(n: int, warmup: int, repeat: int, prep_steps: int = 2,
                       multigrid: bool = True) -> list[dict]:
    """usdfire (plain CG), Taichi and usdfire (MG-PCG) steps timed in interleaved rounds
    (one step of each per round, the machine's load shared alike); ratios per round.

    Rows: ``fluid-step`` (usdfire plain CG vs Taichi: the same algorithm, same
    iteration count) and ``fluid-step-mgpcg`` (usdfire's default MG-PCG vs the
    same Taichi steps), each with the per-round ratios' median in the notes.
    ``multigrid=False`` leaves the MG-PCG side out (its 96 V-cycles cost ~5× a
    plain CG step, too long at 256³ for the module's time limit).
    """
    tools = {"cg": Usdfire(n), "taichi": Taichi(n)}
    if multigrid:
        tools["mg"] = UsdfireMG(n)
    for t in tools.values():
        for _ in range(prep_steps + warmup):
            t.step()
    times = {k: [] for k in tools}
    for _ in range(repeat):
        for k, t in tools.items():
            t0 = time.perf_counter()
            t.step()
            times[k].append(time.perf_counter() - t0)
    import statistics
    med = {k: statistics.median(v) for k, v in times.items()}
    spread = {k: (max(v) - min(v)) / med[k] if med[k] > 0 and len(v) > 1 else 0.0 for k, v in times.items()}
    ratio = {k: statistics.median(a / b for a, b in zip(times["taichi"], times[k]))
             for k in tools if k != "taichi"}
    kernel = f"smoke step (SL advect + buoyancy + {CG_ITERS} CG iters)"
    rows = []
    for k, grp, what in (("cg", "fluid-step", "plain CG"), ("taichi", "fluid-step", "MatrixFreeCG"),
                         ("mg", "fluid-step-mgpcg", "multigrid-preconditioned CG (usdfire's default)")):
        if k not in tools:
            continue
        note = f"{what}; CG iters/step {tools[k].iters}; median of {repeat} interleaved rounds"
        if k != "taichi":
            note += f"; Taichi/usdfire per round, median: {ratio[k]:.2f}"
        rows.append({"kernel": kernel, "size": f"{n}^3", "throughput": n ** 3 / med[k] / 1e6,
                     "unit": "Mcell/s", "seconds": med[k], "spread": spread[k], "repeat": repeat,
                     "times": times[k], "peak_mem_mb": None, "bound_fraction": None,
                     "tool": tools[k].name, "group": grp, "notes": note})
    if multigrid:   # the same Taichi steps again as the MG-PCG comparison's peer
        rows.append(dict(rows[1], group="fluid-step-mgpcg", notes=rows[1]["notes"] + " (same steps as above)"))
    sa = timeit_stats(tools["cg"].advect, warmup=1, repeat=max(repeat, 2))
    st = timeit_stats(tools["taichi"].advect, warmup=1, repeat=max(repeat, 2))
    for k, s_ in (("cg", sa), ("taichi", st)):
        rows.append({"kernel": "SL advection (3 face comps + 2 scalars)", "size": f"{n}^3",
                     "throughput": n ** 3 / s_["median"] / 1e6, "unit": "Mcell/s", "seconds": s_["median"],
                     "spread": s_["spread"], "repeat": len(s_["times"]), "peak_mem_mb": None,
                     "bound_fraction": None, "tool": tools[k].name, "group": "fluid-advect", "notes": ""})
    return rows


def _failed(tool_cls, n, what, exc) -> dict:
    return {"kernel": f"fluid {what}", "size": f"{n}^3", "throughput": None, "unit": "Mcell/s",
            "seconds": None, "peak_mem_mb": None, "bound_fraction": None, "tool": tool_cls.name,
            "group": f"fluid-{what}", "status": "failed",
            "notes": f"{type(exc).__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''}"}


def run(quick: bool = False, sizes: list[int] | None = None) -> list[dict]:
    """Side-by-side rows; ``quick``: 64³ for every tool, PhiFlow skipped at 128³;
    full: 64³, 128³ and 256³ (at 256³ plain CG against Taichi only, 3 rounds).

    usdfire and Taichi are timed interleaved (:func:`_interleaved_steps`) at every
    size first; PhiFlow (minutes per 128³ step) after them, as the time left allows.
    """
    sizes = sizes or ([64] if quick else [64, 128, 256])
    rows = []
    for n in sizes:
        warm, rep, prep = (2, 3 if quick else 5, 2) if n <= 64 else (1, 3, 1) if n <= 128 else (1, 3, 0)
        multigrid = n <= 128
        # rough cost on 2 loaded cores: ~3 s per 64^3 round of the three, x8 per doubling;
        # without the MG-PCG side ~40 s per 256^3 round; plus setup and the advection timings
        need = (3.0 if multigrid else 0.6) * (n / 64) ** 3 * (warm + rep + prep + 1)
        if time_left() < need:
            rows.append(skipped_row("fluid step", f"{n}^3", need, tool="usdfire", group="fluid-step"))
            continue
        try:
            rows += _interleaved_steps(n, warm, rep, prep, multigrid=multigrid)
        except Exception as exc:  # one peer failing must not hide the others
            rows.append(_failed(Taichi, n, "step", exc))
    for n in sizes:
        if (n > 64 and quick) or n > 128:     # PhiFlow: ~10 min per 256^3 step
            continue
        warm, rep = (1, 2) if n < 128 else (1, 1)
        # rough cost (2 loaded cores): PhiFlow ~10 s per 64^3 step
        need = 40.0 * (n / 64) ** 3 * (warm + rep + 1) / 3
        if time_left() < need:
            rows.append(skipped_row("fluid step", f"{n}^3", need, tool=PhiFlow.name, group="fluid-step"))
            continue
        try:
            rows += _measure(PhiFlow, n, warm, rep, prep_steps=0 if n >= 128 else 1)
        except Exception as exc:  # one peer failing must not hide the others
            rows.append(_failed(PhiFlow, n, "step", exc))
    return rows


if __name__ == "__main__":
    import argparse

    from bench.common import print_rows
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    print_rows(run(quick=ap.parse_args().quick))
