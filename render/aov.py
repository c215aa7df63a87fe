"""The layers of one rendered frame (beauty, alpha, fire, albedo, normal, depth)
and their EXR channel names.

Channel naming follows OpenEXR's layer convention as Nuke reads it
(``layer.channel``; a channel with no layer belongs to the main ``rgba``
layer, and ``R/G/B/A`` map to Nuke's red/green/blue/alpha in any layer):

========================  =====================================================
channels                  what
========================  =====================================================
``R G B``                 beauty, linear, scene-referred (denoised with --denoise)
``A``                     alpha: 1 where a surface or a flame layer covers the
                          sample, the volumes' opacity 1 − T elsewhere, 0 on
                          empty background; box/Gaussian filtered like RGB
``fire.R fire.G fire.B``  emission of flames, hot gas and voxel-fire particles
                          alone, attenuated as in the beauty, no surfaces
``albedo.R .G .B``        diffuse albedo of the first surface hit, [0, 1]
``normal.R .G .B``        world-space shading normal (x, y, z) of the first hit,
                          facing the camera, [-1, 1]; 0 on background
``depth.Z``               camera distance to the first surface, stage units,
                          averaged over the pixel's surface samples; 0 where no
                          surface is hit (Nuke's ``depth`` layer)
``raw.R .G .B``           the beauty before denoising (``--aov raw``)
========================  =====================================================

The beauty on background pixels holds what the camera sees there (the dome
light); it is not multiplied by alpha. Over a plate, use the ``fire`` layer
with a *plus*, or ``A`` to hold out the surfaces.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: EXR channel names per layer, in the order they are written
LAYER_CHANNELS = {
    "rgb": ("R", "G", "B"),
    "alpha": ("A",),
    "fire": ("fire.R", "fire.G", "fire.B"),
    "albedo": ("albedo.R", "albedo.G", "albedo.B"),
    "normal": ("normal.R", "normal.G", "normal.B"),
    "depth": ("depth.Z",),
    "raw": ("raw.R", "raw.G", "raw.B"),
}


@dataclass
class FrameLayers:
    """One frame: (H, W, 3) / (H, W) float32 arrays, linear; None = not rendered."""

    rgb: np.ndarray
    alpha: np.ndarray | None = None
    fire: np.ndarray | None = None
    albedo: np.ndarray | None = None
    normal: np.ndarray | None = None
    depth: np.ndarray | None = None
    raw: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.rgb.shape[:2])

    def channels(self) -> list[tuple[str, np.ndarray]]:
        """(EXR channel name, (H, W) float32 plane) for every layer present."""
        out = []
        for layer, names in LAYER_CHANNELS.items():
            a = getattr(self, layer)
            if a is None:
                continue
            a = np.asarray(a, np.float32)
            planes = [a] if a.ndim == 2 else [a[..., c] for c in range(a.shape[-1])]
            out.extend(zip(names, planes))
        return out


def layers_from_film(img: np.ndarray) -> FrameLayers:
    """Split the film of a render with ``aovs`` on: (H, W, 3 + 12) channels
    R, G, B then :data:`usdfire.render.integrator.AOV_CHANNELS` → :class:`FrameLayers`.

    Depth is the filtered (distance × hit) over the filtered hit mask, i.e.
    the mean distance of the pixel's surface samples (0 where none hit)."""
    img = np.asarray(img, np.float32)
    if img.ndim != 3 or img.shape[-1] != 15:
        raise ValueError(f"film with AOVs must have 15 channels, got shape {img.shape}")
    hit = img[..., 14]
    depth = np.divide(img[..., 12], hit, out=np.zeros_like(hit), where=hit > 1e-6)
    return FrameLayers(rgb=img[..., 0:3].copy(), alpha=np.clip(img[..., 13], 0.0, 1.0),
                       fire=np.maximum(img[..., 3:6], 0.0), albedo=np.clip(img[..., 6:9], 0.0, 1.0),
                       normal=np.clip(img[..., 9:12], -1.0, 1.0), depth=depth)
