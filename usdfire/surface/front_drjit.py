"""The front step in Dr.Jit, with the state resident between steps.

:class:`DrJitFrontSolver` is a :class:`usdfire.surface.front.FrontSolver`
whose sub-step (normals, speed, the face walk with edge crossings, stamping,
the kill test and resampling) runs as Dr.Jit kernels over all front vertices
at once (:mod:`usdfire.surface.front_drjit_ops`, the walk of
:class:`usdfire.surface.front_kernels.WalkKernel`). The numpy solver stays the
reference: the same fronts to round-off (tests/surface/test_front_drjit.py).

The state (positions, faces, directions, pinned flags, polyline ids, the
arrival field) lives in Dr.Jit arrays while steps run; reading any of these
attributes hands it back to numpy (one transfer) and the next step uploads it
again, so every other method of the reference (seeding, curves, repairs) works
unchanged. Rare events take that numpy path inside a step:

* a vertex died (fronts met, a front closed): the reference
  :meth:`FrontSolver.repair` rebuilds the touched polylines from the arrival
  field, on numpy;
* a polyline became too small or lies wholly on the border: removed (and the
  holes filled) by the reference's code.

A user wind is sampled by its numpy callable at the front vertices each step
(positions down, wind up); without wind nothing leaves Dr.Jit.

:func:`make_front_solver` picks the solver: ``backend="auto"`` (the pipeline's
default) takes Dr.Jit on static meshes without degenerate faces of at least
:data:`DRJIT_MIN_FACES` faces, where it measured faster (bench/bench_surface.py).
"""
from __future__ import annotations

import numpy as np

from usdfire.backend import Bool, Float64, Int, UInt64, dr, from_numpy
from usdfire.surface import front as ref
from usdfire.surface import front_drjit_ops as ops
from usdfire.surface.front_kernels import BORDER, g3, walk_kernel

#: meshes with at least this many faces run the Dr.Jit step under ``backend="auto"``
#: (bench/bench_surface.py, 2 cores, Dr.Jit's default 2 LLVM threads, ratio to numpy in
#: one run: 1.7-2.0x at 12.8 k faces, 1.4x at 51 k, 2.9x at 100 k, 2.0x at 1 M with the
#: machine otherwise idle; with another process busy on both cores the LLVM worker
#: waits for a core at every kernel: 0.5x, 0.85x, 0.8-1.0x, 1.0-2.1x)
DRJIT_MIN_FACES = 20_000
BACKENDS = ("auto", "numpy", "drjit")
_ARRAYS = ("pos", "face", "dirv", "pinned", "loop", "arrival")
_FIRST0 = 0          # generation-tagged scratch of ops.stamp: below every live key


class _MeshTables:
    """Per-topology Dr.Jit tables beyond the walk's (triangles, 6-neighbourhoods, points, h)."""

    def __init__(self, topo):
        self.walk = walk_kernel(topo)
        k = self.walk
        self.normal = k.normal
        self.tri = from_numpy(Int, topo.tri.ravel())
        # rows padded to a power of two, read by packet gathers (front_kernels.row)
        near8 = np.zeros((topo.n_faces, 8), dtype=np.int32)
        near8[:, :6] = topo.near6
        self.near8 = from_numpy(Int, near8.ravel())
        points4 = np.zeros((topo.n_vertices, 4))
        points4[:, :3] = topo.points
        self.points4 = from_numpy(Float64, points4.ravel())
        self.h = from_numpy(Float64, topo.h)
        dr.eval(self.tri, self.near8, self.points4, self.h)


class _State:
    """The front in Dr.Jit arrays (see :class:`usdfire.surface.front.FrontSolver`)."""

    __slots__ = ("x", "d", "face", "pinned", "loop", "arrival", "prv", "nxt", "n", "n_loops")

    def relink(self):
        self.n = dr.width(self.face)
        self.prv, self.nxt = ops.links(self.loop, dr.opaque(Int, max(self.n - 1, 0)), self.n_loops)
        dr.eval(self.prv, self.nxt)

    def arrays(self):
        return [*self.x, *self.d, self.face, self.pinned, self.loop]

    def set_arrays(self, a):
        self.x, self.d = tuple(a[0:3]), tuple(a[3:6])
        self.face, self.pinned, self.loop = a[6], a[7], a[8]


