"""Solver outputs -> USD: the :class:`usdfire.model.OutputSink` on an output layer.

Writers (all time-sampled, one sample per frame):

* ``curves``   -> linear ``BasisCurves`` (counts may change every frame),
* ``points``   -> ``Points`` with vertex primvars,
* ``vertex_primvar`` -> a float primvar on an ``over`` of an input mesh,
* ``volume``   -> ``UsdVol.Volume`` + one ``OpenVDBAsset`` per grid, whose
  ``filePath`` is time-sampled to one ``.vdb`` file per frame,
* ``mesh``     -> a triangle ``Mesh``.

Paths not starting with "/" are relative to the simulation prim.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol, Vt

from usdfire.model import Grid
from usdfire.stage.layers import OutputLayer
from usdfire.stage.naming import link_source
from usdfire.stage.vdb import write_vdb


def _vec3f(a: np.ndarray) -> Vt.Vec3fArray:
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(-1, 3))
    return Vt.Vec3fArray.FromNumpy(a)


def _extent(points: np.ndarray, pad: np.ndarray | float = 0.0) -> Vt.Vec3fArray:
    if len(points) == 0:
        return Vt.Vec3fArray([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, 0)])
    pad = float(np.max(pad)) if np.size(pad) else 0.0
    lo, hi = points.min(axis=0) - pad, points.max(axis=0) + pad
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])


_ARRAY_TYPES = {
    np.dtype(np.float32): Sdf.ValueTypeNames.FloatArray,
    np.dtype(np.float64): Sdf.ValueTypeNames.FloatArray,
    np.dtype(np.int32): Sdf.ValueTypeNames.IntArray,
    np.dtype(np.int64): Sdf.ValueTypeNames.IntArray,
    np.dtype(np.bool_): Sdf.ValueTypeNames.BoolArray,
}


def _primvar_value(values: np.ndarray):
    values = np.asarray(values)
    type_name = _ARRAY_TYPES.get(values.dtype)
    if type_name is None:
        raise TypeError(f"primvar of dtype {values.dtype} is not supported")
    if type_name == Sdf.ValueTypeNames.FloatArray:
        return type_name, Vt.FloatArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32))
    if type_name == Sdf.ValueTypeNames.IntArray:
        return type_name, Vt.IntArray.FromNumpy(np.ascontiguousarray(values, dtype=np.int32))
    return type_name, Vt.BoolArray([bool(v) for v in values])


class UsdSink:
    """Writes solver results into an :class:`OutputLayer`'s stage."""

    def __init__(self, out: OutputLayer, sim_path: str = "/World/Fire",
                 sources: dict[str, str] | None = None):
        """``sources``: {output path: fuel prim path} (:func:`usdfire.stage.naming.output_sources`);
        each such output prim gets a ``fire:source`` relationship to its fuel when defined."""
        self.out = out
        self.stage = out.stage
        self.sim_path = Sdf.Path(sim_path or "/World/Fire")
        self._defined: dict[str, Usd.Prim] = {}
        self._sources = {str(self._path(k)): v for k, v in (sources or {}).items()}

    def _path(self, path: str) -> Sdf.Path:
        return Sdf.Path(path) if path.startswith("/") else self.sim_path.AppendPath(path)

    def _define(self, path: str, schema):
        key = str(self._path(path))
        if key not in self._defined:
            self._defined[key] = schema.Define(self.stage, key).GetPrim()
            if key in self._sources:
                link_source(self._defined[key], self._sources[key])
        return schema(self._defined[key])

    # -- OutputSink ---------------------------------------------------------
    def curves(self, path, time, points, counts, *, wrap="nonperiodic", widths=None,
               uniform_primvars=None):
        curves = self._define(path, UsdGeom.BasisCurves)
        t = Usd.TimeCode(float(time))
        if not curves.GetTypeAttr().HasAuthoredValue():
            curves.CreateTypeAttr(UsdGeom.Tokens.linear)
            curves.CreateWrapAttr(wrap)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(counts, dtype=np.int64)
        if counts.sum() != len(points):
            raise ValueError(f"{path}: curveVertexCounts sum {counts.sum()} != {len(points)} points")
        curves.CreatePointsAttr().Set(_vec3f(points), t)
        curves.CreateCurveVertexCountsAttr().Set(Vt.IntArray.FromNumpy(counts.astype(np.int32)), t)
        if widths is not None:
            widths = np.asarray(widths, dtype=np.float32)
            curves.CreateWidthsAttr().Set(Vt.FloatArray.FromNumpy(widths), t)
            curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        curves.CreateExtentAttr().Set(_extent(points, 0.5 * widths if widths is not None else 0.0), t)
        api = UsdGeom.PrimvarsAPI(curves)
        for name, values in (uniform_primvars or {}).items():
            type_name, value = _primvar_value(values)
            if len(value) != len(counts):
                raise ValueError(f"{path}: uniform primvar {name} has {len(value)} values for {len(counts)} curves")
            api.CreatePrimvar(name, type_name, UsdGeom.Tokens.uniform).Set(value, t)

    def points(self, path, time, points, *, widths=None, primvars=None):
        prim = self._define(path, UsdGeom.Points)
        t = Usd.TimeCode(float(time))
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        prim.CreatePointsAttr().Set(_vec3f(points), t)
        if widths is not None:
            widths = np.asarray(widths, dtype=np.float32)
            prim.CreateWidthsAttr().Set(Vt.FloatArray.FromNumpy(widths), t)
        prim.CreateExtentAttr().Set(_extent(points, 0.5 * widths if widths is not None else 0.0), t)
        api = UsdGeom.PrimvarsAPI(prim)
        for name, values in (primvars or {}).items():
            type_name, value = _primvar_value(values)
            api.CreatePrimvar(name, type_name, UsdGeom.Tokens.vertex).Set(value, t)

    def vertex_primvar(self, mesh_path, name, values, time=None):
        prim = self.stage.OverridePrim(self._path(mesh_path))
        type_name, value = _primvar_value(np.asarray(values, dtype=np.float32))
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name, type_name, UsdGeom.Tokens.vertex)
        pv.Set(value, Usd.TimeCode.Default() if time is None else Usd.TimeCode(float(time)))

    def volume(self, path, time, grids: dict[str, Grid]):
        vol = self._define(path, UsdVol.Volume)
        t = Usd.TimeCode(float(time))
        frame_tag = f"{int(round(float(time))):04d}" if float(time).is_integer() else f"{float(time):g}"
        file_name = f"{str(self._path(path)).strip('/').replace('/', '_')}.{frame_tag}.vdb"
        tmp_path, asset = self.out.vdb_path(file_name)
        write_vdb(tmp_path, grids, metadata={"usdfire:prim": str(self._path(path)),
                                             "usdfire:timeCode": float(time)})
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for name, grid in grids.items():
            field_path = f"{path}/{name}"
            field = self._define(field_path, UsdVol.OpenVDBAsset)
            field.CreateFilePathAttr().Set(Sdf.AssetPath(asset), t)
            field.CreateFieldNameAttr().Set(name)
            field.CreateFieldClassAttr().Set("levelSet" if grid.grid_class == "level_set" else "fogVolume")
            field.CreateFieldDataTypeAttr().Set("vector3f" if grid.data.ndim == 4 else "float")
            vol.CreateFieldRelationship(name, field.GetPath())
            shape = np.array(grid.data.shape[:3])
            lo = np.minimum(lo, grid.origin - 0.5 * grid.voxel_size)
            hi = np.maximum(hi, grid.origin + (shape - 0.5) * grid.voxel_size)
        vol.CreateExtentAttr().Set(_extent(np.stack([lo, hi])), t)

    def mesh(self, path, time, points, faces):
        mesh = self._define(path, UsdGeom.Mesh)
        t = Usd.TimeCode(float(time))
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        mesh.CreatePointsAttr().Set(_vec3f(points), t)
        mesh.CreateFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)), t)
        mesh.CreateFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(faces.reshape(-1).astype(np.int32)), t)
        mesh.CreateExtentAttr().Set(_extent(points), t)
        if not mesh.GetSubdivisionSchemeAttr().HasAuthoredValue():
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
