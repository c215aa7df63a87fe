"""Dr.Jit kernels of the front step, over all front vertices at once.

The pieces of :meth:`usdfire.surface.front.FrontSolver.step` written on Dr.Jit
arrays (float64, stage units, seconds), each mirroring its numpy reference
operation by operation so that the two agree to round-off:

* :func:`links` -- prev/next index inside each closed polyline, from the
  polyline id of every vertex (polylines are contiguous runs);
* :func:`normals` -- outward unit normals, (τ x N) / |τ x N|, τ the central
  difference along the polyline (the last direction where that vanishes);
* :func:`speeds` -- |v| of :class:`usdfire.fields.speed.SpeedModel`: fuel term,
  wind (sampled by the caller) and slope factor, 0 for pinned vertices;
* :func:`stamp` -- arrival times of unreached mesh vertices the moved front
  vertices passed (nearest moved vertex by a scatter-min, exact ties to the
  lowest candidate, as the reference);
* :func:`dead` -- vertices inside ground that burnt clearly earlier;
* :func:`counts` -- how many entries of a few masks are set, in one host sync;
* :func:`indices` -- the set entries of a mask whose count is known (no sync);
* :func:`insert_after` -- the resampling's insertions, by an
  exclusive prefix sum (insertion keeps every new vertex right after the vertex
  whose segment it splits; removals are a ``dr.compress``), so loop order holds.

Per-face and per-vertex tables are packed in rows of a power-of-two width
(:func:`usdfire.surface.front_kernels.row`, shared with the walk): Dr.Jit reads a row
with packet loads instead of one gather per value.

Sizes change from step to step and are never baked into a kernel: every
per-step scalar (time, sub-step, last index) enters as ``dr.opaque``, so each
kernel is traced once per process and then found in the kernel cache.
"""
from __future__ import annotations

from usdfire.backend import ArrayXi, Bool, Float64, Int, UInt32, UInt64, dr
from usdfire.fields.speed import EXPONENT_CLAMP
from usdfire.surface.front_kernels import ROW, g3, row

V3 = tuple  # (Float64, Float64, Float64)


def gv(v: V3, idx) -> V3:
    """Rows ``idx`` of a vector held as three arrays."""
    return tuple(dr.gather(Float64, c, idx) for c in v)


def dot(a: V3, b: V3) -> Float64:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def sub(a: V3, b: V3) -> V3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a: V3, b: V3) -> V3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def unit(v: V3) -> V3:
    """v / |v| (the zero vector where |v| <= 1e-300), as :func:`usdfire.surface.vectors.unit`."""
    n = dr.sqrt(dot(v, v))
    ok = n > 1e-300
    d = dr.select(ok, n, 1.0)
    return tuple(dr.select(ok, c / d, 0.0) for c in v)


def links(loop: Int, last: Int, n_loops: int) -> tuple[Int, Int]:
    """(prv, nxt) of every vertex in its closed polyline; ``last`` = opaque n - 1."""
    n = dr.width(loop)
    i = dr.arange(Int, n)
    before = dr.gather(Int, loop, dr.maximum(i - 1, 0))
    after = dr.gather(Int, loop, dr.minimum(i + 1, last))
    is_start = (i == 0) | (before != loop)
    is_end = (i == last) | (after != loop)
    start = dr.zeros(Int, n_loops)
    end = dr.zeros(Int, n_loops)
    dr.scatter(start, i, loop, is_start)
    dr.scatter(end, i, loop, is_end)
    nxt = dr.select(is_end, dr.gather(Int, start, loop), i + 1)
    prv = dr.select(is_start, dr.gather(Int, end, loop), i - 1)
    return prv, nxt


def seg_len(x: V3, other: Int) -> Float64:
    """|x[other[i]] - x[i]| (:func:`usdfire.surface.vectors.segment_lengths`)."""
    s = sub(gv(x, other), x)
    return dr.sqrt(dot(s, s))


def normals(normal: Float64, x: V3, dirv: V3, face: Int, prv: Int, nxt: Int) -> V3:
    """Outward unit normals (:meth:`FrontSolver.normals`)."""
    tau = sub(gv(x, nxt), gv(x, prv))
    c = cross(tau, g3(normal, face))
    ln = dr.sqrt(dot(c, c))
    bad = ln <= 1e-300
    ln = dr.select(bad, 1.0, ln)
    return tuple(dr.select(bad, dirv[k], c[k] / ln) for k in range(3))


