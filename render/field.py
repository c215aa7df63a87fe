"""The Beaudoin et al. (2001) implicit flame field, evaluated in Dr.Jit.

For one flame skeleton (a polyline s_0 .. s_n, root first) and a point x:

1. **Skeleton frame (polyline rule).** The skeleton is treated as *one* rod
   bent along the polyline, as the paper applies the rod along the skeleton:
   find the closest point of the polyline to x; ``z`` is the arc length from
   the root to that point, ``r(x)`` the vector from it to x and ``d`` the total
   skeleton length. The first and last segments are extended as rays beyond the
   root and the tip, so below the root ``z < 0`` and past the tip ``z > d``,
   with ``r`` the distance to the extended line (exactly the straight-rod frame
   when the skeleton is straight). The segment with the smallest distance wins.
2. **Shape transform.** x' = x + exp(2z/d − 1) r(x): only the radial
   coordinate changes, r' = |r| (1 + exp(2 z_c/d − 1)) with z_c = clamp(z, 0, d)
   (clamped so the factor stays in [e⁻¹, e] beyond the ends). The tip (factor e)
   is thinner than the root (factor e⁻¹).
   *Width* (our addition, from the BasisCurves ``widths``): the radial
   coordinate is first scaled by ``s = d / (2 w sinh(v/2))`` so that the
   I = v isosurface of a lone straight flame has diameter w at mid-height; with
   no width, s = 1 (the paper's isotropic rod).
3. **Charged rod.** E = asinh(z/r') − asinh((z − d)/r') (= ∫₀ᵈ dp/√((p−z)²+r'²)).
4. **Falloff.** F(E) = v (e^E − 1)/(e^v − 1): F(0) = 0, F(v) = v.
5. **Sum.** I(x) = Σ_s F(E_s(x')).

**Bounding volume.** E ≤ d/ρ' where ρ' is the frame distance to the rod, and
ρ' ≥ m·ρ with m = min(1, s(1 + e⁻¹)) and ρ the real distance to the polyline.
A skeleton contributes only where F(E) ≥ ``cutoff`` (an absolute field value,
by default 3% of the lowest layer threshold), i.e. E ≥ E_c, which can only
happen within ρ ≤ d/(m E_c) of the polyline: that dilated AABB is the
skeleton's bounding volume; outside it (and wherever E < E_c) the contribution
is exactly 0. The radius is capped at ``max_reach · d`` so that very small
isovalues (whose F decays slowly) cannot make every flame cover the scene.

**Evaluation strategy: baked to a 3D texture per frame.** The integrator
samples I(x) ~10²-10³ times per ray; evaluating every nearby skeleton at each
sample costs rays × steps × flames-per-sample × segments, while baking costs
Σ_skeletons (voxels in its bounding volume) × segments once per frame and
each ray sample is then one trilinear texture fetch (``Texture3f``, two
channels: I and Σ F_s·u_s, where u_s = clamp(z/d, 0, 1) is the normalised
height along skeleton s; their ratio is the field-weighted height used for
colour cooling). For 200 flames at 960×540×64 spp that is several orders of
magnitude less work. The price is resolution: details below the voxel size
are smoothed, so the grid is sized from the flame widths (``voxel ≤ w/3``
when the budget ``max_voxels`` allows). Baking is done per (voxel, skeleton)
pair inside bounding volumes, with a scatter-add, never over the whole grid ×
all skeletons. :func:`evaluate` evaluates the same kernel at arbitrary points
(tests, marching cubes).

Units: stage units throughout; the field I is dimensionless.
"""
from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import numpy as np

from usdfire.backend import ad, dr, from_numpy
from usdfire.render_model import FlameSkeletons  # noqa: F401  (plain data, with the other render records)

Float = ad.Float
UInt = ad.UInt32
Bool = ad.Bool
Array3f = ad.Array3f
TensorXf = ad.TensorXf
Texture3f = ad.Texture3f

E_MAX = 60.0  #: E is clamped here before exp (float32 overflows past ~88)


# --------------------------------------------------------------------------- formulas
def rod_potential(r, z, d):
    """Charged-rod potential E(r, z, d) = asinh(z/r) − asinh((z−d)/r).

    ``r`` > 0 radial distance, ``z`` axial coordinate from the root, ``d`` > 0
    rod length (same length unit). Dr.Jit arrays or numpy arrays/floats.
    """
    if isinstance(r, (np.ndarray, float, int)) and isinstance(z, (np.ndarray, float, int)):
        return np.arcsinh(z / r) - np.arcsinh((z - d) / r)
    return dr.asinh(z / r) - dr.asinh((z - d) / r)


