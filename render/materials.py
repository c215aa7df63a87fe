"""Base colours for the renderer's vertex colours: textures loaded and sampled,
one warning per unreadable material.

:func:`colors_of` turns what :func:`usdfire.stage.materials.read_surface_color`
read from the bound material into colours: a constant ``diffuseColor``, or a
:class:`TextureColor` to sample at texture coordinates (after subdivision,
so the texture is sampled at every refined vertex). Images are read through
Pillow (8- and 16-bit; ``sourceColorSpace`` sRGB, or auto on 8-bit data, is
linearised), sampled bilinearly with ``wrapS``/``wrapT`` repeat, clamp or
mirror, then ``scale`` and ``bias`` apply, as UsdUVTexture defines.

A material it cannot use (see ``usdfire.stage.materials``; or a texture file
that does not resolve or load) falls back to ``primvars:displayColor``, with
one :class:`MaterialWarning` per material, however many prims bind it and
however many frames are rendered.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from usdfire.render_model import DEFAULT_GREY, SurfaceColor, TextureRef  # noqa: F401


class MaterialWarning(UserWarning):
    """A bound material the renderer cannot read (it falls back to displayColor)."""


_warned: set[tuple[str, str]] = set()


def _warn_once(scope: str, material: str, why: str) -> None:
    if (scope, material) in _warned:
        return
    _warned.add((scope, material))
    warnings.warn(f"{material}: {why}; prims bound to it use primvars:displayColor", MaterialWarning,
                  stacklevel=4)


@lru_cache(maxsize=32)
def _load_image(path: str) -> tuple[np.ndarray, bool]:
    """((H, W, C) float in [0, 1] as stored, whether the file holds 8-bit data)."""
    from PIL import Image

    with Image.open(path) as im:
        mode16 = im.mode in ("I;16", "I;16B", "I")
        if not mode16 and im.mode not in ("RGB", "RGBA", "L", "LA"):
            im = im.convert("RGBA" if "A" in im.getbands() else "RGB")
        a = np.asarray(im)
    eight = not (mode16 or a.dtype == np.uint16)
    a = a.astype(np.float64) / (255.0 if eight else 65535.0)
    return (a[..., None] if a.ndim == 2 else a), eight


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _wrap(x: np.ndarray, mode: str) -> np.ndarray:
    if mode == "clamp":
        return np.clip(x, 0.0, 1.0)
    if mode == "mirror":
        f = np.mod(x, 2.0)
        return np.where(f > 1.0, 2.0 - f, f)
    return np.mod(x, 1.0)   # repeat, and useMetadata/black treated as repeat


@dataclass
class TextureColor:
    """A loaded ``UsdUVTexture``: sample at texture coordinates."""

    image: np.ndarray            #: (H, W, C) in [0, 1]
    channels: list[int]          #: output channels (3 for rgb, 1 for r/g/b/a)
    scale: np.ndarray            #: (4,) inputs:scale
    bias: np.ndarray             #: (4,) inputs:bias
    linearize: bool              #: sourceColorSpace sRGB (or auto on 8-bit data)
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"

    def sample(self, st: np.ndarray) -> np.ndarray:
        """(N, 2) st (origin bottom-left, as USD) -> (N, 3) linear colour, bilinear."""
        H, W = self.image.shape[:2]
        s = _wrap(np.asarray(st[:, 0], dtype=np.float64), self.wrap_s)
        t = _wrap(np.asarray(st[:, 1], dtype=np.float64), self.wrap_t)
        x = s * W - 0.5
        y = (1.0 - t) * H - 0.5
        x0 = np.floor(x).astype(np.int64)
        y0 = np.floor(y).astype(np.int64)
        fx = (x - x0)[:, None]
        fy = (y - y0)[:, None]
        wrap = self.wrap_s != "clamp"
        xa = np.mod(x0, W) if wrap else np.clip(x0, 0, W - 1)
        xb = np.mod(x0 + 1, W) if wrap else np.clip(x0 + 1, 0, W - 1)
        wrap = self.wrap_t != "clamp"
        ya = np.mod(y0, H) if wrap else np.clip(y0, 0, H - 1)
        yb = np.mod(y0 + 1, H) if wrap else np.clip(y0 + 1, 0, H - 1)
        img = self.image
        c = ((img[ya, xa] * (1 - fx) + img[ya, xb] * fx) * (1 - fy)
             + (img[yb, xa] * (1 - fx) + img[yb, xb] * fx) * fy)
        if c.shape[1] < 4:   # missing channels: alpha 1, greyscale replicated
            rgb = np.repeat(c[:, :1], 3, axis=1) if c.shape[1] < 3 else c[:, :3]
            c = np.concatenate([rgb, np.ones((len(c), 1))], axis=1)
        if self.linearize:
            c[:, :3] = _srgb_to_linear(c[:, :3])
        c = c * self.scale + self.bias
        out = c[:, self.channels]
        return np.repeat(out, 3, axis=1) if out.shape[1] == 1 else out


def load_texture(ref: TextureRef) -> tuple[TextureColor | None, str]:
    """(TextureColor, "") or (None, why it cannot be used)."""
    if not ref.file:
        return None, f"texture {ref.asset!r} of {ref.shader} does not resolve"
    channels = {"rgb": [0, 1, 2], "r": [0], "g": [1], "b": [2], "a": [3]}.get(ref.output)
    if channels is None:
        return None, f"{ref.shader} output {ref.output!r} is not rgb/r/g/b/a"
    try:
        image, eight_bit = _load_image(ref.file)
    except Exception as exc:   # Pillow raises many kinds
        return None, f"texture {ref.file} cannot be read ({exc})"
    linearize = ref.color_space == "sRGB" or (ref.color_space == "auto" and eight_bit)
    return TextureColor(image, channels, ref.scale, ref.bias, linearize, ref.wrap_s, ref.wrap_t), ""


def colors_of(sc: SurfaceColor, scope: str = ""):
    """Base colour of what :func:`usdfire.stage.materials.read_surface_color` read: a
    (V, 3) array, or (TextureColor, (V, 2) st) to sample after refinement. Warns once
    per unreadable material and ``scope`` (the root layer it was read from)."""
    if sc.texture is not None:
        tex, why = load_texture(sc.texture)
        if tex is not None:
            return tex, sc.st
        sc.problem = why
    if sc.problem:
        _warn_once(scope, sc.material, sc.problem)
        return sc.fallback
    return sc.colors if sc.colors is not None else sc.fallback