def clipped_bary(here: Float64, face: Int, x: V3) -> V3:
    """Barycentrics of x in ``face`` (:meth:`MeshTopology.barycentric`) clipped at 0 and
    renormalised (the fuel term's and the kill test's). ``here`` is the walk's packed
    per-face row (barycentric gradients, then offsets)."""
    hr = row(here, face, ROW)
    b = [dot((hr[3 * j], hr[3 * j + 1], hr[3 * j + 2]), x) - hr[9 + j] for j in range(3)]
    lam = [dr.maximum(v, 0.0) for v in b]
    s = dr.maximum(lam[0] + lam[1] + lam[2], 1e-300)
    return tuple(v / s for v in lam)


def fuel_at(here: Float64, tri: Int, fuel: Float64, face: Int, x: V3) -> Float64:
    """F = rho * O interpolated at x (:func:`usdfire.surface.topology.fuel_term_at`)."""
    lam = clipped_bary(here, face, x)
    f = [dr.gather(Float64, fuel, dr.gather(Int, tri, face * 3 + j)) for j in range(3)]
    return lam[0] * f[0] + lam[1] * f[1] + lam[2] * f[2]


def speeds(model, fuel: Float64, nrm: V3, pinned: Bool, wind: V3 | None) -> Float64:
    """|v| (stage units/s) as :meth:`SpeedModel.speed`; ``wind`` the user wind sampled at the
    vertices (None without one). Pinned vertices get 0."""
    expo = dr.zeros(Float64, dr.width(pinned))
    if model.wind_factor > 0 and wind is not None:
        expo = expo + model.wind_factor * dot(wind, nrm) / model.wind_ref
    if model.up is not None and model.slope_factor > 0:
        up = [float(u) for u in model.up]
        expo = expo + model.slope_factor * (nrm[0] * up[0] + nrm[1] * up[1] + nrm[2] * up[2])
    fac = dr.exp(dr.clip(expo, -EXPONENT_CLAMP, EXPONENT_CLAMP))
    s = model.base * dr.maximum(fuel, 0.0) * fac
    return dr.select(pinned, 0.0, s)


def stamp(near8: Int, points4: Float64, arrival: Float64, best: Float64, first: UInt64,
          gen: UInt64, face: Int, p: V3, dirv: V3, s: Float64, moved: Bool,
          t: Float64, t_floor: Float64) -> None:
    """Stamp unreached mesh vertices the moved vertices passed (:meth:`FrontSolver._stamp`).

    Candidates are the 6 vertices of ``near8`` (the face's ``near6`` row, padded to 8)
    around each moved vertex's face, one thread per candidate at flat index
    k = 6 * vertex + slot (the reference's order), in three kernels: nearest moved
    vertex per mesh vertex, exact ties to the lowest k, the write (one scatter per
    target: Dr.Jit starts a new kernel for a second plain scatter into the same
    array). ``best`` (V,) holds the squared distance of the nearest candidate, kept at
    +inf between calls; ``first`` (V,) holds generation-tagged keys ``gen << 32 | ~k``
    so that a scatter-max picks the lowest k of this call without clearing it (``gen``
    grows by one per call). ``points4`` is the mesh's points padded to 4 float64 per
    vertex (one packet read per candidate).

    6 n threads rather than n threads with 6 slots unrolled: measured on the stamping
    alone, interleaved, at 100 k triangles (n ~ 14 k), the unrolled form was 1.15x
    slower with 2 LLVM threads and 1.15x faster with one. The scatter-reductions take Dr.Jit's LLVM
    default (a private copy of the target per thread, reduced afterwards): atomic
    min/max straight into memory are compare-and-swap loops on x86. Measured on the
    whole sub-step at 100 k triangles, 12 interleaved rounds, same fronts: 0.91x with
    ``ReduceMode.Direct``, 0.97x with ``ReduceMode.Local``. Two thirds of the 6 n
    candidates are live (unreached vertices), ~5.4 per vertex stamped, so compacting
    them first would save little."""
    k = dr.arange(UInt32, 6 * dr.width(face))
    owner = k // 6
    v = dr.gather(Int, near8, dr.gather(Int, face, owner) * 8 + Int(k - owner * 6))
    m = dr.gather(Bool, moved, owner) & dr.isinf(dr.gather(Float64, arrival, v))
    q = row(points4, v, 4)
    rel = sub((q[0], q[1], q[2]), gv(p, owner))
    r = dot(rel, rel)
    dr.scatter_reduce(dr.ReduceOp.Min, best, r, v, m)
    dr.eval(v, m, rel, r)
    win = m & (r == dr.gather(Float64, best, v, m))
    key = (gen << 32) | UInt64(~k)
    dr.scatter_reduce(dr.ReduceOp.Max, first, key, v, win)
    dr.eval(win)
    keep = win & (dr.gather(UInt64, first, v, win) == key)
    dsg = dot(rel, gv(dirv, owner))
    sv = dr.gather(Float64, s, owner)
    T = t + dr.select(sv > 0, dsg / dr.select(sv > 0, sv, 1.0), 0.0)
    dr.scatter(arrival, dr.minimum(dr.maximum(T, t_floor), t), v, keep & (dsg < 0))
    dr.scatter(best, dr.inf, v, m)


