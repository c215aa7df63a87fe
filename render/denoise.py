"""Denoising a frame with Intel Open Image Denoise (``pyoidn``).

OIDN's ``RT`` filter takes the HDR beauty plus two auxiliary images, the
first hit's albedo and world-space normal, and expects every pixel to hold
independent noise: render with a box reconstruction filter (one sample
feeds one pixel) when denoising, as :func:`usdfire.render.frame.render_layers` does.
A wide filter (the Gaussian used otherwise) spreads each sample over several
pixels and the noise reaches the denoiser as blobs it cannot tell from
detail.

What is denoised: the beauty minus the fire layer (surfaces and lit
material, the part that carries the shadow-ray noise) with the albedo and
normal; the fire layer is added back as rendered. The flames are emission in
front of the surfaces, so the surfaces' albedo and normal describe the wrong
thing for them, and their noise is small (one jittered march per sample):
measured on the burning sphere at 96×72, 4 spp, against 1024 spp, the fire
carries 0.02 of the raw RMSE of 0.31, and denoising it too made the result
no better while it smeared light into the exactly-zero parts of the fire
layer. Quality against spp is measured by
``tests/render/test_render_denoise.py`` and tabled in the README.
"""
from __future__ import annotations

import numpy as np

from usdfire.render.aov import FrameLayers


def oidn_denoise(color: np.ndarray, albedo: np.ndarray | None = None,
                 normal: np.ndarray | None = None, quality: str = "high") -> np.ndarray:
    """One OIDN ``RT`` pass on an (H, W, 3) linear HDR image (≥ 0); albedo in
    [0, 1] and normal in [-1, 1] are optional (normal needs albedo)."""
    try:
        import pyoidn
    except ImportError as e:  # pragma: no cover - a runtime dependency
        raise ValueError(f"--denoise needs the pyoidn package ({e})") from None
    c = np.ascontiguousarray(np.maximum(color, 0.0), dtype=np.float32)
    a = None if albedo is None else np.ascontiguousarray(np.clip(albedo, 0, 1), dtype=np.float32)
    n = None if normal is None else np.ascontiguousarray(np.clip(normal, -1, 1), dtype=np.float32)
    if n is not None and a is None:
        raise ValueError("oidn_denoise: a normal image needs an albedo image too")
    return np.asarray(pyoidn.denoise(c, a, n, hdr=True, quality=quality), dtype=np.float32)


def denoise_layers(layers: FrameLayers, keep_raw: bool = False) -> FrameLayers:
    """Denoise ``layers.rgb`` (see the module docstring); the other layers
    are kept. With ``keep_raw`` the noisy beauty is kept in ``raw``."""
    if layers.albedo is None or layers.normal is None or layers.fire is None:
        raise ValueError("denoise needs the fire, albedo and normal layers (render with AOVs)")
    fire = layers.fire
    rest = np.maximum(layers.rgb - fire, 0.0)
    rest_d = oidn_denoise(rest, layers.albedo, layers.normal)
    out = FrameLayers(**{k: getattr(layers, k) for k in ("alpha", "fire", "albedo", "normal", "depth")},
                      rgb=(rest_d + fire).astype(np.float32))
    if keep_raw:
        out.raw = layers.rgb.copy()
    return out
