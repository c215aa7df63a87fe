"""The face walk of :mod:`usdfire.surface.walk` as one Dr.Jit kernel over all points.

Same method, same results to float64 round-off: every point moves inside its
face to the nearest edge its direction leaves through (barycentric rates,
the entry edge excluded), crosses into the neighbour with the paper's rule
``v' = η (N × v) × N'`` (unfolded about the edge where that does not enter the
next face), and goes on with the distance left; an open border stops it
(``BORDER``), and ``max_crossings`` crossings without finishing leave it
``STUCK``. Here the per-point loop is a Dr.Jit symbolic loop (``@dr.syntax``):
one kernel for all points and all crossings instead of one numpy pass over the
still-moving points per crossing.

The mesh tables (barycentric gradients, adjacency, normals, inward edge
normals, packed in rows per face; edge directions) are uploaded once per
:class:`~usdfire.surface.topology.MeshTopology`
and kept (:func:`walk_kernel` caches them). Meshes with degenerate (zero-area)
faces are walked by the numpy reference, which steps over them.

Units: stage units; float64 throughout, like the reference.
"""
from __future__ import annotations

import weakref

import numpy as np

from usdfire.backend import ArrayXf64, Bool, Float64, Int, UInt64, dr, from_numpy
from usdfire.surface import walk as ref
from usdfire.surface.topology import MeshTopology
from usdfire.surface.vectors import unit_rows

OK, BORDER, STUCK = ref.OK, ref.BORDER, ref.STUCK
#: below this many points the numpy walk is used: measured on 2 loaded cores, the kernel (with
#: its transfers) is 0.9-1.2x numpy at 15 k points of a front step and 3.2x at 100 k
MIN_POINTS = 50_000

_V3 = tuple[Float64, Float64, Float64]
ROW = 16     #: float64 per face in the packed tables of the walk


def g3(table: Float64, idx, active=True) -> _V3:
    """Rows ``idx`` of a flat (R, 3) float64 table, as three arrays."""
    return tuple(dr.gather(Float64, table, idx * 3 + c, active) for c in range(3))  # type: ignore[return-value]


def row(table, idx: Int, width: int, dtype=ArrayXf64, active=True) -> list:
    """Rows ``idx`` of a packed (R, width) table, as ``width`` arrays (``width`` a power
    of two: Dr.Jit reads a row with aligned packet loads instead of one gather per value)."""
    r = dr.gather(dtype, table, idx, active, shape=(width, dr.width(idx)))
    return [r[i] for i in range(width)]


def _dot(a: _V3, b: _V3) -> Float64:
    return dr.fma(a[0], b[0], dr.fma(a[1], b[1], a[2] * b[2]))


def _unit(v: _V3) -> tuple[_V3, Float64]:
    n = dr.sqrt(_dot(v, v))
    ok = n > 1e-300
    inv = dr.select(ok, 1.0 / dr.select(ok, n, 1.0), 0.0)
    return (v[0] * inv, v[1] * inv, v[2] * inv), n


