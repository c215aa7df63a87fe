"""Consumption of burning voxels: material only ever decreases.

A voxel is *burning* from its ignition time until its material is gone. It
loses material at the constant rate ρ₀ / burnDuration (ρ₀ its initial
normalised density), so a full voxel burns out in ``fire:fuel:burnDuration``
seconds. Once a voxel's material drops below iso/5 it is burnt through, and
the unignited fuel voxels it uncovers (its 6 neighbours) ignite: the fire
eats inward about one voxel per 0.9 burnDuration.
Non-combustible (inert) material is never touched; emptied voxels become
fluid cells for the LBM (see :meth:`VoxelDomain.solid`).
"""
from __future__ import annotations

import numpy as np

from usdfire.voxel.domain import ISO

#: a voxel is burnt through (uncovers its neighbours) below this normalised density;
#: iso/5, so a surface voxel that starts just above the isovalue must still burn
#: most of its material first (else the fire would race along the surface skin)
BURNT_THROUGH = 0.2 * ISO


def burning(material: np.ndarray, t_ign: np.ndarray, t: float) -> np.ndarray:
    """Voxels ignited at or before t that still hold material."""
    return (t_ign <= t) & (material > 0)


def consume(material: np.ndarray, initial: np.ndarray, burn_duration: np.ndarray,
            t_ign: np.ndarray, t: float, dt: float) -> np.ndarray:
    """Burn for dt seconds in place; returns the mask of voxels whose material changed.

    material, initial (nx,ny,nz) normalised density; burn_duration seconds (inf:
    never burns); t_ign ignition time (s, inf: not ignited).
    """
    if dt < 0:
        raise ValueError(f"consume: dt must be >= 0, got {dt}")
    b = burning(material, t_ign, t) & np.isfinite(burn_duration)
    rate = np.zeros_like(material)
    rate[b] = np.maximum(initial[b], ISO) / burn_duration[b]
    new = np.maximum(material - rate * dt, 0.0).astype(material.dtype)
    changed = new != material
    material[...] = np.minimum(material, new)   # monotone by construction
    return changed


def expose(material: np.ndarray, initial: np.ndarray, t_ign: np.ndarray, fuel_mask: np.ndarray,
           t: float) -> int:
    """Ignite unignited fuel next to ignited voxels burnt through (from >= iso to < iso/5).

    Voxels that started below the isovalue (the soft skin outside the surface)
    do not count: the fire creeps over the surface only with the front points.
    Returns the number of voxels ignited."""
    through = np.isfinite(t_ign) & (material < BURNT_THROUGH) & (initial >= ISO)
    p = np.pad(through, 1)
    n = np.zeros_like(through)
    sh = through.shape
    for a in range(3):
        for s in (-1, 1):
            sl = [slice(1, 1 + m) for m in sh]
            sl[a] = slice(1 + s, 1 + s + sh[a])
            n |= p[tuple(sl)]
    new = n & fuel_mask & ~np.isfinite(t_ign) & (material > 0)
    t_ign[new] = t
    return int(new.sum())
