"""Mutations of a valid stage for the fuzz suite: values, types, array lengths,
relationships, files, time metadata, transforms, activation.

Each mutation is ``fn(data, folder, stage) -> str`` (a short label of what it
did): ``data`` is Hypothesis's ``st.data()`` object, ``folder`` the copied scene
folder, ``stage`` the scene opened with its root layer (``scene.usda``) as edit
target. A mutation may also rewrite the files next to it (VDBs, the asset
sublayer). The value pools mix ordinary values with the absurd ones a fuzzer
finds (NaN, ±inf, 0, 1e-30, 3.4e38, ...); sizes that are valid but take minutes
(a 256³ fluid, 10⁵ frames) are left out so that every example is bounded.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from usdfire import tokens as T
from usdfire.stage import typed

#: (1e6 is left out: as fire:flames:density it is a valid million flames per m², minutes of work)
REALS = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e-30, 1e-6, 0.01, 0.5, 1.0, 2.0, 7.0,
         24.0, 100.0, 1e3, 1e9, 1e30, 3.4e38, 1e300, -1e30]
INTS = [-(2 ** 31), -1, 0, 1, 2, 3, 7, 8, 16, 64, 65, 1000, 2 ** 31 - 1]
#: scales: refused ones and modest valid ones (a valid x1000 stretch of a volume fuel makes a
#: 10^7-voxel domain that runs for minutes)
SCALES = [math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-30, 1e-20, 1e-3, 0.5, 1.0, 2.0, 3.0, 1e30, 3.4e38]
#: fluid resolutions: refused ones and small valid ones (a valid 1024 x 1024 x 24 grid runs for minutes)
RES = [-1, 0, 1, 7, 8, 9, 16, 24, 1025, 4096]
TOKENS = ["", "bogus", "uniform", "vortex", "radial", "turbulence", "field", "fixed", "periodic",
          "density", "vel", "temperature", "Y", "Z"]
ASSETS = ["", "./missing.vdb", "./fuel.vdb", "./wind.vdb", "./asset.usda", "./scene.usda", ".", "/"]

reals = st.one_of(st.sampled_from(REALS), st.floats(-1e3, 1e3, width=32))
#: file corruptions
FILE_DAMAGE = ["missing", "directory", "empty", "random-bytes", "truncate", "flip-bytes", "other-format"]


def _fire_prims(stage):
    return [p for p in stage.Traverse() if typed.expected_types(p)]


def _draw_prim(data, stage, prims):
    """Draw a prim by its path: Hypothesis keeps what it drew, and a kept Usd.Prim would keep
    the stage and its layers loaded (stale) after the files under them are rewritten."""
    path = data.draw(st.sampled_from([str(p.GetPath()) for p in prims]), label="prim")
    return stage.GetPrimAtPath(path)


def _value_for(data, fam: str):
    if fam == "real":
        return data.draw(reals)
    if fam == "int":
        return data.draw(st.sampled_from(INTS))
    if fam == "bool":
        return data.draw(st.booleans())
    if fam == "token":
        return data.draw(st.one_of(st.sampled_from(TOKENS), st.text(max_size=6)))
    if fam == "asset":
        return Sdf.AssetPath(data.draw(st.sampled_from(ASSETS)))
    if fam == "vec3":
        return Gf.Vec3f(*(data.draw(reals) for _ in range(3)))
    if fam == "int3":
        return Gf.Vec3i(*(data.draw(st.sampled_from(RES)) for _ in range(3)))
    n = data.draw(st.integers(0, 6))
    if fam == "real[]":
        return Vt.FloatArray([data.draw(reals) for _ in range(n)])
    if fam == "vec3[]":
        return Vt.Vec3fArray([Gf.Vec3f(*(data.draw(reals) for _ in range(3))) for _ in range(n)])
    if fam == "int[]":
        return Vt.IntArray([data.draw(st.sampled_from(INTS)) for _ in range(n)])
    raise AssertionError(fam)


def _pick_attribute(data, stage):
    prim = _draw_prim(data, stage, _fire_prims(stage))
    names = sorted(n for n, t in typed.expected_types(prim).items() if t != "rel")
    return prim, data.draw(st.sampled_from(names), label="attribute")


def set_value(data, folder, stage) -> str:
    """A value of the right type, ordinary or absurd."""
    prim, name = _pick_attribute(data, stage)
    want = typed.expected_types(prim)[name]
    fam = typed.family(want)
    value = _value_for(data, fam)
    sdf_type = Sdf.ValueTypeNames.Find(want)
    attr = prim.GetAttribute(name) or prim.CreateAttribute(name, sdf_type)
    if name.startswith("primvars:") and not name.endswith(":indices"):
        attr = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name.removeprefix("primvars:"), sdf_type,
                                                       data.draw(st.sampled_from(["vertex", "constant",
                                                                                  "uniform", "faceVarying"])))
        attr.Set(value)
    else:
        attr.Set(value)
    return f"value {name}"


_WRONG_TYPES = [Sdf.ValueTypeNames.String, Sdf.ValueTypeNames.Int, Sdf.ValueTypeNames.Float,
                Sdf.ValueTypeNames.Double, Sdf.ValueTypeNames.FloatArray, Sdf.ValueTypeNames.Vector3f,
                Sdf.ValueTypeNames.Bool, Sdf.ValueTypeNames.Token, Sdf.ValueTypeNames.StringArray,
                Sdf.ValueTypeNames.Int3, Sdf.ValueTypeNames.Asset, Sdf.ValueTypeNames.Point3fArray]
_SAMPLE = {"string": "7", "int": 3, "float": 0.5, "double": 0.5, "float[]": Vt.FloatArray([1.0, 2.0]),
           "vector3f": Gf.Vec3f(1, 0, 0), "bool": True, "token": "uniform",
           "string[]": Vt.StringArray(["a"]), "int3": Gf.Vec3i(8, 8, 8),
           "asset": Sdf.AssetPath("./fuel.vdb"), "point3f[]": Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)])}


def wrong_type(data, folder, stage) -> str:
    """Re-author a fire:* attribute (or relationship) with another type in the root layer."""
    prim = _draw_prim(data, stage, _fire_prims(stage))
    name = data.draw(st.sampled_from(sorted(typed.expected_types(prim))), label="property")
    layer = stage.GetRootLayer()
    spec = layer.GetPrimAtPath(prim.GetPath()) or Sdf.CreatePrimInLayer(layer, prim.GetPath())
    spec.specifier = spec.specifier or Sdf.SpecifierOver
    if name in spec.properties:
        spec.RemoveProperty(spec.properties[name])
    t = data.draw(st.sampled_from(_WRONG_TYPES), label="type")
    Sdf.AttributeSpec(spec, name, t).default = _SAMPLE[str(t)]
    return f"type {name}"


def array_length(data, folder, stage) -> str:
    """Points, faces, primvars, indices, ignition points and look arrays of another length."""
    fuels = [p for p in stage.Traverse() if p.HasAPI(T.FIRE_FUEL_API) and p.IsA(UsdGeom.Mesh)]
    choice = data.draw(st.sampled_from(["points", "faceVertexIndices", "faceVertexCounts", "primvar",
                                        "indices", "fire:points", "layerColors"]))
    if choice in ("points", "faceVertexIndices", "faceVertexCounts", "primvar", "indices") and fuels:
        mesh = UsdGeom.Mesh(_draw_prim(data, stage, fuels))
        if choice == "points":
            pts = list(mesh.GetPointsAttr().Get())
            n = data.draw(st.integers(0, len(pts) + 3))
            mesh.GetPointsAttr().Set(Vt.Vec3fArray((pts * 2)[:n]))
        elif choice == "faceVertexIndices":
            idx = list(mesh.GetFaceVertexIndicesAttr().Get())
            cut = data.draw(st.integers(0, len(idx)))
            bump = data.draw(st.sampled_from([0, -1, 10 ** 6]))
            mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray([i + (bump if k == 0 else 0)
                                                             for k, i in enumerate(idx[:cut] or [0])]))
        elif choice == "faceVertexCounts":
            counts = list(mesh.GetFaceVertexCountsAttr().Get())
            counts[0] = data.draw(st.sampled_from([0, 1, 2, 5, 1000]))
            mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray(counts))
        else:
            n = len(mesh.GetPointsAttr().Get())
            pv = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
                data.draw(st.sampled_from(["fire:fuelDensity", "fire:oxygen"])), Sdf.ValueTypeNames.FloatArray,
                data.draw(st.sampled_from(["vertex", "constant", "varying"])))
            k = data.draw(st.sampled_from([0, 1, 2, n - 1, n, n + 1]))
            pv.Set(Vt.FloatArray([data.draw(st.sampled_from([0.0, 0.5, 1.0, 2.0, -1.0, math.nan]))
                                  for _ in range(max(k, 0))]))
            if choice == "indices":
                m = data.draw(st.sampled_from([0, 1, n - 1, n, n + 1]))
                hi = data.draw(st.sampled_from([max(k, 1), k + 5]))
                pv.SetIndices(Vt.IntArray([data.draw(st.integers(-1, hi)) for _ in range(max(m, 0))]))
        return f"length {choice}"
    if choice == "fire:points":
        ign = [p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_IGNITION]
        n = data.draw(st.integers(0, 5))
        ign[0].GetAttribute(T.IGNITION_POINTS).Set(Vt.Vec3fArray([Gf.Vec3f(0.1 * i, 0.1, 0.2) for i in range(n)]))
        return "length fire:points"
    sim = stage.GetPrimAtPath("/World/Fire")
    n, m = data.draw(st.integers(0, 4)), data.draw(st.integers(0, 4))
    sim.GetAttribute(T.LOOK_LAYER_COLORS).Set(Vt.Vec3fArray([Gf.Vec3f(1, 0.5, 0.1)] * n))
    sim.GetAttribute(T.LOOK_LAYER_THRESHOLDS).Set(Vt.FloatArray([16.0 / (2 ** i) for i in range(m)]))
    return "length look"


def relationship(data, folder, stage) -> str:
    """Retarget a relationship: missing prims, non-fuels, several, none, a field to nowhere."""
    sim = stage.GetPrimAtPath("/World/Fire")
    ign = stage.GetPrimAtPath("/World/Fire/Ignite")
    candidates = ["/World/Nope", "/World", "/World/Fire", "/World/Fire/Ignite", "/World/Plane", "/World/Ball",
                  "/World/Log", "/World/Log/density", "/World/Fire/Breeze", "/World/Fire/Field"]
    targets = data.draw(st.lists(st.sampled_from(candidates), max_size=3))
    which = data.draw(st.sampled_from([T.SIM_FUELS, T.SIM_IGNITIONS, T.SIM_WINDS, T.IGNITION_TARGET,
                                       "field:density"]))
    if which == T.IGNITION_TARGET:
        ign.CreateRelationship(which).SetTargets(targets)
    elif which == "field:density":
        vol = stage.GetPrimAtPath("/World/Log")
        if not vol:
            return "relationship none"
        vol.CreateRelationship(which).SetTargets(targets)
    else:
        sim.CreateRelationship(which).SetTargets(targets)
    return f"relationship {which}"


def _damage(data, path):
    how = data.draw(st.sampled_from(FILE_DAMAGE), label="damage")
    raw = path.read_bytes() if path.is_file() else b""
    if how == "missing":
        path.unlink(missing_ok=True)
    elif how == "directory":
        path.unlink(missing_ok=True)
        path.mkdir()
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "random-bytes":
        n = data.draw(st.integers(1, 2000))
        path.write_bytes(bytes(np.random.default_rng(n).integers(0, 256, n, dtype=np.uint8)))
    elif how == "truncate":
        path.write_bytes(raw[: data.draw(st.integers(0, max(len(raw) - 1, 0)))])
    elif how == "flip-bytes":
        b = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            if b:
                i = data.draw(st.integers(0, len(b) - 1))
                b[i] ^= data.draw(st.integers(1, 255))
        path.write_bytes(bytes(b))
    else:
        path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 64)
    return how


def files(data, folder, stage) -> str:
    """Damage a file the stage reads: the fuel VDB, the wind VDB or the asset sublayer."""
    names = [n for n in ("fuel.vdb", "wind.vdb", "asset.usda") if (folder / n).exists()]
    name = data.draw(st.sampled_from(names), label="file")
    how = _damage(data, folder / name)
    return f"file {name} {how}"


def time_metadata(data, folder, stage) -> str:
    """timeCodesPerSecond, start/end time codes, fire:start/endTime, time samples."""
    what = data.draw(st.sampled_from(["tcps", "stage-range", "sim-range", "samples"]))
    if what == "tcps":
        stage.SetTimeCodesPerSecond(data.draw(st.sampled_from([0.0, -24.0, 1e-9, 0.5, 1.0, 12.0, 30.0, 1000.0,
                                                               1001.0, 1e9, math.nan, math.inf])))
    elif what == "stage-range":
        stage.SetStartTimeCode(data.draw(st.sampled_from([-1e6, -5.0, 0.0, 1.0, 3.0, 1e6, math.nan])))
        stage.SetEndTimeCode(data.draw(st.sampled_from([-1.0, 0.0, 2.0, 6.0, 1e6, math.inf])))
    elif what == "sim-range":
        sim = stage.GetPrimAtPath("/World/Fire")
        sim.GetAttribute(T.SIM_START).Set(data.draw(st.sampled_from([-3.0, 0.0, 1.0, 2.5, math.nan, -math.inf])))
        sim.GetAttribute(T.SIM_END).Set(data.draw(st.sampled_from([0.0, 3.0, 6.0, 1e6 + 1, math.inf, 2.0 ** 60])))
    else:
        prim, name = _pick_attribute(data, stage)
        want = typed.expected_types(prim)[name]
        attr = prim.GetAttribute(name) or prim.CreateAttribute(name, Sdf.ValueTypeNames.Find(want))
        for t in data.draw(st.lists(st.sampled_from([-1.0, 1.0, 2.0, 3.5, 1e9]), min_size=1, max_size=3)):
            attr.Set(_value_for(data, typed.family(want)), t)
        return f"time samples {name}"
    return f"time {what}"


def transform(data, folder, stage) -> str:
    """An xformOp with extreme values on a fuel, an ignition or a wind."""
    prims = [p for p in _fire_prims(stage) if p.IsA(UsdGeom.Xformable)]
    prim = _draw_prim(data, stage, prims)
    x = UsdGeom.Xformable(prim)
    kind = data.draw(st.sampled_from(["translate", "scale", "rotateX"]))
    pool = reals if kind != "scale" else st.sampled_from(SCALES)
    v = [data.draw(pool) for _ in range(3)]
    if kind == "translate":
        x.AddTranslateOp(opSuffix="fuzz").Set(Gf.Vec3d(*v))
    elif kind == "scale":
        x.AddScaleOp(opSuffix="fuzz").Set(Gf.Vec3f(*v))
    else:
        x.AddRotateXOp(opSuffix="fuzz").Set(v[0])
    return f"xform {kind}"


def stage_metadata(data, folder, stage) -> str:
    """upAxis, metersPerUnit, active flags, instancing."""
    what = data.draw(st.sampled_from(["upAxis", "metersPerUnit", "inactive", "instanceable"]))
    if what == "upAxis":
        stage.GetRootLayer().pseudoRoot.SetInfo("upAxis", data.draw(st.sampled_from(["X", "y", "up", "Y", "Z", ""])))
    elif what == "metersPerUnit":
        UsdGeom.SetStageMetersPerUnit(stage, data.draw(st.sampled_from([0.01, 1.0, 0.0, -1.0, 1e-30, 1e30,
                                                                        math.nan])))
    elif what == "inactive":
        prim = _draw_prim(data, stage, _fire_prims(stage))
        prim.SetActive(False)
    else:
        prim = _draw_prim(data, stage, [p for p in _fire_prims(stage) if p.HasAPI(T.FIRE_FUEL_API)])
        parent = prim.GetParent()
        if parent and str(parent.GetPath()) != "/":
            parent.SetInstanceable(True)
    return f"meta {what}"


MUTATIONS = {"values": set_value, "types": wrong_type, "lengths": array_length,
             "relationships": relationship, "files": files, "time": time_metadata,
             "transforms": transform, "metadata": stage_metadata}
