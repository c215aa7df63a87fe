"""Look at a ``usdfire simulate`` output as a viewer would, headless (no UsdImaging).

    python scripts/inspect_output.py out/sphere/fire.usd [--frame 48]

Opens the composed stage (the output layer over its input) and prints, for every
prim a viewport would draw under the simulation prims and for every input prim
the output hides:

* type, computed purpose and visibility at the frame, and whether a final
  render (purposes default/render) and a viewport with guides on would draw it;
* the resolved ``displayColor``/``displayOpacity`` (with primvar inheritance),
  widths (interpolation, range) and the extent at the frame;
* how many time samples each attribute holds;
* for volumes, each field's file at the frame and what OpenVDB says of its grid
  (class, vector type, background, active voxels, half floats, creator, units);

then the world bounds a renderer computes (``UsdGeom.BBoxCache``) and the size
of the layer and of its cache folder.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import usdfire  # noqa: F401  (registers the schema)

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdVol


def _fmt(v, digits=3) -> str:
    return "(" + ", ".join(f"{x:.{digits}g}" for x in np.asarray(v, dtype=float).ravel()) + ")"


def _primvar(prim: Usd.Prim, name: str, t: Usd.TimeCode):
    pv = UsdGeom.PrimvarsAPI(prim).FindPrimvarWithInheritance(name)
    if not pv or not pv.HasAuthoredValue():
        return None, None
    return pv.Get(t), pv.GetInterpolation()


def _samples(prim: Usd.Prim) -> str:
    out = []
    for a in prim.GetAttributes():
        n = a.GetNumTimeSamples()
        if n:
            out.append(f"{a.GetName()}={n}")
    return ", ".join(out)


def _vdb_summary(path: str, grid_name: str) -> str:
    from usdfire.stage.vdb import _require

    vdb = _require()
    try:
        g = vdb.read(path, grid_name)
    except Exception as exc:  # noqa: BLE001 - a viewer would show the error, so do we
        return f"cannot read: {exc}"
    meta = g.metadata
    parts = [f"class={meta.get('class')}", f"background={g.background}",
             f"active={g.activeVoxelCount()}"]
    if "vector_type" in meta:
        parts.append(f"vector_type={meta['vector_type']}")
    for key in ("units", "value_offset", "creator", "is_saved_as_half_float"):
        if key in meta:
            parts.append(f"{key}={meta[key]}")
    return " ".join(parts)


def describe_prim(prim: Usd.Prim, t: Usd.TimeCode, root: Path) -> list[str]:
    img = UsdGeom.Imageable(prim)
    purpose = img.ComputePurpose()
    vis = img.ComputeVisibility(t)
    final = vis != UsdGeom.Tokens.invisible and purpose in (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)
    guides = vis != UsdGeom.Tokens.invisible and purpose != UsdGeom.Tokens.proxy
    lines = [f"{prim.GetPath()}  [{prim.GetTypeName() or 'def'}]  purpose={purpose} visibility={vis}  "
             f"final render draws: {'yes' if final else 'no'}  viewport (guides on): {'yes' if guides else 'no'}"]
    if prim.IsA(UsdGeom.Gprim):
        col, ci = _primvar(prim, "displayColor", t)
        op, _ = _primvar(prim, "displayOpacity", t)
        lines.append(f"    displayColor={_fmt(col[0]) if col else 'unset'} ({ci})  "
                     f"displayOpacity={op[0] if op else 'unset'}")
    if prim.IsA(UsdGeom.Curves) or prim.IsA(UsdGeom.Points):
        geo = UsdGeom.Curves(prim) if prim.IsA(UsdGeom.Curves) else UsdGeom.Points(prim)
        pts = geo.GetPointsAttr().Get(t) or []
        w = np.asarray(geo.GetWidthsAttr().Get(t) or [], dtype=float)
        wtxt = f"{w.min():.4g}..{w.max():.4g}" if w.size else "unset"
        extra = ""
        if prim.IsA(UsdGeom.Points):
            ids = geo.GetIdsAttr().Get(t)
            vel = geo.GetVelocitiesAttr().Get(t)
            extra = f"  ids={'yes' if ids is not None else 'no'} velocities={'yes' if vel is not None else 'no'}"
        lines.append(f"    {len(pts)} points  widths={wtxt} ({geo.GetWidthsInterpolation()}){extra}")
    if prim.IsA(UsdGeom.Boundable):
        ext = UsdGeom.Boundable(prim).GetExtentAttr().Get(t)
        if ext is not None:
            e = np.asarray(ext)
            lines.append("    extent: empty (no points this frame)" if np.any(e[0] > e[1])
                         else f"    extent: {_fmt(e[0])}..{_fmt(e[1])}")
    if prim.IsA(UsdVol.Volume):
        for name, fpath in UsdVol.Volume(prim).GetFieldPaths().items():
            field = UsdVol.OpenVDBAsset(prim.GetStage().GetPrimAtPath(fpath))
            asset = field.GetFilePathAttr().Get(t)
            n = field.GetFilePathAttr().GetNumTimeSamples()
            resolved = asset.resolvedPath if asset else ""
            rel = Path(resolved).relative_to(root) if resolved and resolved.startswith(str(root)) else resolved
            lines.append(f"    field {name}: {rel or 'unresolved'} ({n} file sample(s))  "
                         f"{_vdb_summary(resolved, field.GetFieldNameAttr().Get() or name) if resolved else ''}")
    s = _samples(prim)
    if s:
        lines.append(f"    time samples: {s}")
    return lines


def inspect(layer_path: str, frame: float | None = None) -> list[str]:
    stage = Usd.Stage.Open(layer_path)
    if stage is None:
        raise SystemExit(f"{layer_path}: USD could not open it")
    root = Path(layer_path).resolve().parent
    t = Usd.TimeCode(frame if frame is not None else stage.GetEndTimeCode())
    lines = [f"== {layer_path} at frame {t.GetValue():g}  (upAxis={UsdGeom.GetStageUpAxis(stage)}, "
             f"metersPerUnit={UsdGeom.GetStageMetersPerUnit(stage):g}, timeCodesPerSecond="
             f"{stage.GetTimeCodesPerSecond():g}, framesPerSecond={stage.GetFramesPerSecond():g})"]
    sims = [p for p in stage.Traverse() if p.GetTypeName() == "FireSimulation"]
    layer = stage.GetRootLayer()
    hidden = []
    for prim in stage.Traverse():
        spec = layer.GetPrimAtPath(prim.GetPath())
        if spec and "visibility" in spec.attributes and not any(prim.GetPath().HasPrefix(s.GetPath()) for s in sims):
            hidden.append(prim)
    for sim in sims:
        for prim in Usd.PrimRange(sim):
            spec = layer.GetPrimAtPath(prim.GetPath())       # only what the simulation wrote
            if prim != sim and prim.IsA(UsdGeom.Imageable) and spec and spec.specifier == Sdf.SpecifierDef:
                lines += describe_prim(prim, t, root)
    for prim in hidden:
        lines.append("input prim with an opinion from the output layer:")
        lines += describe_prim(prim, t, root)
    cache = UsdGeom.BBoxCache(t, [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
    for sim in sims:
        box = cache.ComputeWorldBound(sim).ComputeAlignedRange()
        lines.append(f"world bounds of {sim.GetPath()} in a final render: "
                     + ("empty" if box.IsEmpty() else f"{_fmt(box.GetMin())}..{_fmt(box.GetMax())}"))
    size = Path(layer_path).stat().st_size
    folder = layer.customLayerData.get("usdfire:cacheFolder")
    files = list((root / folder).glob("*.vdb")) if folder else []
    lines.append(f"layer {Path(layer_path).name}: {size / 1e6:.2f} MB "
                 f"({'binary crate' if Path(layer_path).read_bytes()[:8] == b'PXR-USDC' else 'text'}); "
                 f"cache {folder or '(none)'}: {len(files)} files, "
                 f"{sum(f.stat().st_size for f in files) / 1e6:.2f} MB")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("layers", nargs="+", help="output layers written by usdfire simulate")
    ap.add_argument("--frame", type=float, default=None, help="time code (default: the stage's end)")
    a = ap.parse_args(argv)
    for path in a.layers:
        print("\n".join(inspect(path, a.frame)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
