"""Solver outputs -> USD: the :class:`usdfire.model.OutputSink` on an output layer.

Writers (time-sampled, at most one sample per frame):

* ``curves``   -> linear ``BasisCurves`` (counts may change every frame),
* ``points``   -> ``Points`` with vertex primvars, ``ids`` and ``velocities``,
* ``vertex_primvar`` -> a float primvar on an ``over`` of an input mesh,
* ``volume``   -> ``UsdVol.Volume`` + one ``OpenVDBAsset`` per grid, whose
  ``filePath`` is time-sampled to the ``.vdb`` file holding that grid's frame,
* ``mesh``     -> a triangle ``Mesh``.

Paths not starting with "/" are relative to the simulation prim.

What a viewer (usdview / Hydra, Houdini, Blender) is given:

* groups under the simulation prim (``Fronts``, ``Burn``, ``FrontPoints``) are
  ``Scope`` prims;
* ``primvars:displayColor``/``displayOpacity`` (constant, authored once):
  flames and particles take the mean of the look's layer colours
  (``fire:look:layerColors``, clipped to [0, 1]), fronts a distinct cyan;
* fronts (surface and voxel) have purpose ``guide``: viewers show them,
  final renders skip them; their widths (stage units) come from the caller
  (a scalar ``widths`` is one constant width, authored once);
* an empty frame's extent is USD's empty box (what ``ComputeExtent`` gives for
  no points), never a box at the origin;
* :meth:`UsdSink.hide` authors ``visibility = invisible`` on an ``over`` of a
  consumed input (a burning volume replaced by ``Burn/<fuel>``).

**Only what changes is written.** An attribute whose value equals its previous
sample gets no new sample; when it changes again, the held value is written
once more at the last frame it held, so linear interpolation between samples
still gives every frame (and sub-frame) its value. A grid equal to its previous
frame's is not written again: each frame's ``.vdb`` file holds only the grids
that changed, each field's ``filePath`` is sampled only when its file changes,
and a volume none of whose grids changed writes no file. A non-combustible
volume fuel therefore gets one static file for the whole run.

**World space whatever the ancestors.** Solvers give world-space results. When
the simulation prim sits under transformed ancestors (an effect nested in a
x100 asset, an animated carrier), each output prim under it gets one
``xformOp:transform`` that cancels its parent's local-to-world at every written
frame (time-sampled when that changes), so points, widths, velocities and VDB
grids stay world-space numbers and land where the fire is
(:func:`usdfire.stage.query.world_matrix` of the parent, inverted). Moving the
whole asset later, rigidly, moves the fire with it.

File names: ``<prim path with _>.<frame>.vdb``, the frame formatted by
:func:`usdfire.frames.format_frame` (e.g. ``World_Fire_Smoke.1001.vdb``).
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol, Vt

from usdfire import tokens as T
from usdfire.frames import format_frame, frame_decimals
from usdfire.model import Grid, Look
from usdfire.stage.layers import OutputLayer
from usdfire.stage.naming import link_source
from usdfire.stage.vdb import write_vdb

#: display colour of fire fronts (guides): a cyan that no fire colour is
FRONT_COLOR = (0.1, 0.85, 1.0)
#: groups whose prims are guides (purpose ``guide``, front colour)
GUIDE_GROUPS = ("Fronts", "FrontPoints")
FLAME_OPACITY = 0.8
PARTICLE_OPACITY = 0.5

_FLT_MAX = float(np.finfo(np.float32).max)
#: USD's empty box (lo > hi), as UsdGeom computes it for a prim with no points
EMPTY_EXTENT = ((_FLT_MAX,) * 3, (-_FLT_MAX,) * 3)


def _vec3f(a: np.ndarray) -> Vt.Vec3fArray:
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(-1, 3))
    return Vt.Vec3fArray.FromNumpy(a)


def _extent(points: np.ndarray, pad: np.ndarray | float = 0.0) -> Vt.Vec3fArray:
    if len(points) == 0:
        return Vt.Vec3fArray([Gf.Vec3f(*EMPTY_EXTENT[0]), Gf.Vec3f(*EMPTY_EXTENT[1])])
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


def look_display_color(look: Look | None) -> tuple[float, float, float]:
    """The viewport colour of flames and particles: the mean of the look's layer colours in [0, 1]."""
    colors = np.asarray((look or Look()).layer_colors, dtype=np.float64).reshape(-1, 3)
    return tuple(float(c) for c in np.clip(colors.mean(axis=0), 0.0, 1.0))


