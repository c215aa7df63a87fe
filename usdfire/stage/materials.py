"""Bound material -> plain description of a prim's base colour, for the renderer.

:func:`read_surface_color` reads the bound ``UsdPreviewSurface``'s
``inputs:diffuseColor``:

* a constant value -> :attr:`SurfaceColor.colors`;
* a connection to a ``UsdPrimvarReader_float3`` -> :attr:`SurfaceColor.colors` from
  the primvar it names (``displayColor`` usually; its ``inputs:fallback`` when the
  prim has no such primvar);
* a connection to a ``UsdUVTexture`` -> :attr:`SurfaceColor.texture`
  (:class:`TextureRef`: resolved ``inputs:file``, output ``rgb``/``r``/``g``/``b``/``a``,
  ``inputs:scale``/``bias``, ``sourceColorSpace``, ``wrapS``/``wrapT``) and the
  per-vertex texture coordinates :attr:`SurfaceColor.st` of the primvar that the
  ``UsdPrimvarReader_float2`` on ``inputs:st`` names (``st`` when none):
  vertex/varying as authored, faceVarying averaged per vertex (seams blur).

Whatever it cannot read (no material; a material whose surface is not a
``UsdPreviewSurface``, e.g. MaterialX from a ``.mtlx`` file this USD build
cannot open; texture coordinates missing) is said in
:attr:`SurfaceColor.problem`, with the material's path; the renderer then
uses :attr:`SurfaceColor.fallback`: ``primvars:displayColor`` (constant,
uniform averaged, vertex), else 0.18 grey. Image files are not opened here
(``render.materials`` loads and samples them).
"""
from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

from usdfire.render_model import DEFAULT_GREY, SurfaceColor, TextureRef  # noqa: F401  (plain data, re-exported)
from usdfire.stage.query import relationship_targets


def display_color(prim: Usd.Prim, time, nverts: int, name: str = "displayColor",
                  default=DEFAULT_GREY) -> np.ndarray:
    """(V, 3) from ``primvars:<name>`` (vertex as is, others averaged), else ``default``."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if pv and pv.HasValue():
        val = pv.Get(time)
        if val is not None and len(val):
            arr = np.array(val, dtype=np.float64).reshape(-1, 3)
            if pv.GetInterpolation() == UsdGeom.Tokens.vertex and len(arr) == nverts:
                return arr
            return np.tile(arr.mean(axis=0), (nverts, 1))
    return np.tile(np.asarray(default, dtype=np.float64), (nverts, 1))


def texture_coordinates(prim: Usd.Prim, name: str, time, nverts: int,
                        face_vertex_indices=()) -> np.ndarray | None:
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
        acc = np.zeros((nverts, 2))
        cnt = np.zeros(nverts)
        np.add.at(acc, idx, st)
        np.add.at(cnt, idx, 1.0)
        return acc / np.maximum(cnt, 1.0)[:, None]
    if interp == UsdGeom.Tokens.constant and len(st) >= 1:
        return np.tile(st[0], (nverts, 1))
    return None


def _input(shader: UsdShade.Shader, name: str, default=None):
    inp = shader.GetInput(name)
    v = inp.Get() if inp else None
    return default if v is None else v


def _texture_ref(shader: UsdShade.Shader, output: str) -> tuple[TextureRef, str]:
    """(TextureRef, texture-coordinate primvar name) of a UsdUVTexture."""
    asset = _input(shader, "file")
    resolved = asset.resolvedPath if isinstance(asset, Sdf.AssetPath) else ""
    ref = TextureRef(file=resolved or "", asset=str(asset.path if isinstance(asset, Sdf.AssetPath) else asset),
                     shader=str(shader.GetPath()), output=output,
                     scale=np.array(_input(shader, "scale", (1, 1, 1, 1)), dtype=np.float64),
                     bias=np.array(_input(shader, "bias", (0, 0, 0, 0)), dtype=np.float64),
                     color_space=str(_input(shader, "sourceColorSpace", "auto")),
                     wrap_s=str(_input(shader, "wrapS", "repeat")),
                     wrap_t=str(_input(shader, "wrapT", "repeat")))
    varname = "st"
    st_in = shader.GetInput("st")
    if st_in and st_in.HasConnectedSource():
        src = st_in.GetConnectedSources()[0][0]
        reader = UsdShade.Shader(src.source.GetPrim())
        if reader and str(reader.GetIdAttr().Get() or "").startswith("UsdPrimvarReader"):
            varname = str(_input(reader, "varname", "") or "st")
    return ref, varname


def read_surface_color(prim: Usd.Prim, time, nverts: int, face_vertex_indices=()) -> SurfaceColor:
    """The base colour of ``prim`` (see the module doc); never raises for a bad material."""
    out = SurfaceColor(fallback=display_color(prim, time, nverts))
    mat, _rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not mat:
        targets = relationship_targets(prim, "material:binding")
        if targets:   # a binding to something that does not compose to a Material
            out.material, out.problem = str(targets[0]), "the bound material does not compose to a Material"
        return out
    out.material = str(mat.GetPath())
    src = mat.ComputeSurfaceSource()
    shader = src[0] if isinstance(src, tuple) else src
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        what = f"surface shader {shader.GetIdAttr().Get()!r}" if shader else "no surface shader"
        out.problem = (f"{what} (not a UsdPreviewSurface; MaterialX from .mtlx files needs a USD "
                       "build with MaterialX)")
        return out
    inp = shader.GetInput("diffuseColor")
    if inp and inp.HasConnectedSource():
        source = inp.GetConnectedSources()[0][0]
        tex = UsdShade.Shader(source.source.GetPrim())
        if tex and str(tex.GetIdAttr().Get() or "").startswith("UsdPrimvarReader_float3"):
            # a colour read from a primvar (displayColor, usually): that primvar, else the
            # reader's own fallback input, as UsdPrimvarReader defines
            fallback = _input(tex, "fallback", None)
            out.colors = display_color(prim, time, nverts, str(_input(tex, "varname", "") or "displayColor"),
                                       out.fallback[0] if fallback is None else fallback)
            return out
        if not (tex and tex.GetIdAttr().Get() == "UsdUVTexture"):
            out.problem = f"diffuseColor is connected to {source.source.GetPath()}, not a UsdUVTexture"
            return out
        out.texture, varname = _texture_ref(tex, str(source.sourceName))
        out.st = texture_coordinates(prim, varname, time, nverts, face_vertex_indices)
        if out.st is None:
            out.texture = None
            out.problem = (f"texture coordinates primvars:{varname} missing on {prim.GetPath()} or of "
                           "an unsupported interpolation")
        return out
    val = inp.Get(time) if inp else None
    if val is not None:
        out.colors = np.tile(np.array(val, dtype=np.float64), (nverts, 1))
    return out
