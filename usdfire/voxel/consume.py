"""Consumption of burning voxels: material only ever decreases.

A voxel is *burning* from its ignition time until its material is gone. It
loses material at the constant rate ρ₀ / burnDuration (ρ₀ its initial
normalised density), so a full voxel burns out in ``fire:fuel:burnDuration``
seconds. Once a voxel's material drops below the isovalue the surface has
receded past it, and the unignited fuel voxels it uncovers (its 6 neighbours)
ignite: the fire eats inward at about h / (burnDuration · (1 − iso/ρ₀)).
Non-combustible (inert) material is never touched; emptied voxels become
fluid cells for the LBM (see :meth:`VoxelDomain.solid`).
"""
from __future__ import annotations

import numpy as np

from usdfire.voxel.domain import ISO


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


def expose(material: np.ndarray, t_ign: np.ndarray, fuel_mask: np.ndarray, t: float) -> int:
    """Ignite unignited fuel next to ignited voxels burnt below the isovalue; returns count."""
    through = np.isfinite(t_ign) & (material < ISO)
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
