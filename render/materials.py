"""Base colour of a prim from its bound material, for the renderer's vertex colours.

:func:`surface_color` reads the bound ``UsdPreviewSurface``'s
``inputs:diffuseColor``:

* a constant value;
* or a connection to a ``UsdUVTexture`` (``inputs:file``, 8-bit or 16-bit
  images through Pillow, ``inputs:wrapS``/``wrapT`` repeat/clamp/mirror,
  ``inputs:scale``/``inputs:bias``, ``inputs:sourceColorSpace`` sRGB/raw/auto,
  output ``rgb`` or a single channel ``r``/``g``/``b``/``a``), whose ``inputs:st`` is
  connected to a ``UsdPrimvarReader_float2`` naming the texture-coordinate
  primvar (``st`` when it names none). The texture is sampled bilinearly at
  each vertex's coordinates (:class:`TextureColor`): vertex/varying
  coordinates as authored, faceVarying ones averaged per vertex (seams blur).

Anything else it cannot read (no material, a material whose surface is not
a ``UsdPreviewSurface``, e.g. MaterialX from a ``.mtlx`` file this USD build
cannot open, a texture file that does not resolve or load) falls back to
``primvars:displayColor`` (constant, uniform averaged, vertex), else 0.18
grey; each such unreadable material gets one :class:`MaterialWarning`, however
many prims bind it and however many frames are rendered.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

DEFAULT_GREY = np.array([0.18, 0.18, 0.18])


class MaterialWarning(UserWarning):
    """A bound material the renderer cannot read (it falls back to displayColor)."""


_warned: set[tuple[str, str]] = set()


def _warn_once(prim: Usd.Prim, material: str, why: str) -> None:
    key = (prim.GetStage().GetRootLayer().identifier, material)
    if key in _warned:
        return
    _warned.add(key)
    warnings.warn(f"{material}: {why}; prims bound to it use primvars:displayColor", MaterialWarning,
                  stacklevel=3)


def display_color(prim: Usd.Prim, time, nverts: int) -> np.ndarray:
    """(V, 3) from ``primvars:displayColor`` (vertex as is, others averaged), else grey."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    if pv and pv.HasValue():
        val = pv.Get(time)
        if val is not None and len(val):
            arr = np.array(val, dtype=np.float64).reshape(-1, 3)
            if pv.GetInterpolation() == UsdGeom.Tokens.vertex and len(arr) == nverts:
                return arr
            return np.tile(arr.mean(axis=0), (nverts, 1))
    return np.tile(DEFAULT_GREY, (nverts, 1))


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
    """A ``UsdUVTexture`` feeding diffuseColor: sample at texture coordinates."""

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
        x0 = np.floor(x).astype(np.int64); y0 = np.floor(y).astype(np.int64)
        fx = (x - x0)[:, None]; fy = (y - y0)[:, None]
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


def _vec4(shader: UsdShade.Shader, name: str, default) -> np.ndarray:
    inp = shader.GetInput(name)
    v = inp.Get() if inp else None
    return np.array(default if v is None else v, dtype=np.float64)


def _texture(shader: UsdShade.Shader, output: str, prim: Usd.Prim, material: str):
    """(TextureColor, coordinate primvar name) for a UsdUVTexture, or None after a warning."""
    file_in = shader.GetInput("file")
    asset = file_in.Get() if file_in else None
    path = asset.resolvedPath if isinstance(asset, Sdf.AssetPath) else ""
    if not path:
        _warn_once(prim, material, f"texture {asset} of {shader.GetPath()} does not resolve")
        return None
    try:
        image, eight_bit = _load_image(path)
    except Exception as exc:   # Pillow raises many kinds
        _warn_once(prim, material, f"texture {path} cannot be read ({exc})")
        return None
    channels = {"rgb": [0, 1, 2], "r": [0], "g": [1], "b": [2], "a": [3]}.get(output)
    if channels is None:
        _warn_once(prim, material, f"{shader.GetPath()} output {output!r} is not rgb/r/g/b/a")
        return None
    space = shader.GetInput("sourceColorSpace")
    space = space.Get() if space else None
    linearize = space == "sRGB" or (space in (None, "auto") and eight_bit)
    wrap_s = shader.GetInput("wrapS"); wrap_t = shader.GetInput("wrapT")
    tex = TextureColor(image, channels, _vec4(shader, "scale", (1, 1, 1, 1)),
                       _vec4(shader, "bias", (0, 0, 0, 0)), bool(linearize),
                       (wrap_s.Get() if wrap_s else None) or "repeat",
                       (wrap_t.Get() if wrap_t else None) or "repeat")
    varname = "st"
    st_in = shader.GetInput("st")
    if st_in and st_in.HasConnectedSource():
        src = st_in.GetConnectedSources()[0][0]
        reader = UsdShade.Shader(src.source.GetPrim())
        if reader and str(reader.GetIdAttr().Get() or "").startswith("UsdPrimvarReader"):
            vn = reader.GetInput("varname")
            v = vn.Get() if vn else None
            varname = str(v) if v else "st"
    return tex, varname


