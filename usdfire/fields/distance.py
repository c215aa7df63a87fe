"""Signed distance to a density isosurface via the paper's shell volume + fast marching.

Sign convention (Zhao et al. 2003): D > 0 **inside** the material
(density > isovalue), D < 0 outside; |D| in stage units. The outward surface
normal is therefore −∇D.

Steps (all vectorised over the grid; the only loop is over the 26 stencil
offsets):

1. :func:`shell_ranges` — per voxel the paper's three ranges from its
   26-neighbourhood. (min0, max0) is the range of density over the voxel's own
   half-cell: the centre value dc and the link midpoints dm = (dc + dn)/2.
   (min1, max1) is the span of (min0, max0) over the *lower*-density
   neighbours, clamped so max1 ≤ min0; (min−1, max−1) is that over the
   *higher*-density neighbours, clamped so min−1 ≥ max0.
2. :func:`classify` against the isovalue v: SNB (surface: min0 ≤ v ≤ max0),
   INB (inside, v < min0, a lower neighbour straddles v: min1 ≤ v ≤ max1),
   ONB (outside, v > max0, min−1 ≤ v ≤ max−1). Shell = SNB ∪ INB ∪ ONB.
3. :func:`surface_samples` — sub-voxel surface points: the isovalue crossing on
   every link of the 26-neighbourhood (linear interpolation), with the
   normalised density gradient there (trilinear of central differences).
4. :func:`shell_distance` — for each shell voxel the closest point on the
   surface: the foot of the perpendicular on the tangent plane of its nearest
   samples (k-d tree, scipy), falling back to the sample itself when the foot
   leaves the sample's patch or the normal disagrees (sharp features).
5. the rest of the grid by second-order fast marching (scikit-fmm,
   :data:`FMM_ORDER`), the shell voxels then carrying the sub-voxel shell
   values. On a voxelized sphere the L1 error is 0.06 h (first order: 0.19 h;
   docs/validation.md gives 0.05–0.06 h and 0.17–0.18 h).

:func:`update_distance` redoes steps 1–5 only in a box around voxels whose
density changed (as material burns away) and pastes the result back.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
import skfmm
from scipy.spatial import cKDTree

SNB, INB, ONB = 1, 2, 3
_OFFSETS = [o for o in product((-1, 0, 1), repeat=3) if o != (0, 0, 0)]
_LINKS = _OFFSETS[13:]      # one of each ± pair: the 13 link directions of the 26-neighbourhood
#: scikit-fmm's finite-difference order away from the shell (1 or 2)
FMM_ORDER = 2


def _shift(a: np.ndarray, o) -> np.ndarray:
    """a[x + o] with edge replication (neighbour values at offset ``o``)."""
    p = np.pad(a, 1, mode="edge")
    s = tuple(slice(1 + oi, 1 + oi + n) for oi, n in zip(o, a.shape))
    return p[s]


@dataclass
class ShellRanges:
    min0: np.ndarray
    max0: np.ndarray
    min1: np.ndarray   #: +inf where the voxel has no lower-density neighbour
    max1: np.ndarray
    minm1: np.ndarray  #: (min−1, max−1); +inf where no higher-density neighbour
    maxm1: np.ndarray


def shell_ranges(density: np.ndarray) -> ShellRanges:
    """The paper's three ranges per voxel from the 26-neighbourhood. density (nx,ny,nz)."""
    d = np.asarray(density, dtype=np.float64)
    pd = np.pad(d, 1, mode="edge")

    def view(p, o):
        return p[tuple(slice(1 + oi, 1 + oi + n) for oi, n in zip(o, d.shape))]

    min0 = d.copy()
    max0 = d.copy()
    dm = np.empty_like(d)
    for o in _OFFSETS:
        np.add(d, view(pd, o), out=dm)
        dm *= 0.5
        np.minimum(min0, dm, out=min0)
        np.maximum(max0, dm, out=max0)
    p0, p1 = np.pad(min0, 1, mode="edge"), np.pad(max0, 1, mode="edge")
    min1 = np.full(d.shape, np.inf)
    minm1 = np.full(d.shape, np.inf)
    max1 = np.full(d.shape, -np.inf)
    maxm1 = np.full(d.shape, -np.inf)
    for o in _OFFSETS:
        dn = view(pd, o)
        n0, n1 = view(p0, o), view(p1, o)
        lo = dn < d
        hi = dn > d
        np.minimum(min1, n0, out=min1, where=lo)
        np.maximum(max1, n1, out=max1, where=lo)
        np.minimum(minm1, n0, out=minm1, where=hi)
        np.maximum(maxm1, n1, out=maxm1, where=hi)
    np.minimum(max1, min0, out=max1)       # ensure max1 <= min0
    np.maximum(minm1, max0, out=minm1)     # ensure max0 <= min-1
    return ShellRanges(min0, max0, min1, max1, minm1, maxm1)