def _host(a) -> np.ndarray:
    return np.asarray(a.numpy())


def _prop(name):
    def get(self):
        self._to_numpy()
        return self._np[name]

    def put(self, value):
        self._to_numpy()
        self._np[name] = value
    return property(get, put)


class DrJitFrontSolver(ref.FrontSolver):
    """:class:`FrontSolver` with the step on resident Dr.Jit arrays (same results)."""

    pos, face, dirv, pinned, loop, arrival = (_prop(a) for a in _ARRAYS)

    def __init__(self, topo, vertex_fuel, speed, t0: float = 0.0, pose=None):
        if pose is not None or walk_kernel(topo) is None:
            raise ValueError("the Dr.Jit front step needs a static mesh without degenerate faces")
        self._np: dict = {}
        self._dj: _State | None = None
        self._np_stale = False
        super().__init__(topo, vertex_fuel, speed, t0, pose)
        self._tab = _MeshTables(topo)
        self._fuel_dj = from_numpy(Float64, self.fuel)
        self._sh = None                   # (numpy spacing_h it came from, Float64)
        self._best = dr.full(Float64, dr.inf, topo.n_vertices)
        self._first = dr.full(UInt64, _FIRST0, topo.n_vertices)
        self._gen = 0
        self._loops_ok = False
        self._ver = 0                     # bumped at every change of the Dr.Jit state
        self._ns = None                   # (ver, t, normals, speeds)
        self.drjit_steps = 0
        self.fallbacks = 0                #: steps that handed the state to numpy (repairs, loop deletion)

    # ------------------------------------------------------------- residency
    def _to_numpy(self) -> None:
        """Make numpy the owner (it may be changed in place from here on)."""
        S = self._dj
        if S is None:
            return
        if self._np_stale:
            self._np["pos"] = np.stack([_host(c) for c in S.x], axis=1)
            self._np["dirv"] = np.stack([_host(c) for c in S.d], axis=1)
            self._np["face"] = _host(S.face).astype(np.int64)
            self._np["pinned"] = _host(S.pinned).astype(bool)
            self._np["loop"] = _host(S.loop).astype(np.int64)
            self._np["arrival"] = _host(S.arrival).astype(np.float64)
            self._links_cache = None
            self._ns_cache = None
        self._dj = None
        self._np_stale = False
        self._ns = None

    def _to_drjit(self) -> _State:
        if self._dj is not None:
            return self._dj
        a = self._np
        S = _State()
        pos, dirv = np.asarray(a["pos"], np.float64), np.asarray(a["dirv"], np.float64)
        S.x = tuple(from_numpy(Float64, pos[:, c]) for c in range(3))
        S.d = tuple(from_numpy(Float64, dirv[:, c]) for c in range(3))
        S.face = from_numpy(Int, a["face"])
        S.pinned = from_numpy(Bool, a["pinned"])
        S.loop = from_numpy(Int, a["loop"])
        S.arrival = from_numpy(Float64, a["arrival"])
        S.n_loops = int(a["loop"].max()) + 1 if len(a["loop"]) else 1
        S.relink()
        dr.eval(S.arrays(), S.arrival)
        self._dj = S
        self._np_stale = False
        self._loops_ok = False            # no small-polyline check has run on this state yet
        self._ver += 1
        return S

    @property
    def n(self) -> int:
        return self._dj.n if self._dj is not None else int(self._np["face"].shape[0])

    def _spacing(self) -> Float64:
        if self._sh is None or self._sh[0] is not self.spacing_h:
            self._sh = (self.spacing_h, from_numpy(Float64, self.spacing_h))
        return self._sh[1]

    # ---------------------------------------------------------------- physics
    def _normals_speeds_dj(self):
        S = self._to_drjit()
        c = self._ns
        if c is not None and c[0] == self._ver and c[1] == self.t:
            return c[2], c[3]
        T = self._tab
        nrm = ops.normals(T.normal, S.x, S.d, S.face, S.prv, S.nxt)
        if self._fuel_uniform is not None:
            fuel = Float64(self._fuel_uniform)
        else:
            fuel = ops.fuel_at(T.walk.here, T.tri, self._fuel_dj, S.face, S.x)
        wind = None
        sm = self.speed_model
        if sm.wind_factor > 0 and sm.wind is not None:
            x = np.stack([_host(c) for c in S.x], axis=1)
            w = np.asarray(sm.wind(x, self.t), dtype=np.float64)
            wind = tuple(from_numpy(Float64, w[:, c]) for c in range(3))
        s = ops.speeds(sm, fuel, nrm, S.pinned, wind)
        rate = s / dr.gather(Float64, self._spacing(), S.face)     # for max_dt, same kernel
        dr.eval(nrm, s, rate)
        self._ns = (self._ver, self.t, nrm, s, rate)
        return nrm, s

    def _normals_speeds(self):
        if self._dj is None:
            return super()._normals_speeds()
        nrm, s = self._normals_speeds_dj()
        return np.stack([_host(c) for c in nrm], axis=1), _host(s).astype(np.float64)

    def max_dt(self) -> float:
        if self.n == 0:
            return np.inf
        self._normals_speeds_dj()
        m = float(dr.max(self._ns[4])[0])
        return ref.CFL / m if m > 0 else np.inf

    def step(self, dt: float) -> None:
        """Advance the front by ``dt`` seconds, as :meth:`FrontSolver.step`."""
        if self.n == 0 or dt <= 0:
            self.t += max(dt, 0.0)
            return
        S = self._to_drjit()
        T = self._tab
        nrm, s = self._normals_speeds_dj()
        self._ns = None
        moved = ~S.pinned & (s > 0)
        want = dr.select(moved, s * dr.opaque(Float64, dt), 0.0)
        d_in = tuple(dr.select(S.pinned, S.d[c], nrm[c]) for c in range(3))
        f2, x2, d2, rem, st = T.walk.walk_arrays(S.face, S.x, d_in, want, 64)
        left = want - (want - rem)           # the reference's want - travelled
        peff = tuple(x2[c] + d2[c] * left for c in range(3))
        pinned = S.pinned | (moved & (st == BORDER))
        pinned_before = S.pinned
        dr.eval(f2, x2, d2, peff, pinned)
        S.face, S.x, S.d, S.pinned = f2, x2, d2, pinned
        self.t += dt
        self.vertex_steps += S.n
        self.drjit_steps += 1
        self._ver += 1
        t_o = dr.opaque(Float64, self.t)
        self._gen += 1
        ops.stamp(T.near8, T.points4, S.arrival, self._best, self._first,
                  dr.opaque(UInt64, self._gen), f2, peff, d2, s, moved, t_o,
                  dr.opaque(Float64, self.t_floor))
        dead = ops.dead(T.walk.here, T.near8, T.h, S.arrival, f2, x2, pinned, s, t_o, ref.KILL_MARGIN)
        # what the rest of the step needs to know, read back at once (one host sync):
        # vertices that died, segments too long, segments too short or newly pinned vertices
        long, short = self._flags(S)
        newpin = pinned & ~pinned_before
        n_dead, n_long, n_other = ops.counts(dead, long, short | newpin)
        self._np_stale = True
        if n_dead:
            dead_np = _host(dead).astype(bool)
            self.fallbacks += 1
            self._to_numpy()
            self.repair(dead_np)
            return
        # n_other counts short segments and new pins together: the removal pass finds out
        self._resample_dj(long, n_long, n_other, check=n_other > 0)

    # --------------------------------------------------------------- resample
    def _flags(self, S: _State) -> tuple[Bool, Bool]:
        """(segment i -> next too long, segment prev -> i too short) on the state ``S``."""
        hf = dr.gather(Float64, self._spacing(), S.face)
        return (ops.seg_len(S.x, S.nxt) > ref.SPACING_MAX * hf,
                ops.seg_len(S.x, S.prv) < ref.SPACING_MIN * hf)

    def _resample_dj(self, long: Bool, n_long: int, n_short: int, check: bool, passes: int = 3) -> None:
        """:meth:`FrontSolver.resample` on the resident state (same decisions, same order).

        ``long`` (with ``n_long`` set) and ``n_short`` are the caller's flags of the
        current state (:meth:`_flags`); ``check``: a vertex may have been newly pinned, so
        the small-polyline test runs even if nothing is removed. Each insertion pass reads
        its flags back in one host sync; the indices of the long segments come from a
        prefix sum (their number is known), so they need no sync of their own."""
        S, T = self._dj, self._tab
        self._np_stale = True
        for _ in range(passes):
            if n_long == 0:
                break
            i = ops.indices(long, n_long)
            ni = dr.gather(Int, S.nxt, i)
            pi, pn = ops.gv(S.x, i), ops.gv(S.x, ni)
            fi = dr.gather(Int, S.face, i)
            fn = g3(T.normal, fi)
            v = ops.sub(pn, pi)
            vn = ops.dot(v, fn)
            dvec = ops.unit(tuple(v[c] - vn * fn[c] for c in range(3)))
            # half the segment's length: |v| is seg_len(x, nxt) at i, the same operations
            f2, p2, _, _, st = T.walk.walk_arrays(fi, pi, dvec, 0.5 * dr.sqrt(ops.dot(v, v)), 64)
            d2 = ops.unit(tuple(a + b for a, b in zip(ops.gv(S.d, i), ops.gv(S.d, ni))))
            pin2 = (dr.gather(Bool, S.pinned, i) & dr.gather(Bool, S.pinned, ni)) | (st == BORDER)
            new = [*p2, *d2, f2, pin2, dr.gather(Int, S.loop, i)]
            S.set_arrays(ops.insert_after(i, S.n, S.arrays(), new))
            S.relink()
            dr.eval(S.arrays())
            long, short = self._flags(S)
            n_long, n_short = ops.counts(long, short)
        if n_short:
            for _ in range(2):
                short = self._flags(S)[1]
                dr.eval(short)
                keep = dr.compress(~(short & ~dr.gather(Bool, short, S.prv)))
                if dr.width(keep) == S.n:
                    break
                check = True
                S.set_arrays([dr.gather(type(a), a, keep) for a in S.arrays()])
                S.relink()
                dr.eval(S.arrays())
        # polylines only become too small by losing vertices or by a new pin (an insertion
        # adds a free vertex or one between two pinned ones): else the last test holds
        if S.n == 0 or (self._loops_ok and not check):
            return
        counts = dr.zeros(Int, S.n_loops)
        free = dr.zeros(Int, S.n_loops)
        dr.scatter_reduce(dr.ReduceOp.Add, counts, 1, S.loop)
        dr.scatter_reduce(dr.ReduceOp.Add, free, dr.select(S.pinned, 0, 1), S.loop)
        small = (dr.gather(Int, counts, S.loop) < 3) | (dr.gather(Int, free, S.loop) == 0)
        self._loops_ok = True
        if dr.any(small)[0]:
            small_np = _host(small).astype(bool)
            self.fallbacks += 1
            self._to_numpy()
            self._take(~small_np)
            self._renumber()
            self.fill_holes()


def make_front_solver(topo, vertex_fuel, speed, t0: float = 0.0, pose=None,
                      backend: str = "auto") -> ref.FrontSolver:
    """The front solver of one mesh: ``backend`` "numpy" (the reference), "drjit"
    (:class:`DrJitFrontSolver`; ValueError on a moving or degenerate mesh) or "auto":
    Dr.Jit for static meshes without degenerate faces of >= DRJIT_MIN_FACES faces."""
    if backend not in BACKENDS:
        raise ValueError(f"front solver backend {backend!r}: expected one of {BACKENDS}")
    use = backend == "drjit" or (backend == "auto" and pose is None and topo.n_faces >= DRJIT_MIN_FACES
                                 and walk_kernel(topo) is not None)
    cls = DrJitFrontSolver if use else ref.FrontSolver
    return cls(topo, vertex_fuel, speed, t0=t0, pose=pose)
