"""Fire-front points on the virtual isosurface D = 0 (no mesh is extracted).

Positions are fractional voxel indices (world = origin + idx·h). One step
(Zhao et al. 2003, §4), for every point at once:

1. tangent plane: n = −∇D/|∇D| (outward; D is inside-positive), ∇D the exact
   gradient of the trilinear interpolant;
2. forward velocity from the current direction, the direction away from the
   burnt region (the front's outward normal in the surface, so the front never
   turns back) and the LBM wind w: d = dir + away + ½ k_w w / U_ref;
3. projected into the tangent plane and normalised; speed |v| from
   :class:`usdfire.fields.speed.SpeedModel` (fuel, oxygen, wind along d,
   slope of d), the same formula as the surface fronts;
4. target p + v dt, then the closest isosurface point p ← p − D ∇D/|∇D|²
   (two Newton steps).

Burn-time bookkeeping (docs/design.md's arrival-time field, per voxel): a point
stamps the material voxels nearest to the segment it swept with the current time
and its id. A point dies when it leaves the surface (|D| > h after projection),
reaches fuel-free voxels, or enters a voxel another point stamped more than a
grace time ago (two fronts met). :func:`respawn` puts new points on the
boundary of the burnt region wherever no live point is within one voxel, so
merging, splitting and growth keep ~1-voxel spacing; :func:`thin` removes
points closer than 0.4 voxel.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.spatial import cKDTree

from usdfire.fields.distance import sample, sample_gradient

NEVER = np.inf


@dataclass
class FrontPoints:
    pos: np.ndarray     #: (N,3) fractional voxel indices
    dir: np.ndarray     #: (N,3) unit tangent direction of motion
    ids: np.ndarray     #: (N,) int64 unique ids (stamp owners)
    next_id: int = 0

    @classmethod
    def empty(cls) -> "FrontPoints":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64), 0)

    def __len__(self) -> int:
        return int(self.pos.shape[0])

    def add(self, pos: np.ndarray, dirs: np.ndarray) -> None:
        k = pos.shape[0]
        self.pos = np.concatenate([self.pos, pos])
        self.dir = np.concatenate([self.dir, dirs])
        self.ids = np.concatenate([self.ids, self.next_id + np.arange(k)])
        self.next_id += k

    def keep(self, mask: np.ndarray) -> None:
        self.pos, self.dir, self.ids = self.pos[mask], self.dir[mask], self.ids[mask]


def project_to_surface(D: np.ndarray, pos: np.ndarray, h: float, iters: int = 2) -> np.ndarray:
    """Closest point on D = 0: p ← p − D(p) ∇D/|∇D|² (index units in and out)."""
    p = np.array(pos, float)
    hi = np.array(D.shape, float) - 1
    for _ in range(iters):
        g = sample_gradient(D, p, h)                       # per stage unit
        d = sample(D, p)                                   # stage units
        gl = np.maximum(np.linalg.norm(g, axis=1), 1e-12)
        # Newton step |D|/|∇D| along ∇D, at most 1.5 |D| (|∇D| ~ 1 for a distance;
        # near the band's edge the gradient fades and the raw step would explode)
        step = np.minimum(np.abs(d) / gl, 1.5 * np.abs(d)) * np.sign(d)
        p = np.clip(p - (step / gl)[:, None] * g / h, 0, hi)
    return p


def _tangent(v: np.ndarray, n: np.ndarray) -> np.ndarray:
    t = v - np.sum(v * n, axis=1, keepdims=True) * n
    ln = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, ln, out=np.zeros_like(t), where=ln > 1e-12)


def outward_normal(D: np.ndarray, pos: np.ndarray, h: float) -> np.ndarray:
    g = -sample_gradient(D, pos, h)
    ln = np.linalg.norm(g, axis=1, keepdims=True)
    return np.divide(g, ln, out=np.zeros_like(g), where=ln > 1e-12)


def away_from_burnt(ignited: np.ndarray) -> np.ndarray:
    """(nx,ny,nz,3): −∇ of the ignited indicator (points from burnt to unburnt)."""
    return -np.stack(np.gradient(ignited.astype(np.float32)), axis=-1)


def _nearest_voxel(pos: np.ndarray, shape) -> np.ndarray:
    return np.clip(np.rint(pos).astype(np.int64), 0, np.array(shape) - 1)


def stamp(t_ign: np.ndarray, owner: np.ndarray, fuel_mask: np.ndarray, a: np.ndarray,
          b: np.ndarray, ids: np.ndarray, t: float) -> None:
    """Mark the unburnt fuel voxels nearest to points sampled every ½ voxel along a→b."""
    shape = np.array(t_ign.shape)
    seg = np.linalg.norm(b - a, axis=1)
    nseg = int(np.clip(np.ceil(seg.max(initial=0) / 0.5), 1, 8))
    for s in np.linspace(0.0, 1.0, nseg + 1):
        ii = np.clip(np.rint(a + s * (b - a)).astype(np.int64), 0, shape - 1)
        ix = (ii[:, 0], ii[:, 1], ii[:, 2])
        new = fuel_mask[ix] & ~np.isfinite(t_ign[ix])
        if np.any(new):
            sel = tuple(x[new] for x in ix)
            t_ign[sel] = t
            owner[sel] = ids[new]


def advance(front: FrontPoints, D: np.ndarray, h: float, dt: float, t: float,
            wind_idx, speed_fn, t_ign: np.ndarray, stamp_owner: np.ndarray,
            fuel_mask: np.ndarray, away: np.ndarray, wind_factor: float,
            wind_ref: float) -> np.ndarray:
    """Move every point one step; returns the speeds (N,) stage units/s.

    wind_idx(pos) -> (N,3) stage units/s; speed_fn(pos, dirs) -> (N,) stage units/s.
    """
    if len(front) == 0:
        return np.zeros(0)
    p0 = front.pos
    n = outward_normal(D, p0, h)
    w = wind_idx(p0 + 1.5 * n)          # the air just outside (the wall itself is no-slip)
    aw = sample(away, p0)
    la = np.linalg.norm(aw, axis=1, keepdims=True)
    aw = np.divide(aw, la, out=np.zeros_like(aw), where=la > 1e-6)
    d = _tangent(front.dir + aw + 0.5 * wind_factor * w / wind_ref, n)
    # never turn back into the burnt region
    back = np.sum(d * aw, axis=1) < 0
    d[back] = _tangent(aw[back], n[back])
    lost = np.linalg.norm(d, axis=1) < 0.5
    d[lost] = _tangent(front.dir[lost], n[lost])
    s = speed_fn(p0, d)
    target = p0 + d * (s * dt / h)[:, None]
    p1 = project_to_surface(D, target, h)
    stamp(t_ign, stamp_owner, fuel_mask, p0, p1, front.ids, t)
    # death: off the surface, out of fuel, or into another point's old swath
    off = np.abs(sample(D, p1)) > h
    vox = _nearest_voxel(p1, D.shape)
    vx = (vox[:, 0], vox[:, 1], vox[:, 2])
    grace = 2.5 * h / np.maximum(s, 1e-9) + 2 * dt
    merged = (stamp_owner[vx] != front.ids) & (t - t_ign[vx] > grace)
    # no fuel within the cell around p1
    i0 = np.floor(p1).astype(np.int64)
    fuel_near = np.zeros(len(front), bool)
    for c in product((0, 1), repeat=3):
        ii = np.clip(i0 + np.array(c), 0, np.array(D.shape) - 1)
        fuel_near |= fuel_mask[ii[:, 0], ii[:, 1], ii[:, 2]]
    jumped = np.linalg.norm(p1 - p0, axis=1) > 2.0 * s * dt / h + 1.0
    dead = off | merged | ~fuel_near | lost | jumped
    front.pos, front.dir = p1, d
    front.keep(~dead)
    return s[~dead]


def thin(front: FrontPoints, min_spacing: float = 0.4) -> None:
    """Remove the later point of every pair closer than ``min_spacing`` voxels."""
    if len(front) < 2:
        return
    pairs = cKDTree(front.pos).query_pairs(min_spacing, output_type="ndarray")
    if pairs.size:
        kill = np.zeros(len(front), bool)
        kill[pairs.max(axis=1)] = True
        front.keep(~kill)


def boundary_voxels(t_ign: np.ndarray, surface: np.ndarray, fuel_mask: np.ndarray) -> np.ndarray:
    """Ignited surface fuel voxels with an unignited surface fuel voxel among their 26 neighbours."""
    burnt = np.isfinite(t_ign) & surface
    unb = ~np.isfinite(t_ign) & surface & fuel_mask
    pu = np.pad(unb, 1)
    near_unb = np.zeros_like(unb)
    for o in product((-1, 0, 1), repeat=3):
        if o != (0, 0, 0):
            near_unb |= pu[tuple(slice(1 + oi, 1 + oi + n) for oi, n in zip(o, unb.shape))]
    return np.argwhere(burnt & near_unb)


def fill_holes(t_ign: np.ndarray, surface: np.ndarray, fuel_mask: np.ndarray, t: float) -> int:
    """Ignite unburnt surface fuel voxels whose surface-fuel 6-neighbours are all burnt
    (one-voxel holes between neighbouring swaths); returns the count."""
    cand = surface & fuel_mask & ~np.isfinite(t_ign)
    if not np.any(cand):
        return 0
    burnt = np.isfinite(t_ign)
    other = surface & fuel_mask
    pb, po = np.pad(burnt, 1), np.pad(other, 1)
    ok = np.ones_like(cand)
    nb = np.zeros(cand.shape, np.int32)
    for a in range(3):
        for sgn in (-1, 1):
            sl = [slice(1, 1 + m) for m in cand.shape]
            sl[a] = slice(1 + sgn, 1 + sgn + cand.shape[a])
            o, b = po[tuple(sl)], pb[tuple(sl)]
            ok &= ~o | b
            nb += b
    new = cand & ok & (nb >= 3)     # surrounded: a hole between swaths, not an edge tip
    t_ign[new] = t
    return int(new.sum())


def respawn(front: FrontPoints, D: np.ndarray, h: float, t_ign: np.ndarray,
            surface: np.ndarray, fuel_mask: np.ndarray, away: np.ndarray,
            spacing: float = 1.0, max_new: int = 20000) -> int:
    """Seed points on the burnt region's boundary where none is within ``spacing`` voxels."""
    cand = boundary_voxels(t_ign, surface, fuel_mask).astype(float)
    if cand.shape[0] == 0:
        return 0
    p = project_to_surface(D, cand, h)
    ok = np.abs(sample(D, p)) <= 0.5 * h
    p = p[ok]
    if len(front) and p.shape[0]:
        dist, _ = cKDTree(front.pos).query(p, k=1)
        p = p[dist > spacing]
    if p.shape[0] == 0:
        return 0
    # greedy spacing among the new points themselves
    keep = np.ones(p.shape[0], bool)
    pairs = cKDTree(p).query_pairs(spacing, output_type="ndarray")
    if pairs.size:
        keep[pairs.max(axis=1)] = False
    p = p[keep][:max_new]
    n = outward_normal(D, p, h)
    aw = sample(away, p)
    d = _tangent(aw, n)
    front.add(p, d)
    return int(p.shape[0])