class _Held:
    """Per-attribute memory of the last sample, for writing only what changes."""

    __slots__ = ("value", "usd_value", "written_at", "seen_at")

    def __init__(self, value, usd_value, t: float):
        self.value, self.usd_value, self.written_at, self.seen_at = value, usd_value, t, t


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape
                and a.dtype == b.dtype and np.array_equal(a, b))
    return a == b


class UsdSink:
    """Writes solver results into an :class:`OutputLayer`'s stage.

    ``look``: the simulation's look (display colours); ``frame_codes``: every
    time code the run writes (file names of one width, see
    :mod:`usdfire.frames`); ``half``: float grids stored as 16-bit halves.
    """

    def __init__(self, out: OutputLayer, sim_path: str = T.DEFAULT_SIM_PATH, look: Look | None = None,
                 frame_codes=None, half: bool = False, sources: dict[str, str] | None = None):
        """``sources``: {output path: fuel prim path} (:func:`usdfire.stage.naming.output_sources`);
        each such output prim gets a ``fire:source`` relationship to its fuel when defined."""
        self.half = bool(half)
        self.out = out
        self.stage = out.stage
        self.sim_path = Sdf.Path(sim_path or T.DEFAULT_SIM_PATH)
        self.look = look
        self.decimals = frame_decimals(frame_codes) if frame_codes is not None else None
        self._codes = [] if frame_codes is None else [float(c) for c in frame_codes]
        self._cancel = None           #: {time code: inverse parent-to-world}, or {} (identity)
        self._defined: dict[str, Usd.Prim] = {}
        self._sources = {str(self._path(k)): v for k, v in (sources or {}).items()}
        self._held: dict[tuple[str, str], _Held] = {}
        self._grids: dict[tuple[str, str], tuple] = {}

    def _path(self, path: str) -> Sdf.Path:
        return Sdf.Path(path) if path.startswith("/") else self.sim_path.AppendPath(path)

    def _group_of(self, path: Sdf.Path) -> str | None:
        if path.HasPrefix(self.sim_path) and path != self.sim_path:
            rel = path.MakeRelativePath(self.sim_path)
            return str(rel).split("/")[0]
        return None

    def _define(self, path: str, schema):
        key = str(self._path(path))
        if key not in self._defined:
            p = Sdf.Path(key)
            # groups between the simulation prim and the output prim are Scopes
            for anc in reversed(p.GetParentPath().GetPrefixes()):
                if anc.HasPrefix(self.sim_path) and anc != self.sim_path and str(anc) not in self._defined:
                    scope = UsdGeom.Scope.Define(self.stage, anc)
                    if str(anc.MakeRelativePath(self.sim_path)) in GUIDE_GROUPS:
                        scope.CreatePurposeAttr(UsdGeom.Tokens.guide)
                    self._defined[str(anc)] = scope.GetPrim()
            self._defined[key] = schema.Define(self.stage, key).GetPrim()
            if p.HasPrefix(self.sim_path):
                self._place_in_world(self._defined[key])
            if key in self._sources:
                link_source(self._defined[key], self._sources[key])
        return schema(self._defined[key])

    def _cancelling(self) -> dict:
        """{time code: Gf.Matrix4d} undoing the simulation prim's ancestors at each frame
        ({} when they are the identity at every frame); computed once."""
        if self._cancel is None:
            from usdfire.stage.query import world_matrix

            anchor = self.sim_path
            while not self.stage.GetPrimAtPath(anchor) and anchor != Sdf.Path.absoluteRootPath:
                anchor = anchor.GetParentPath()
            prim = self.stage.GetPrimAtPath(anchor)
            mats = {c: world_matrix(prim, c) for c in (self._codes or [0.0])} if prim else {}
            if all(np.allclose(m, np.eye(4), rtol=0, atol=1e-12) for m in mats.values()):
                self._cancel = {}
            else:
                self._cancel = {c: Gf.Matrix4d(np.linalg.inv(m).T.tolist()) for c, m in mats.items()}
        return self._cancel

    def _place_in_world(self, prim: Usd.Prim) -> None:
        """Author the cancelling transform on a new output prim (see the module doc)."""
        cancel = self._cancelling()
        if not cancel or not prim.IsA(UsdGeom.Xformable):
            return
        op = UsdGeom.Xformable(prim).AddTransformOp()
        vals = list(cancel.values())
        if all(v == vals[0] for v in vals):
            op.Set(vals[0])
        else:
            for c, v in cancel.items():
                op.Set(v, Usd.TimeCode(c))

    def _set(self, attr: Usd.Attribute, value, t: float, compare=None) -> None:
        """Set ``attr`` at ``t`` unless it equals the previous sample (see the module doc).

        ``compare``: a cheap stand-in for ``value`` to compare (e.g. the numpy array).
        """
        key = (str(attr.GetPrim().GetPath()), attr.GetName())
        probe = value if compare is None else compare
        if isinstance(probe, np.ndarray):
            probe = probe.copy()          # the caller may reuse its array
        held = self._held.get(key)
        if held is not None and held.seen_at < t and _same(held.value, probe):
            held.seen_at = t
            return
        if held is not None and held.seen_at > held.written_at:
            attr.Set(held.usd_value, Usd.TimeCode(held.seen_at))     # close the held run
        attr.Set(value, Usd.TimeCode(float(t)))
        self._held[key] = _Held(probe, value, t)

    def _display(self, gprim: UsdGeom.Gprim, color, opacity: float) -> None:
        if not gprim.GetDisplayColorAttr().HasAuthoredValue():
            gprim.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(*color)]))
            gprim.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant).Set(Vt.FloatArray([float(opacity)]))

    def _style(self, gprim: UsdGeom.Gprim, kind: str) -> None:
        """Display colour/opacity and purpose by what the prim is (see the module doc)."""
        if self._group_of(gprim.GetPath()) in GUIDE_GROUPS:
            self._display(gprim, FRONT_COLOR, 1.0)
            if not gprim.GetPurposeAttr().HasAuthoredValue():
                gprim.CreatePurposeAttr(UsdGeom.Tokens.guide)
        elif kind == "curves":
            self._display(gprim, look_display_color(self.look), FLAME_OPACITY)
        elif kind == "points":
            self._display(gprim, look_display_color(self.look), PARTICLE_OPACITY)

    # -- OutputSink ---------------------------------------------------------
    def curves(self, path, time, points, counts, *, wrap="nonperiodic", widths=None,
               uniform_primvars=None):
        curves = self._define(path, UsdGeom.BasisCurves)
        t = float(time)
        if not curves.GetTypeAttr().HasAuthoredValue():
            curves.CreateTypeAttr(UsdGeom.Tokens.linear)
            curves.CreateWrapAttr(wrap)
            self._style(curves, "curves")
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(counts, dtype=np.int64)
        if counts.sum() != len(points):
            raise ValueError(f"{path}: curveVertexCounts sum {counts.sum()} != {len(points)} points")
        p32 = np.ascontiguousarray(points, dtype=np.float32)
        self._set(curves.CreatePointsAttr(), _vec3f(p32), t, p32)
        c32 = counts.astype(np.int32)
        self._set(curves.CreateCurveVertexCountsAttr(), Vt.IntArray.FromNumpy(c32), t, c32)
        if widths is not None:
            # a scalar: one constant width for every curve (e.g. fronts); an array: per vertex
            interp = UsdGeom.Tokens.constant if np.ndim(widths) == 0 else UsdGeom.Tokens.vertex
            widths = np.ascontiguousarray(np.asarray(widths, dtype=np.float32).reshape(-1))
            self._set(curves.CreateWidthsAttr(), Vt.FloatArray.FromNumpy(widths), t, widths)
            if curves.GetWidthsInterpolation() != interp:
                curves.SetWidthsInterpolation(interp)
        ext = _extent(points, 0.5 * widths if widths is not None else 0.0)
        self._set(curves.CreateExtentAttr(), ext, t, np.asarray(ext))
        api = UsdGeom.PrimvarsAPI(curves)
        for name, values in (uniform_primvars or {}).items():
            type_name, value = _primvar_value(values)
            if len(value) != len(counts):
                raise ValueError(f"{path}: uniform primvar {name} has {len(value)} values for {len(counts)} curves")
            pv = api.CreatePrimvar(name, type_name, UsdGeom.Tokens.uniform)
            self._set(pv.GetAttr(), value, t, np.asarray(values))

    def points(self, path, time, points, *, widths=None, primvars=None, ids=None, velocities=None):
        prim = self._define(path, UsdGeom.Points)
        t = float(time)
        if not prim.GetPointsAttr().HasAuthoredValue():
            self._style(prim, "points")
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        p32 = np.ascontiguousarray(points, dtype=np.float32)
        self._set(prim.CreatePointsAttr(), _vec3f(p32), t, p32)
        if widths is not None:
            interp = UsdGeom.Tokens.constant if np.ndim(widths) == 0 else UsdGeom.Tokens.vertex
            widths = np.ascontiguousarray(np.asarray(widths, dtype=np.float32).reshape(-1))
            self._set(prim.CreateWidthsAttr(), Vt.FloatArray.FromNumpy(widths), t, widths)
            if prim.GetWidthsInterpolation() != interp:
                prim.SetWidthsInterpolation(interp)
        if ids is not None:
            ids = np.ascontiguousarray(np.asarray(ids, dtype=np.int64))
            if len(ids) != len(points):
                raise ValueError(f"{path}: {len(ids)} ids for {len(points)} points")
            self._set(prim.CreateIdsAttr(), Vt.Int64Array.FromNumpy(ids), t, ids)
        if velocities is not None:
            v32 = np.ascontiguousarray(np.asarray(velocities, dtype=np.float32).reshape(-1, 3))
            if len(v32) != len(points):
                raise ValueError(f"{path}: {len(v32)} velocities for {len(points)} points")
            self._set(prim.CreateVelocitiesAttr(), _vec3f(v32), t, v32)
        ext = _extent(points, 0.5 * widths if widths is not None else 0.0)
        self._set(prim.CreateExtentAttr(), ext, t, np.asarray(ext))
        api = UsdGeom.PrimvarsAPI(prim)
        for name, values in (primvars or {}).items():
            type_name, value = _primvar_value(values)
            pv = api.CreatePrimvar(name, type_name, UsdGeom.Tokens.vertex)
            self._set(pv.GetAttr(), value, t, np.asarray(values))

    def vertex_primvar(self, mesh_path, name, values, time=None):
        prim = self.stage.OverridePrim(self._path(mesh_path))
        type_name, value = _primvar_value(np.asarray(values, dtype=np.float32))
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name, type_name, UsdGeom.Tokens.vertex)
        pv.Set(value, Usd.TimeCode.Default() if time is None else Usd.TimeCode(float(time)))

    def arrival_lattice(self, mesh_path, level, values):
        prim = self.stage.OverridePrim(self._path(mesh_path))
        type_name, value = _primvar_value(np.asarray(values, dtype=np.float32).ravel())
        name = T.PRIMVAR_IGNITION_LATTICE.removeprefix("primvars:")
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name, type_name, UsdGeom.Tokens.constant)
        pv.Set(value)
        prim.CreateAttribute(T.IGNITION_LATTICE_LEVEL, Sdf.ValueTypeNames.Int, custom=False).Set(int(level))

    def _frame_tag(self, time: float) -> str:
        d = self.decimals if self.decimals is not None else frame_decimals([time])
        return format_frame(time, d)

    def volume(self, path, time, grids: dict[str, Grid]):
        vol = self._define(path, UsdVol.Volume)
        t = float(time)
        prim_path = str(self._path(path))
        changed = {}
        for name, grid in grids.items():
            sig = _grid_signature(grid)
            prev = self._grids.get((prim_path, name))
            if prev is None or not _same_grid(prev, sig):
                changed[name] = grid
                self._grids[(prim_path, name)] = sig
        asset = None
        if changed:
            file_name = f"{prim_path.strip('/').replace('/', '_')}.{self._frame_tag(t)}.vdb"
            file_path, asset = self.out.vdb_path(file_name)
            write_vdb(file_path, changed, metadata={"usdfire:prim": prim_path,
                                                    "usdfire:timeCode": t}, half=self.half)
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for name, grid in grids.items():
            field_path = f"{path}/{name}"
            new_field = str(self._path(field_path)) not in self._defined
            field = self._define(field_path, UsdVol.OpenVDBAsset)
            if name in changed:
                self._set(field.CreateFilePathAttr(), Sdf.AssetPath(asset), t, asset)
            if new_field:
                field.CreateFieldNameAttr().Set(name)
                field.CreateFieldClassAttr().Set("levelSet" if grid.grid_class == "level_set" else "fogVolume")
                field.CreateFieldDataTypeAttr().Set("vector3f" if grid.data.ndim == 4 else "float")
                if grid.data.ndim == 4 and name in ("vel", "v", "velocity"):
                    field.CreateVectorDataRoleHintAttr().Set("Vector")
                vol.CreateFieldRelationship(name, field.GetPath())
            shape = np.array(grid.data.shape[:3])
            lo = np.minimum(lo, grid.origin - 0.5 * grid.voxel_size)
            hi = np.maximum(hi, grid.origin + (shape - 0.5) * grid.voxel_size)
        ext = _extent(np.stack([lo, hi]))
        self._set(vol.CreateExtentAttr(), ext, t, np.asarray(ext))

    def mesh(self, path, time, points, faces):
        mesh = self._define(path, UsdGeom.Mesh)
        t = float(time)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        p32 = np.ascontiguousarray(points, dtype=np.float32)
        self._set(mesh.CreatePointsAttr(), _vec3f(p32), t, p32)
        fc = np.full(len(faces), 3, np.int32)
        self._set(mesh.CreateFaceVertexCountsAttr(), Vt.IntArray.FromNumpy(fc), t, fc)
        fi = faces.reshape(-1).astype(np.int32)
        self._set(mesh.CreateFaceVertexIndicesAttr(), Vt.IntArray.FromNumpy(fi), t, fi)
        ext = _extent(points)
        self._set(mesh.CreateExtentAttr(), ext, t, np.asarray(ext))
        if not mesh.GetSubdivisionSchemeAttr().HasAuthoredValue():
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)

    # -- not part of OutputSink --------------------------------------------
    def hide(self, input_path: str) -> bool:
        """``visibility = invisible`` on an ``over`` of an input prim this run replaces
        (e.g. a volume fuel consumed into ``Burn/<fuel>``); the input layer is not
        written. False (nothing authored) for a prim that is missing or lives inside
        an instance (USD allows no opinion there)."""
        prim = self.stage.GetPrimAtPath(input_path)
        if not prim or prim.IsInstanceProxy() or prim.IsInPrototype():
            return False
        over = self.stage.OverridePrim(prim.GetPath())
        UsdGeom.Imageable(over).CreateVisibilityAttr().Set(UsdGeom.Tokens.invisible)
        return True


def _grid_signature(grid: Grid) -> tuple:
    return (np.array(grid.data, dtype=np.float32, copy=True), float(grid.voxel_size),
            tuple(float(c) for c in np.asarray(grid.origin).ravel()), grid.grid_class,
            repr(sorted(grid.metadata.items())))


def _same_grid(a: tuple, b: tuple) -> bool:
    return a[1:] == b[1:] and a[0].shape == b[0].shape and np.array_equal(a[0], b[0])