def classify(r: ShellRanges, isovalue: float) -> np.ndarray:
    """uint8 per voxel: SNB=1 (on the surface), INB=2, ONB=3, 0 elsewhere."""
    v = float(isovalue)
    out = np.zeros(r.min0.shape, dtype=np.uint8)
    snb = (r.min0 <= v) & (v <= r.max0)
    inb = ~snb & (v < r.min0) & (r.min1 <= v) & (v <= r.max1)
    onb = ~snb & (v > r.max0) & (r.minm1 <= v) & (v <= r.maxm1)
    out[snb], out[inb], out[onb] = SNB, INB, ONB
    return out


def density_gradient(density: np.ndarray, h: float) -> np.ndarray:
    """Central-difference gradient (nx,ny,nz,3) per stage unit (one-sided at borders)."""
    g = np.gradient(np.asarray(density, np.float64), h)
    return np.stack(g, axis=-1)


def _trilinear(field: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Trilinear interpolation of field (nx,ny,nz[,c]) at fractional indices (N,3)."""
    shape = np.array(field.shape[:3])
    x = np.clip(idx, 0, shape - 1)
    i0 = np.minimum(np.floor(x).astype(np.int64), shape - 2).clip(0)
    t = x - i0
    out = 0.0
    for c in product((0, 1), repeat=3):
        w = np.prod(np.where(np.array(c), t, 1 - t), axis=1)
        ii = np.minimum(i0 + np.array(c), shape - 1)
        v = field[ii[:, 0], ii[:, 1], ii[:, 2]]
        out = out + (w[:, None] * v if v.ndim == 2 else w * v)
    return out


def surface_samples(density: np.ndarray, isovalue: float, h: float,
                    grad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Isovalue crossings on the 13 link directions: points (M,3) in index units, unit normals (M,3).

    Normals point along +∇density (into the material).
    """
    d = np.asarray(density, np.float64) - float(isovalue)
    pts = []
    for o in _LINKS:
        a_sl = tuple(slice(max(0, -oi), n - max(0, oi)) for oi, n in zip(o, d.shape))
        b_sl = tuple(slice(max(0, oi), n - max(0, -oi)) for oi, n in zip(o, d.shape))
        da, db = d[a_sl], d[b_sl]
        cross = (da * db < 0) | ((da == 0) & (db != 0))
        if not np.any(cross):
            continue
        ii = np.argwhere(cross).astype(np.float64) + np.array([s.start for s in a_sl])
        t = da[cross] / (da[cross] - db[cross])
        pts.append(ii + t[:, None] * np.array(o, dtype=np.float64))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    p = np.concatenate(pts)
    g = density_gradient(density, h) if grad is None else grad
    n = _trilinear(g, p)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return p, n


def shell_distance(density: np.ndarray, isovalue: float, h: float, cls: np.ndarray,
                   k: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Unsigned distance (S,) (stage units) and closest points (S,3) (index units)
    for the shell voxels ``np.argwhere(cls > 0)``, in that order."""
    vox = np.argwhere(cls > 0).astype(np.float64)
    samples, normals = surface_samples(density, isovalue, h)
    if samples.shape[0] == 0 or vox.shape[0] == 0:
        return np.full(vox.shape[0], np.inf), vox.copy()
    k = min(k, samples.shape[0])
    _, nb = cKDTree(samples).query(vox, k=k)
    nb = nb.reshape(vox.shape[0], k)
    c = samples[nb]                                  # (S,k,3)
    n = normals[nb]
    rel = vox[:, None, :] - c
    along = np.sum(rel * n, axis=2)                  # signed offset from the tangent plane
    foot = vox[:, None, :] - along[..., None] * n
    reach = np.linalg.norm(rel, axis=2)
    inside = (cls[cls > 0] == INB) | (np.asarray(density)[cls > 0] > isovalue)
    facing = np.where(inside[:, None], along > 0, along < 0)   # normal agrees with the side
    # foot stays on the sample's patch, and the sample lies within 60° of the normal
    # (where the density has a sharp feature the gradient normal is unreliable)
    ok = (np.linalg.norm(foot - c, axis=2) <= 0.75) & facing & (np.abs(along) >= 0.5 * reach)
    dist = np.where(ok, np.abs(along), reach)
    best = np.argmin(dist, axis=1)
    rows = np.arange(vox.shape[0])
    closest = np.where(ok[rows, best][:, None], foot[rows, best], c[rows, best])
    return dist[rows, best] * h, closest


@dataclass
class DistanceField:
    """Signed distance D (stage units, inside positive) and its shell data."""

    D: np.ndarray            #: (nx,ny,nz) float64; |D| clamped to ``band`` when banded
    cls: np.ndarray          #: (nx,ny,nz) uint8 SNB/INB/ONB/0
    h: float                 #: voxel size, stage units
    band: float | None       #: clamp distance (stage units) or None (full grid)


def _fmm(phi: np.ndarray, h: float, band: float | None) -> np.ndarray:
    """Fast marching (order :data:`FMM_ORDER`) from the phi = 0 contour (scikit-fmm)."""
    if not np.any(phi > 0) or not np.any(phi < 0):
        big = band if band is not None else h * float(sum(phi.shape))
        return np.where(phi > 0, big, -big)
    if band is None:
        return np.asarray(skfmm.distance(phi, dx=h, order=FMM_ORDER), dtype=np.float64)
    d = skfmm.distance(phi, dx=h, order=FMM_ORDER, narrow=band + 2 * h)
    d = np.ma.filled(d, np.nan) if np.ma.isMaskedArray(d) else np.asarray(d)
    d = np.where(np.isnan(d), np.sign(phi) * band, d)
    return np.clip(d, -band, band)


def compute_distance(density: np.ndarray, isovalue: float, h: float,
                     band: float | None = None) -> DistanceField:
    """Shell volume + fast marching over the whole grid.

    density (nx,ny,nz) (any units; the surface is ``density == isovalue``),
    h voxel size (stage units, > 0), band: if given, |D| is clamped there and
    the FMM runs in a narrow band only (faster).
    """
    if not h > 0:
        raise ValueError(f"voxel size must be > 0, got {h}")
    d = np.asarray(density, np.float64)
    phi = d - float(isovalue)
    D = _fmm(phi, h, band)
    cls = classify(shell_ranges(d), isovalue)
    dist, _ = shell_distance(d, isovalue, h, cls)
    shell = cls > 0
    sign = np.where(phi[shell] >= 0, 1.0, -1.0)
    vals = sign * dist
    if band is not None:
        vals = np.clip(vals, -band, band)
    finite = np.isfinite(vals)
    Ds = D[shell]
    Ds[finite] = vals[finite]
    D[shell] = Ds
    return DistanceField(D=D, cls=cls, h=float(h), band=band)


def update_distance(field: DistanceField, density: np.ndarray, isovalue: float,
                    changed: np.ndarray) -> DistanceField:
    """Recompute ``field`` locally around voxels where ``changed`` is True.

    Needs a banded field: within ``band`` the result equals a full recompute,
    because the box is padded by band + 3 voxels, enough for every surface
    within reach of the pasted region.
    """
    if field.band is None:
        return compute_distance(density, isovalue, field.h, None)
    idx = np.argwhere(changed)
    if idx.size == 0:
        return field
    r = int(np.ceil(field.band / field.h))
    lo_in = np.maximum(idx.min(0) - r - 1, 0)
    hi_in = np.minimum(idx.max(0) + r + 2, np.array(density.shape))
    lo = np.maximum(lo_in - r - 3, 0)
    hi = np.minimum(hi_in + r + 3, np.array(density.shape))
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    sub = compute_distance(np.asarray(density)[box], isovalue, field.h, field.band)
    inner = tuple(slice(a - l, b - l) for a, b, l in zip(lo_in, hi_in, lo))
    dst = tuple(slice(a, b) for a, b in zip(lo_in, hi_in))
    D = field.D.copy()
    cls = field.cls.copy()
    D[dst] = sub.D[inner]
    cls[dst] = sub.cls[inner]
    return DistanceField(D=D, cls=cls, h=field.h, band=field.band)


def sample(D: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Trilinear D at fractional voxel indices (N,3)."""
    return _trilinear(D, idx)


def sample_gradient(D: np.ndarray, idx: np.ndarray, h: float) -> np.ndarray:
    """∇D (per stage unit... dimensionless for a distance) at fractional indices (N,3):
    the exact gradient of the trilinear interpolant, (N,3)."""
    shape = np.array(D.shape)
    x = np.clip(idx, 0, shape - 1)
    i0 = np.minimum(np.floor(x).astype(np.int64), shape - 2).clip(0)
    t = x - i0
    g = np.zeros((idx.shape[0], 3))
    for c in product((0, 1), repeat=3):
        ca = np.array(c)
        ii = i0 + ca
        v = D[ii[:, 0], ii[:, 1], ii[:, 2]]
        wt = np.where(ca, t, 1 - t)           # (N,3)
        dw = np.where(ca, 1.0, -1.0)          # d wt / dt per axis
        for a in range(3):
            other = [b for b in range(3) if b != a]
            g[:, a] += v * dw[a] * wt[:, other[0]] * wt[:, other[1]]
    return g / h