def shape_factor(z, d):
    """exp(2 z/d − 1): e⁻¹ at the root, 1 at mid-height, e at the tip."""
    if isinstance(z, (np.ndarray, float, int)):
        return np.exp(2.0 * np.asarray(z) / d - 1.0)
    return dr.exp(2.0 * z / d - 1.0)


def falloff(E, v: float):
    """F(E) = v (e^E − 1)/(e^v − 1); v > 0 is the isovalue. F(0)=0, F(v)=v."""
    den = float(np.expm1(v))
    if isinstance(E, (np.ndarray, float, int)):
        return v * np.expm1(np.minimum(E, E_MAX)) / den
    return v * (dr.exp(dr.minimum(E, E_MAX)) - 1.0) / den


def inverse_falloff(f: float, v: float) -> float:
    """E such that F(E) = f (f ≥ 0)."""
    return float(np.log1p(f * np.expm1(v) / v))


# --------------------------------------------------------------------------- data
@dataclass
class FieldParams:
    """Field parameters: ``isovalue`` v > 0; ``cutoff`` absolute F below which a
    skeleton contributes nothing (> 0); ``max_reach`` cap of the bounding radius
    in units of the skeleton length."""

    isovalue: float = 4.0
    cutoff: float = 0.12
    max_reach: float = 2.0

    def validate(self) -> None:
        if not (self.isovalue > 0 and np.isfinite(self.isovalue)):
            raise ValueError(f"fire:look:isovalue must be > 0, got {self.isovalue}")
        if not self.cutoff > 0:
            raise ValueError(f"field cutoff must be > 0, got {self.cutoff}")
        if not self.max_reach > 0:
            raise ValueError(f"field max_reach must be > 0, got {self.max_reach}")


@dataclass
class _Packed:
    """Skeletons with ≥ 2 vertices and positive length, as flat device buffers."""

    pts: Float               # flattened (P*3)
    offset: UInt             # (C,)
    nseg: UInt               # (C,) segments per skeleton
    length: Float            # (C,) d
    scale: Float             # (C,) radial scale s
    lo: np.ndarray           # (C, 3) bounding-volume AABB
    hi: np.ndarray
    e_cut: float
    keep: np.ndarray         # indices into the input curves
    n: int = dc_field(default=0)


def radial_scale(lengths: np.ndarray, widths: np.ndarray | None, v: float) -> np.ndarray:
    """s = d / (2 w sinh(v/2)) (the I=v surface of a straight flame is w wide at
    mid-height); 1 where no positive width is given."""
    s = np.ones_like(lengths)
    if widths is not None:
        w = np.asarray(widths, dtype=np.float64)
        ok = w > 0
        s[ok] = lengths[ok] / (2.0 * w[ok] * np.sinh(0.5 * v))
    return s


def _pack(fl: FlameSkeletons, prm: FieldParams) -> _Packed:
    prm.validate()
    d_all = fl.lengths
    keep = np.nonzero((fl.counts >= 2) & (d_all > 1e-9))[0]
    off = fl.offsets[keep]
    cnt = fl.counts[keep]
    d = d_all[keep]
    w = None if fl.widths is None else fl.widths[keep]
    s = radial_scale(d, w, prm.isovalue)
    e_cut = inverse_falloff(prm.cutoff, prm.isovalue)
    m = np.minimum(1.0, s * (1.0 + np.exp(-1.0)))
    reach = np.minimum(d / (m * e_cut), prm.max_reach * d)
    # per-curve AABB of the polyline (vectorised with reduceat)
    if keep.size:
        lo = np.minimum.reduceat(fl.points, fl.offsets, axis=0)[keep] if len(fl.points) else np.zeros((0, 3))
        hi = np.maximum.reduceat(fl.points, fl.offsets, axis=0)[keep] if len(fl.points) else np.zeros((0, 3))
    else:
        lo = hi = np.zeros((0, 3))
    lo = lo - reach[:, None]
    hi = hi + reach[:, None]
    return _Packed(pts=from_numpy(Float, fl.points),
                   offset=from_numpy(UInt, off), nseg=from_numpy(UInt, cnt - 1),
                   length=from_numpy(Float, d), scale=from_numpy(Float, s),
                   lo=lo, hi=hi, e_cut=e_cut, keep=keep, n=int(keep.size))


