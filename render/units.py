"""One place where the renderer's lengths meet the stage's units.

Radiometry in the renderer is unit free as long as every length is in the same
unit: radiance (nits) does not depend on it, and the irradiance an area light
gives is its radiance times a solid angle. What does depend on the unit is a
quantity *per length* or *per area* that the renderer makes up itself:

* extinction of the simulated volumes (smoke, remaining material, particle
  splats) is defined **per metre** (so a cm stage's smoke is as dense as the
  same smoke in a metre stage) and converted here to per stage unit;
* the flames' light on surfaces: the flames' intensity is their emission as
  rendered integrated over their volume (:func:`flame_field_intensity`, stage
  units² · nits; before the field is baked, a flame's body radiance times
  width × length, :func:`flame_radiance`), so a point emitter of intensity I
  gives the irradiance I / r² with r in stage units, the same in any unit;
* the march step, the flame radius ℓ and the occupancy grid follow the baked
  field's voxel and the flames' own widths, which are stage lengths already
  (a scene scaled with its units gives the same step count).

:class:`RenderUnits` holds ``metersPerUnit`` and does these conversions; the
renderer takes it from :class:`usdfire.render_model.RenderFrame`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RenderUnits:
    """``meters_per_unit``: the stage's metersPerUnit (> 0)."""

    meters_per_unit: float = 1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.meters_per_unit) and self.meters_per_unit > 0):
            raise ValueError(f"metersPerUnit must be > 0, got {self.meters_per_unit}")

    def per_stage_unit(self, per_metre: float) -> float:
        """A coefficient per metre (extinction, 1/m) → per stage unit."""
        return float(per_metre) * self.meters_per_unit

    @staticmethod
    def flame_intensity(radiance: np.ndarray, width: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Radiant intensity (stage units² · nits) of flames of ``radiance`` (…, 3) seen
        side on, with projected area width · length (stage units): I = L · w · d."""
        return np.asarray(radiance) * (np.asarray(width) * np.asarray(length))[..., None]

    @staticmethod
    def march_step(voxel: float, step: float = 0.0) -> float:
        """The ray-march step: ``step`` (stage units) when > 0, else half the field's voxel."""
        return float(step) if step > 0 else 0.5 * float(voxel)


def flame_radiance(look, layer_emission=(1.6, 1.0, 0.6), layer_opacity=(0.5, 0.3, 0.15)) -> np.ndarray:
    """(3,) radiance of a flame seen through its width, as the layered-flames
    integrator renders it: a homogeneous layer of emission ε = A g_k C_k / ℓ and
    extinction σ = o_k / ℓ crossed over ℓ (the flame width) gives
    L = A g_k C_k (1 − e^{−o_k}) / o_k; the middle layer (the body of the flame)."""
    cols = np.asarray(look.layer_colors, dtype=np.float64).reshape(-1, 3)
    k = min(1, len(cols) - 1)
    g = layer_emission[min(k, len(layer_emission) - 1)]
    o = layer_opacity[min(k, len(layer_opacity) - 1)]
    thick = (1.0 - np.exp(-o)) / o if o > 0 else 1.0
    return float(look.intensity) * g * thick * cols[k]


def flame_field_intensity(baked, look, ref_length: float, layer_emission=(1.6, 1.0, 0.6),
                          layer_opacity=(0.5, 0.3, 0.15), cooling: float = 0.8,
                          tip_color=(1.0, 0.28, 0.06)) -> np.ndarray:
    """(3,) radiant intensity of the baked flames as the integrator renders them
    (stage units² · nits): the emission per unit length ε of every voxel of
    :class:`usdfire.render.field.BakedField` (the integrator's layer model: ε = A g_k C_k
    cool(u) / ℓ in the innermost layer k with I ≥ θ_k) integrated over the
    volume, ∫ ε dV, which is the intensity of an optically thin emitter, times the
    escape fraction (1 − e^{−o})/o of the middle layer's optical depth o (the
    flame absorbs some of its own light). Units: ∝ voxel³ / ℓ, a length², so the
    irradiance I / r² it gives is the same in any unit."""
    data = np.asarray(baked.data)
    I = data[..., 0]
    th = np.asarray(look.layer_thresholds, dtype=np.float64).reshape(-1)
    cols = np.asarray(look.layer_colors, dtype=np.float64).reshape(-1, 3)
    if th.size == 0 or not ref_length > 0:
        return np.zeros(3)
    live = np.nonzero(I >= th.min())
    Iv = I[live].astype(np.float64)
    sv = data[..., 1][live].astype(np.float64)
    e = np.zeros((Iv.size, 3))
    done = np.zeros(Iv.size, bool)
    for k in range(th.size):                     # innermost first, as the integrator
        here = ~done & (Iv >= th[k])
        g = layer_emission[min(k, len(layer_emission) - 1)]
        e[here] = float(look.intensity) * g * cols[min(k, len(cols) - 1)] / ref_length
        done |= here
    u = np.clip(sv / np.maximum(Iv, 1e-12), 0.0, 1.0)
    tip = np.asarray(tip_color, dtype=np.float64)
    cool = 1.0 + (tip - 1.0) * (cooling * u * np.sqrt(u))[:, None]
    o = layer_opacity[min(1, len(layer_opacity) - 1)]
    escape = (1.0 - np.exp(-o)) / o if o > 0 else 1.0
    return (e * cool).sum(axis=0) * float(baked.voxel) ** 3 * escape