class WalkKernel:
    """The resident mesh tables of one topology and the walk over them."""

    def __init__(self, topo: MeshTopology):
        self.n_faces = int(topo.tri.shape[0])
        f64 = lambda a: from_numpy(Float64, a)  # noqa: E731
        self.normal = f64(topo.normal)              # (F, 3)
        # (F, 3, 3) unit vector of local edge k (corner k+1 -> corner k+2 reversed), as the
        # reference's unfolding computes it
        ev = topo.corners[:, [2, 0, 1], :] - topo.corners[:, [1, 2, 0], :]
        self.edge_unit = f64(unit_rows(ev.reshape(-1, 3))[0])
        # What one crossing reads, packed per face into rows of ROW float64 (a power of two:
        # Dr.Jit reads a row with aligned packet loads and a transpose instead of one gather
        # per value; a face's row is two cache lines instead of scattered over eight tables):
        # ``here`` = barycentric gradients (9), offsets (3), gradient norms (3);
        # ``cross`` = normal (3), inward edge normals (9), neighbour code 4 * face + edge (3, -1
        # on a border: exact integers in float64).
        F = self.n_faces
        here = np.zeros((F, ROW))
        here[:, 0:9] = topo.grad.reshape(F, 9)
        here[:, 9:12] = topo.gref
        here[:, 12:15] = topo.grad_norm
        cross = np.zeros((F, ROW))
        cross[:, 0:3] = topo.normal
        cross[:, 3:12] = topo.inward.reshape(F, 9)
        cross[:, 12:15] = np.where(topo.adj >= 0, 4 * topo.adj + topo.adj_edge, -1)
        self.here, self.cross = f64(here), f64(cross)
        dr.eval(self.normal, self.edge_unit, self.here, self.cross)

    def _cross_edge(self, nf: _V3, row_g: list, g: Int, k: Int, d: _V3, go=True) -> _V3:
        """Direction in face ``g`` (entered through its edge ``k``; ``row_g`` its packed
        crossing row) of a point leaving a face of normal ``nf`` along ``d``."""
        ng = (row_g[0], row_g[1], row_g[2])
        a, b = _dot(nf, ng), _dot(d, ng)
        c = tuple(d[i] * a - nf[i] * b for i in range(3))
        dp, ln = _unit(c)
        inward = tuple(dr.select(k == 0, row_g[3 + i], dr.select(k == 1, row_g[6 + i], row_g[9 + i]))
                       for i in range(3))
        enters = (ln > 1e-6) & (_dot(dp, inward) > 1e-9)
        # unfold about the edge: the edge-parallel component kept, the rest turned into g
        e = g3(self.edge_unit, 3 * g + k, go & ~enters)
        along = _dot(d, e)
        perp = dr.sqrt(dr.clip(1.0 - along * along, 0.0, 1.0))
        un, _ = _unit(tuple(along * e[i] + perp * inward[i] for i in range(3)))
        return tuple(dr.select(enters, dp[i], un[i]) for i in range(3))  # type: ignore[return-value]

    @dr.syntax
    def walk_arrays(self, f: Int, x: _V3, d: _V3, rem: Float64, max_crossings: int):
        """The walk on Dr.Jit arrays (faces, positions, directions, distances to go):
        ``(face, pos, direction, distance left, status)``, as expressions (one kernel
        with the caller's other work when evaluated)."""
        x0, x1, x2 = x
        d0, d1, d2 = d
        status = dr.zeros(Int, dr.width(f))
        ent = dr.full(Int, -1, dr.width(f))
        active = rem > 0
        it = dr.zeros(Int, dr.width(f))
        while active & (it < max_crossings):
            h = row(self.here, f, ROW)
            tj = dr.full(Float64, dr.inf, dr.width(f))
            jj = dr.zeros(Int, dr.width(f))
            for j in range(3):               # unrolled: the 3 edges of the face
                gj = (h[3 * j], h[3 * j + 1], h[3 * j + 2])
                lam_j = dr.maximum(_dot(gj, (x0, x1, x2)) - h[9 + j], 0.0)
                rate = _dot(gj, (d0, d1, d2))
                leaves = rate < -ref.GRAZING * h[12 + j]
                t = dr.select(leaves & (ent != j), lam_j / -rate, dr.inf)
                closer = t < tj              # strict: the first minimum wins, as argmin
                jj = dr.select(closer, j, jj)
                tj = dr.select(closer, t, tj)
            tt = dr.minimum(tj, rem)
            x0, x1, x2 = x0 + d0 * tt, x1 + d1 * tt, x2 + d2 * tt
            crossing = tj < rem
            rem = rem - tt
            cf = row(self.cross, f, ROW, active=crossing)
            code = Int(dr.select(jj == 0, cf[12], dr.select(jj == 1, cf[13], cf[14])))
            border = crossing & (code < 0)
            status = dr.select(border, BORDER, status)
            go = crossing & (code >= 0)
            nb = dr.select(go, code >> 2, f)
            k = dr.select(go, code & 3, 0)
            cg = row(self.cross, nb, ROW, active=go)
            nd = self._cross_edge((cf[0], cf[1], cf[2]), cg, nb, k, (d0, d1, d2), go)
            d0 = dr.select(go, nd[0], d0)
            d1 = dr.select(go, nd[1], d1)
            d2 = dr.select(go, nd[2], d2)
            f = nb
            ent = dr.select(go, k, ent)
            active = go & (rem > 0)
            it += 1
        status = dr.select(active, STUCK, status)
        return f, (x0, x1, x2), (d0, d1, d2), rem, status

    def __call__(self, face, pos, direction, distance, max_crossings: int = 64):
        """As :func:`usdfire.surface.walk.walk`: ``(face, pos, direction, status, travelled)``."""
        dist = np.asarray(distance, dtype=np.float64)
        pos = np.asarray(pos, dtype=np.float64)
        d = np.asarray(direction, dtype=np.float64)
        f = from_numpy(Int, face)
        x = tuple(from_numpy(Float64, pos[:, c]) for c in range(3))
        dv = tuple(from_numpy(Float64, d[:, c]) for c in range(3))
        f2, x2, d2, rem, st = self.walk_arrays(f, x, dv, from_numpy(Float64, dist), int(max_crossings))
        dr.eval(f2, x2, d2, rem, st)
        face_out = np.array(f2).astype(np.int64)
        pos_out = np.stack([np.array(c) for c in x2], axis=1)
        dir_out = np.stack([np.array(c) for c in d2], axis=1)
        status = np.array(st).astype(np.int8)
        return face_out, pos_out, dir_out, status, dist - np.array(rem)


_CACHE: dict[int, tuple[weakref.ref, WalkKernel]] = {}


def walk_kernel(topo: MeshTopology) -> WalkKernel | None:
    """The (cached) kernel of ``topo``, or None when it has degenerate faces (numpy walks those)."""
    if bool(np.asarray(topo.degenerate).any()):
        return None
    hit = _CACHE.get(id(topo))
    if hit is not None and hit[0]() is topo:
        return hit[1]
    k = WalkKernel(topo)
    key = id(topo)
    _CACHE[key] = (weakref.ref(topo, lambda _r, key=key: _CACHE.pop(key, None)), k)
    return k


def walk(topo: MeshTopology, face, pos, direction, distance, max_crossings: int = 64):
    """:func:`usdfire.surface.walk.walk`, by the Dr.Jit kernel for ``MIN_POINTS`` points or more
    on meshes without degenerate faces, else by the numpy reference."""
    n = int(np.asarray(distance).shape[0])
    k = walk_kernel(topo) if n >= MIN_POINTS else None
    if k is None:
        return ref.walk(topo, face, pos, direction, distance, max_crossings)
    return k(face, pos, direction, distance, max_crossings)
