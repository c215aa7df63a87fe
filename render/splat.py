"""Flame particles splatted into an emissive volume; remaining material as an absorbing one.

Zhao et al. 2003 render the flame particles as splats (Westover) whose colour
depends on the distance from the splat's centre, so each particle reads as one
small flame in coloured layers (innermost = hottest colour). Here each
particle adds, to every voxel within its radius r (= width/2, stage units),

    emission += intensity · k(ρ) · colour(ρ) · (T − T_amb)/(T_peak − T_amb),  ρ = |x − p| / r,

with the smooth kernel k(ρ) = (1 − ρ²)² and colour(ρ) the layer whose
threshold band holds ρ (``layer_thresholds`` normalised to the largest, the
innermost colour first). Emission is radiance per stage unit (linear RGB);
``sigma_t`` of the flame volume is a small extinction ∝ the splat weight.

The remaining material of each voxel fuel becomes a non-emissive volume with
extinction ``density_scale · density`` per stage unit and a flat albedo.
Both are :class:`usdfire.render.volumes.EmissiveVolume` for the integrator. Numpy only
(no mitsuba needed), vectorised over particles, looping over the stencil.
"""
from __future__ import annotations

from itertools import product

import numpy as np

from usdfire.model import AMBIENT_K
from usdfire.render.volumes import EmissiveVolume


def _bbox(grid_origin, voxel_size, shape):
    lo = np.asarray(grid_origin, float) - 0.5 * voxel_size
    return lo, lo + np.asarray(shape) * voxel_size


def splat_particles(positions: np.ndarray, widths: np.ndarray, temperature: np.ndarray,
                    origin: np.ndarray, voxel_size: float, shape: tuple[int, int, int], *,
                    layer_colors: np.ndarray | None = None,
                    layer_thresholds: np.ndarray | None = None, intensity: float = 1.0,
                    t_ambient: float = AMBIENT_K, t_peak: float = 1400.0,
                    extinction: float = 0.5, name: str = "Particles") -> EmissiveVolume:
    """Splat particles (N,3) with widths (N,) and temperatures (N,) K into a grid
    whose voxel (0,0,0) is centred at ``origin``."""
    colors = np.asarray(layer_colors if layer_colors is not None else
                        [[1.0, 0.9, 0.6], [1.0, 0.55, 0.1], [0.8, 0.15, 0.02]], float)
    thr = np.asarray(layer_thresholds if layer_thresholds is not None else [0.5, 1.0, 2.0], float)
    if colors.ndim != 2 or colors.shape[1] != 3 or thr.shape[0] != colors.shape[0]:
        raise ValueError(f"{name}: layer_colors {colors.shape} and layer_thresholds {thr.shape} "
                         f"must give one RGB colour per threshold")
    if np.any(np.diff(thr) <= 0) or thr[0] <= 0:
        raise ValueError(f"{name}: layer_thresholds must be positive and increasing, got {thr}")
    edges = thr / thr[-1]                               # layer k covers rho <= edges[k]
    shape = tuple(int(s) for s in shape)
    em = np.zeros(shape + (3,), np.float64)
    wsum = np.zeros(shape, np.float64)
    p = np.asarray(positions, float).reshape(-1, 3)
    if p.shape[0]:
        r = np.maximum(0.5 * np.asarray(widths, float).reshape(-1), 1e-9)
        heat = np.clip((np.asarray(temperature, float) - t_ambient) / (t_peak - t_ambient), 0, None)
        c = (p - origin) / voxel_size                   # fractional indices
        reach = int(np.ceil(r.max() / voxel_size))
        base = np.rint(c).astype(np.int64)
        for o in product(range(-reach, reach + 1), repeat=3):
            idx = base + np.array(o)
            inside = np.all((idx >= 0) & (idx < np.array(shape)), axis=1)
            rho = np.linalg.norm(idx - c, axis=1) * voxel_size / r
            m = inside & (rho < 1.0)
            if not np.any(m):
                continue
            k = (1 - rho[m] ** 2) ** 2
            layer = np.minimum(np.searchsorted(edges, rho[m]), len(edges) - 1)
            val = (intensity * k * heat[m])[:, None] * colors[layer]
            ii = tuple(idx[m].T)
            np.add.at(em, ii, val)
            np.add.at(wsum, ii, k)
    lo, hi = _bbox(origin, voxel_size, shape)
    return EmissiveVolume(name=name, bbox_min=lo, bbox_max=hi,
                          sigma_t=(extinction * wsum).astype(np.float32),
                          albedo=np.zeros(3, np.float32), emission=em.astype(np.float32))


def material_volume(density: np.ndarray, origin: np.ndarray, voxel_size: float, *,
                    albedo=(0.45, 0.3, 0.18), density_scale: float = 200.0,
                    name: str = "Burn") -> EmissiveVolume:
    """Remaining material as an absorbing/scattering volume (no emission; not fire,
    so light baked into it later stays out of the ``fire`` layer)."""
    d = np.asarray(density, np.float32)
    lo, hi = _bbox(origin, voxel_size, d.shape)
    return EmissiveVolume(name=name, bbox_min=lo, bbox_max=hi,
                          sigma_t=(density_scale * np.clip(d, 0, None)).astype(np.float32),
                          albedo=np.asarray(albedo, np.float32),
                          emission=np.zeros(d.shape + (3,), np.float32), fire=False)