def texture_coordinates(prim: Usd.Prim, name: str, time, nverts: int, face_vertex_indices) -> np.ndarray | None:
    """(V, 2) per-vertex coordinates of primvar ``name`` (faceVarying averaged), or None."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not pv or not pv.HasValue():
        return None
    vals = pv.ComputeFlattened(time)
    if vals is None:
        return None
    st = np.array(vals, dtype=np.float64).reshape(-1, 2)
    interp = pv.GetInterpolation()
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(st) == nverts:
        return st
    if interp == UsdGeom.Tokens.faceVarying and len(st) == len(face_vertex_indices):
        idx = np.asarray(face_vertex_indices, dtype=np.int64)
        acc = np.zeros((nverts, 2)); cnt = np.zeros(nverts)
        np.add.at(acc, idx, st); np.add.at(cnt, idx, 1.0)
        return acc / np.maximum(cnt, 1.0)[:, None]
    if interp == UsdGeom.Tokens.constant and len(st) >= 1:
        return np.tile(st[0], (nverts, 1))
    return None


def surface_color(prim: Usd.Prim, time, nverts: int, face_vertex_indices=()):
    """Base colour of a prim: (V, 3) array, or (TextureColor, (V, 2) st) to sample
    after refinement. Warns once per unreadable material (see the module doc)."""
    mat, _rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not mat:
        rel = prim.GetRelationship("material:binding")
        targets = rel.GetTargets() if rel else []
        if targets:   # a binding to something that is not a readable Material
            _warn_once(prim, str(targets[0]), "the bound material does not compose to a Material")
        return display_color(prim, time, nverts)
    where = str(mat.GetPath())
    src = mat.ComputeSurfaceSource()
    shader = src[0] if isinstance(src, tuple) else src
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        what = f"surface shader {shader.GetIdAttr().Get()!r}" if shader else "no surface shader"
        _warn_once(prim, where, f"{what} (not a UsdPreviewSurface; MaterialX from .mtlx files "
                                "needs a USD build with MaterialX)")
        return display_color(prim, time, nverts)
    inp = shader.GetInput("diffuseColor")
    if inp and inp.HasConnectedSource():
        source = inp.GetConnectedSources()[0][0]
        tex_shader = UsdShade.Shader(source.source.GetPrim())
        if tex_shader and tex_shader.GetIdAttr().Get() == "UsdUVTexture":
            found = _texture(tex_shader, str(source.sourceName), prim, where)
            if found is None:
                return display_color(prim, time, nverts)
            tex, varname = found
            st = texture_coordinates(prim, varname, time, nverts, face_vertex_indices)
            if st is None:
                _warn_once(prim, where, f"texture coordinates primvars:{varname} missing or of an "
                                        f"unsupported interpolation on {prim.GetPath()}")
                return display_color(prim, time, nverts)
            return tex, st
        _warn_once(prim, where, f"diffuseColor is connected to {source.source.GetPath()}, not a UsdUVTexture")
        return display_color(prim, time, nverts)
    val = inp.Get(time) if inp else None
    if val is not None:
        return np.tile(np.array(val, dtype=np.float64), (nverts, 1))
    return display_color(prim, time, nverts)