def ignite(front: FrontPoints, D: np.ndarray, h: float, seeds_idx: np.ndarray, t: float,
           t_ign: np.ndarray, stamp_owner: np.ndarray, fuel_mask: np.ndarray) -> np.ndarray:
    """Project seeds to the surface, stamp them and add them as points; returns projected seeds.

    A seed first jumps to the nearest surface fuel voxel (seeds may lie beyond
    the distance band), then to the closest isosurface point.
    """
    seeds = np.asarray(seeds_idx, float).reshape(-1, 3)
    surf = np.argwhere((np.abs(D) <= 0.87 * h) & fuel_mask).astype(float)
    if surf.shape[0] == 0:
        return np.zeros((0, 3))
    _, k = cKDTree(surf).query(seeds, k=1)
    p = project_to_surface(D, surf[k], h, iters=4)
    n = outward_normal(D, p, h)
    # the front starts as a ring of 8 points one voxel around each seed, moving outward
    ref = np.where(np.abs(n[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    t1 = _tangent(ref, n)
    t2 = np.cross(n, t1)
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    radial = (np.cos(ang)[None, :, None] * t1[:, None, :] +
              np.sin(ang)[None, :, None] * t2[:, None, :]).reshape(-1, 3)
    centre = np.repeat(p, 8, axis=0)
    ring = project_to_surface(D, centre + radial, h)
    d = _tangent(radial, outward_normal(D, ring, h))
    # stamp the surface voxels within one voxel of each seed
    near = np.argwhere((np.abs(D) <= h) & fuel_mask)
    if near.shape[0]:
        hit = cKDTree(p).query(near.astype(float), k=1)[0] <= 1.0
        sel = tuple(near[hit].T)
        fresh = ~np.isfinite(t_ign[sel])
        t_ign[tuple(x[fresh] for x in sel)] = t
        stamp_owner[tuple(x[fresh] for x in sel)] = front.next_id
    front.add(ring, d)
    return p
