"""Fuels, ignitions and winds in the validation pass: their values, targets,
transforms and files; fuels inside instances refused.
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdGeom

from usdfire import limits
from usdfire import tokens as T
from usdfire.stage import typed
from usdfire.stage.problems import Problem
from usdfire.stage.query import relationship_targets
from usdfire.stage.reference_checks import missing_target
from usdfire.stage.validate_geometry import check_mesh, check_transform, check_volume
from usdfire.stage.validate_reader import PropertyReader


def check_fuel(prim: Usd.Prim, mpu: float) -> list[Problem]:
    path = str(prim.GetPath())
    out: list[Problem] = []
    if prim.IsInstanceProxy() or prim.IsInstance():
        return [Problem(path, "instanceable",
                        "the fuel is inside an instance (or is one): usdfire writes its results on an "
                        "over of the fuel, which USD does not allow in instances; set instanceable = false "
                        "on its instance root for the fire setup")]
    r = PropertyReader(prim, out)
    r.check_ranges()
    r.bad |= {p.attribute for p in out if p.severity == "error"}
    if prim.IsA(UsdGeom.Mesh):
        out += check_mesh(prim, r, mpu)
    elif prim.GetTypeName() == "Volume":
        out += check_volume(prim, r, mpu)
        out += [Problem(path, pv, "per-vertex fuel primvars apply to meshes; ignored on a Volume", "warning")
                for pv in typed.FUEL_PRIMVARS if prim.GetAttribute(pv).HasAuthoredValue()]
    else:
        out.append(Problem(path, "apiSchemas", f"FireFuelAPI on a {prim.GetTypeName() or 'typeless'} prim; "
                                               "it must be a Mesh or a Volume"))
    return out


def instance_note(prim: Usd.Prim) -> str:
    """" (it is inside the instance <root>: ...)" for an instance proxy, else ""."""
    from usdfire.stage.instancing import FIX, instance_root_of

    root = instance_root_of(prim)
    return f" (it is inside the instance {root.GetPath()}, instanceable = true. Fix: {FIX})" if root else ""


def check_ignition(stage: Usd.Stage, prim: Usd.Prim, mpu: float) -> list[Problem]:
    path = str(prim.GetPath())
    out: list[Problem] = []
    r = PropertyReader(prim, out)
    targets = relationship_targets(prim, T.IGNITION_TARGET) if T.IGNITION_TARGET not in r.bad else []
    if T.IGNITION_TARGET in r.bad:
        pass
    elif len(targets) != 1:
        out.append(Problem(path, T.IGNITION_TARGET, f"needs exactly one target, has {len(targets)}"))
    else:
        target = stage.GetPrimAtPath(targets[0])
        if not target:
            out.append(Problem(path, T.IGNITION_TARGET, missing_target(stage, targets[0])))
        elif not target.IsActive():
            out.append(Problem(path, T.IGNITION_TARGET, f"target {targets[0]} is inactive (active = false)"))
        elif not target.HasAPI(T.FIRE_FUEL_API):
            out.append(Problem(path, T.IGNITION_TARGET,
                               f"target {targets[0]} has no FireFuelAPI{instance_note(target)}"))
        elif typed.get(target, T.FUEL_COMBUSTIBLE) is False:
            out.append(Problem(path, T.IGNITION_TARGET, f"target {targets[0]} is not combustible "
                                                        f"({T.FUEL_COMBUSTIBLE} = false)", "warning"))
    pts = r.get(T.IGNITION_POINTS)
    if T.IGNITION_POINTS in r.bad:
        pass
    elif pts is None or len(pts) == 0:
        out.append(Problem(path, T.IGNITION_POINTS, "no ignition points"))
    elif not np.all(np.isfinite(pts)):
        out.append(Problem(path, T.IGNITION_POINTS, "non-finite point (NaN/inf)"))
    r.check_ranges()
    xf, m = check_transform(prim, mpu, invertible=False)
    if m is not None and pts is not None and len(pts) and T.IGNITION_POINTS not in r.bad \
            and np.all(np.isfinite(pts)):
        with np.errstate(all="ignore"):
            world = pts @ m[:3, :3].T + m[:3, 3]
        far = float(np.abs(world).max()) * mpu if np.all(np.isfinite(world)) else math.inf
        if far > limits.MAX_COORDINATE_M:
            out.append(Problem(path, T.IGNITION_POINTS, f"a seed lies {far:.3g} m from the origin (over "
                                                        f"{limits.MAX_COORDINATE_M:g} m)"))
    return out + xf


def check_wind(prim: Usd.Prim, mpu: float) -> list[Problem]:
    from usdfire.stage import files

    path = str(prim.GetPath())
    out: list[Problem] = []
    r = PropertyReader(prim, out)
    kind = r.get(T.WIND_TYPE)
    if T.WIND_TYPE not in r.bad and kind not in T.WIND_TYPES:
        out.append(Problem(path, T.WIND_TYPE, f"value {kind!r} is not one of {list(T.WIND_TYPES)}"))
    d = r.get(T.WIND_DIRECTION)
    if T.WIND_DIRECTION not in r.bad and (d is None or not np.all(np.isfinite(d))
                                          or np.linalg.norm(d) == 0):
        out.append(Problem(path, T.WIND_DIRECTION, f"value {None if d is None else d.tolist()} must be a "
                                                   "finite non-zero vector"))
    r.check_ranges()
    xf, m = check_transform(prim, mpu, invertible=True)
    out += xf
    if m is not None and d is not None and T.WIND_DIRECTION not in r.bad and np.all(np.isfinite(d)) \
            and np.linalg.norm(d) != 0:     # a zero vector is reported as such above
        if np.linalg.norm(d @ m[:3, :3].T) == 0:
            out.append(Problem(path, T.WIND_DIRECTION, "is zero in world space"))
    if kind == "field" and T.WIND_FILE not in r.bad:
        asset = r.get(T.WIND_FILE)
        resolved = asset.resolvedPath if asset else ""
        if not resolved:
            out.append(Problem(path, T.WIND_FILE, f"type 'field' needs an existing VDB file, got "
                                                  f"{asset.path if asset else None!r}"))
        elif T.WIND_FIELD_NAME not in r.bad:
            out += files.vdb_problems(resolved, path, T.WIND_FILE, str(r.get(T.WIND_FIELD_NAME)), True,
                                      T.WIND_FIELD_NAME)
    return out


def is_surface_fuel(prim: Usd.Prim) -> bool:
    """A mesh fuel burnt as a surface (no positive fire:fuel:voxelSize)."""
    if not (prim.IsA(UsdGeom.Mesh) and prim.HasAPI(T.FIRE_FUEL_API)):
        return False
    try:
        voxel = typed.get(prim, T.FUEL_VOXEL_SIZE)
    except (TypeError, ValueError):
        return True
    return not (voxel and voxel > 0)