# --------------------------------------------------------------------------- kernel
@dr.syntax
def _contribution(x: Array3f, k: UInt, pk: _Packed, v: float):
    """F(E_k(x')) and F·u_k for query points ``x`` against skeletons ``k``.

    Returns (Float, Float); both are 0 where E < E_c (outside the bounding volume).
    """
    off = dr.gather(UInt, pk.offset, k)
    nseg = dr.gather(UInt, pk.nseg, k)
    d = dr.gather(Float, pk.length, k)
    s = dr.gather(Float, pk.scale, k)
    best = Float(dr.inf)
    z = Float(0.0)
    rr = Float(0.0)
    acc = Float(0.0)
    j = UInt(0)
    while dr.hint(j < nseg, label="skeleton_segments"):
        ia = (off + j) * 3
        a = Array3f(dr.gather(Float, pk.pts, ia), dr.gather(Float, pk.pts, ia + 1),
                    dr.gather(Float, pk.pts, ia + 2))
        ib = ia + 3
        b = Array3f(dr.gather(Float, pk.pts, ib), dr.gather(Float, pk.pts, ib + 1),
                    dr.gather(Float, pk.pts, ib + 2))
        ab = b - a
        L2 = dr.maximum(dr.squared_norm(ab), 1e-20)
        L = dr.sqrt(L2)
        t = dr.dot(x - a, ab) / L2
        lo_t = dr.select(j == 0, -dr.inf, 0.0)
        hi_t = dr.select(j + 1 == nseg, dr.inf, 1.0)
        t = dr.clip(t, lo_t, hi_t)
        dist2 = dr.squared_norm(x - (a + t * ab))
        closer = dist2 < best
        best = dr.select(closer, dist2, best)
        z = dr.select(closer, acc + t * L, z)
        acc += L
        j += 1
    rr = dr.sqrt(best)
    zc = dr.clip(z, 0.0, d)
    r_frame = dr.maximum(rr * s * (1.0 + dr.exp(2.0 * zc / d - 1.0)), 1e-6 * d)
    E = dr.asinh(z / r_frame) - dr.asinh((z - d) / r_frame)
    F = dr.select(E >= pk.e_cut, falloff(E, v), 0.0)
    return F, F * (zc / d)