def dead(here: Float64, near8: Int, h: Float64, arrival: Float64, face: Int, x: V3, pinned: Bool,
         s: Float64, t: Float64, margin: float) -> Bool:
    """Vertices inside ground burnt more than ``margin`` edge lengths earlier (:meth:`FrontSolver._dead`).

    ``here`` is the walk's packed per-face row (:func:`clipped_bary`) and ``near8`` the
    stamping's (the face's corners first)."""
    tri = row(near8, face, 8, ArrayXi)
    Tc = [dr.gather(Float64, arrival, tri[j]) for j in range(3)]
    full = dr.isfinite(Tc[0] + Tc[1] + Tc[2]) & ~pinned
    lam = clipped_bary(here, face, x)
    Ti = lam[0] * Tc[0] + lam[1] * Tc[1] + lam[2] * Tc[2]
    mg = margin * dr.gather(Float64, h, face) / s
    return full & (Ti < t - mg)


_FIELD = 21   # bits per count in counts(): fronts below 2 M vertices


def counts(*masks: Bool) -> list[int]:
    """How many entries of each mask are set, read back to the host in one sync (the
    counts packed into one UInt64 sum, ``_FIELD`` bits each, for up to 3 masks)."""
    n = dr.width(masks[0])
    if n >= 1 << _FIELD or len(masks) * _FIELD > 64:
        return [int(dr.count(m)[0]) for m in masks]
    packed = UInt64(0)
    for i, m in enumerate(masks):
        packed = packed | (UInt64(dr.select(m, 1, 0)) << (_FIELD * i))
    total = int(dr.sum(packed)[0])
    return [(total >> (_FIELD * i)) & ((1 << _FIELD) - 1) for i in range(len(masks))]


def indices(mask: Bool, m: int) -> UInt32:
    """Ascending indices of the ``m`` set entries of ``mask``: what ``dr.compress`` returns,
    without its host sync, when their number is known already (an exclusive prefix sum
    numbers them, one scatter places them)."""
    n = dr.width(mask)
    rank = dr.prefix_sum(UInt32(dr.select(mask, 1, 0)))
    out = dr.zeros(UInt32, m)
    dr.scatter(out, dr.arange(UInt32, n), rank, mask)
    return out


def insert_after(i: UInt32, n: int, arrays: list, new: list) -> list:
    """Arrays of n + m rows: the old rows in order, new row r right after old row i[r]
    (i ascending, m = width(i)). ``arrays`` and ``new`` are matching lists of arrays.

    One scatter marks where the new rows land, a prefix sum numbers them, and one kernel
    gathers every output array (old row q - rank or new row rank)."""
    m = dr.width(i)
    dr.eval(new)                          # the new rows (a walk) are computed once
    is_new = dr.zeros(UInt32, n + m)
    dr.scatter(is_new, 1, i + dr.arange(UInt32, m) + 1)
    rank = dr.prefix_sum(is_new)          # new rows before q
    q = dr.arange(UInt32, n + m)
    fresh = is_new == 1
    old_q, new_q = q - rank, rank
    out = [dr.select(fresh, dr.gather(type(a), b, new_q, fresh), dr.gather(type(a), a, old_q, ~fresh))
           for a, b in zip(arrays, new)]
    dr.eval(out)
    return out