# --------------------------------------------------------------------------- API
def _pairs_for_points(points: np.ndarray, pk: _Packed, chunk: int = 1 << 22):
    """(point index, skeleton index) pairs with the point inside the skeleton's AABB."""
    pis, kis = [], []
    P = len(points)
    step = max(1, chunk // max(pk.n, 1))
    for p0 in range(0, P, step):          # chunks of points, vectorised inside
        q = points[p0:p0 + step, None, :]
        inside = np.all((q >= pk.lo[None]) & (q <= pk.hi[None]), axis=2)
        pi, ki = np.nonzero(inside)
        pis.append(pi + p0)
        kis.append(ki)
    if not pis:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(pis), np.concatenate(kis)


def evaluate(flames: FlameSkeletons, points: np.ndarray, params: FieldParams | None = None,
             with_height: bool = False):
    """I(x) at (N, 3) world points (numpy in, numpy out, float64 result of a float32 kernel).

    With ``with_height`` also returns the field-weighted normalised height
    u(x) = Σ F_s u_s / Σ F_s (0 where I = 0).
    """
    prm = params or FieldParams()
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pk = _pack(flames, prm)
    I = np.zeros(len(pts))
    U = np.zeros(len(pts))
    if pk.n and len(pts):
        pi, ki = _pairs_for_points(pts, pk)
        if pi.size:
            x = Array3f(*(from_numpy(Float, pts[pi, c]) for c in range(3)))
            F, Fu = _contribution(x, from_numpy(UInt, ki), pk, prm.isovalue)
            Iacc = dr.zeros(Float, len(pts))
            Uacc = dr.zeros(Float, len(pts))
            idx = from_numpy(UInt, pi)
            dr.scatter_reduce(dr.ReduceOp.Add, Iacc, F, idx)
            dr.scatter_reduce(dr.ReduceOp.Add, Uacc, Fu, idx)
            I = np.array(Iacc, dtype=np.float64)
            U = np.array(Uacc, dtype=np.float64)
    if with_height:
        return I, np.where(I > 0, U / np.maximum(I, 1e-30), 0.0)
    return I


@dataclass
class BakedField:
    """I(x) and Σ F u baked on a cell-centred grid over [bbox_min, bbox_max].

    ``texture`` is a 2-channel ``Texture3f`` (channel 0: I, channel 1: Σ F_s u_s),
    tensor layout (nz, ny, nx, 2) so that texture coordinate x indexes nx.
    ``data`` is the same as a numpy (nx, ny, nz, 2) array.
    """

    bbox_min: np.ndarray
    bbox_max: np.ndarray
    voxel: float
    shape: tuple[int, int, int]
    data: np.ndarray
    texture: object
    pairs: int
    params: FieldParams

    @property
    def empty(self) -> bool:
        return self.pairs == 0


def _voxel_size(pk: _Packed, fl: FlameSkeletons, lo, hi, max_voxels: int, voxel: float | None):
    ext = np.maximum(hi - lo, 1e-9)
    h_budget = float((np.prod(ext) / max_voxels) ** (1.0 / 3.0))
    if voxel is not None:
        return max(float(voxel), h_budget)
    # a third of the median flame width (or length/12 without widths)
    d = np.array(pk.length)
    if fl.widths is not None and np.any(fl.widths[pk.keep] > 0):
        want = float(np.median(fl.widths[pk.keep][fl.widths[pk.keep] > 0])) / 3.0
    else:
        want = float(np.median(d)) / 12.0
    return max(want, h_budget)


def bake(flames: FlameSkeletons, params: FieldParams | None = None, *,
         max_voxels: int = 6_000_000, voxel: float | None = None) -> BakedField:
    """Bake I and Σ F u for one frame on a grid covering every bounding volume.

    ``max_voxels`` bounds the grid (the voxel grows to fit); ``voxel`` forces a
    voxel size (stage units) unless that would exceed the budget.
    """
    prm = params or FieldParams()
    pk = _pack(flames, prm)
    if pk.n == 0:
        z = np.zeros((1, 1, 1, 2), np.float32)
        tex = Texture3f(from_numpy(TensorXf, z))
        return BakedField(np.zeros(3), np.ones(3), 1.0, (1, 1, 1), z, tex, 0, prm)
    lo = pk.lo.min(axis=0)
    hi = pk.hi.max(axis=0)
    h = _voxel_size(pk, flames, lo, hi, max_voxels, voxel)
    shape = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
    hi = lo + shape * h
    nx, ny, nz = (int(v) for v in shape)
    # voxel index box of each skeleton's bounding volume (centres inside)
    i0 = np.clip(np.floor((pk.lo - lo) / h - 0.5).astype(np.int64) + 1, 0, shape - 1)
    i1 = np.clip(np.floor((pk.hi - lo) / h - 0.5).astype(np.int64) + 1, 0, shape)
    ext = np.maximum(i1 - i0, 0)
    sizes = np.prod(ext, axis=1)
    total = int(sizes.sum())
    grid_I = dr.zeros(Float, nx * ny * nz)
    grid_U = dr.zeros(Float, nx * ny * nz)
    if total:
        sk = np.repeat(np.arange(pk.n, dtype=np.int64), sizes)
        start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        loc = np.arange(total, dtype=np.int64) - np.repeat(start, sizes)
        ex, ey = ext[sk, 0], ext[sk, 1]
        ii = i0[sk, 0] + loc % ex
        jj = i0[sk, 1] + (loc // ex) % ey
        kk = i0[sk, 2] + loc // (ex * ey)
        lin = (kk * ny + jj) * nx + ii
        x = Array3f(from_numpy(Float, lo[0] + (ii + 0.5) * h),
                    from_numpy(Float, lo[1] + (jj + 0.5) * h),
                    from_numpy(Float, lo[2] + (kk + 0.5) * h))
        F, Fu = _contribution(x, from_numpy(UInt, sk), pk, prm.isovalue)
        idx = from_numpy(UInt, lin)
        dr.scatter_reduce(dr.ReduceOp.Add, grid_I, F, idx)
        dr.scatter_reduce(dr.ReduceOp.Add, grid_U, Fu, idx)
    a = np.stack([np.array(grid_I), np.array(grid_U)], axis=-1).reshape(nz, ny, nx, 2)
    tex = Texture3f(from_numpy(TensorXf, a))
    data = np.ascontiguousarray(a.transpose(2, 1, 0, 3))
    return BakedField(lo, hi, float(h), (nx, ny, nz), data, tex, total, prm)
