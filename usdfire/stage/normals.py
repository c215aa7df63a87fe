"""Reading a mesh's authored normals and its arrival lattice for the renderer.

:func:`read_corner_normals` gives one normal per corner of the fan triangles of
:func:`usdfire.fields.triangulate.triangulate` (``(T, 3, 3)``, local space), from
``primvars:normals`` (preferred, as USD says, with its ``indices`` if any) or the
``normals`` attribute, in any interpolation: ``constant``, ``uniform`` (one per
polygon), ``vertex`` / ``varying`` (one per point), ``faceVarying`` (one per
face-vertex). A count that does not match its interpolation is an error naming
the prim, the attribute and both counts.

:func:`read_arrival_lattice` reads ``primvars:fire:ignitionTimeLattice`` and
its level (docs/outputs.md) written by the surface solver.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from usdfire import tokens as T
from usdfire.fields.arrival import node_count
from usdfire.fields.triangulate import triangulate_with_source


def _corners(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((T, 3) face-vertex (flat) index of every corner of the fan triangles,
    (T,) the polygon of each triangle)."""
    counts = np.asarray(counts, dtype=np.int64)
    return triangulate_with_source(counts, np.arange(int(counts.sum())))


def read_corner_normals(prim, tc, counts, indices, left_handed: bool) -> np.ndarray | None:
    """(T, 3, 3) authored normals per triangle corner (winding as the renderer's
    triangles), or None when the mesh has none."""
    mesh = UsdGeom.Mesh(prim)
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
    if pv and pv.HasAuthoredValue():
        vals = pv.ComputeFlattened(tc)
        interp = pv.GetInterpolation()
        name = "primvars:normals"
    else:
        attr = mesh.GetNormalsAttr()
        if not attr or not attr.HasAuthoredValue():
            return None
        vals = attr.Get(tc)
        interp = mesh.GetNormalsInterpolation()
        name = "normals"
    if vals is None or len(vals) == 0:
        return None
    N = np.array(vals, dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    fv, poly = _corners(counts)                                 # (T, 3) face-vertex ids
    want = {"constant": 1, "uniform": len(counts), "vertex": int(indices.max()) + 1 if indices.size else 0,
            "varying": int(indices.max()) + 1 if indices.size else 0,
            "faceVarying": int(counts.sum())}.get(str(interp))
    if want is None:
        raise ValueError(f"{prim.GetPath()}: {name} has interpolation {interp!r} "
                         "(constant, uniform, vertex, varying or faceVarying expected)")
    if len(N) < want:
        raise ValueError(f"{prim.GetPath()}: {name} has {len(N)} values, {interp} interpolation "
                         f"needs {want}")
    if interp == "constant":
        out = np.broadcast_to(N[0], fv.shape + (3,)).copy()
    elif interp == "uniform":
        out = np.repeat(N[poly][:, None, :], 3, axis=1)
    elif interp == "faceVarying":
        out = N[fv]
    else:
        out = N[indices[fv]]
    if left_handed:
        out = out[:, [0, 2, 1]]
    return out


def read_arrival_lattice(prim, tc, n_tris: int) -> tuple[int, np.ndarray] | None:
    """(level, (n_tris, K) time codes) of the mesh's arrival lattice, or None."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(T.PRIMVAR_IGNITION_LATTICE.removeprefix("primvars:"))
    lv = prim.GetAttribute(T.IGNITION_LATTICE_LEVEL)
    if not pv or not pv.HasValue() or not lv or not lv.HasValue():
        return None
    level = int(lv.Get())
    vals = np.array(pv.Get(Usd.TimeCode(tc) if not isinstance(tc, Usd.TimeCode) else tc),
                    dtype=np.float64)
    K = node_count(max(level, 1))
    if level < 1 or vals.size != n_tris * K:
        raise ValueError(f"{prim.GetPath()}: {T.PRIMVAR_IGNITION_LATTICE} has {vals.size} values; "
                         f"level {level} on {n_tris} triangles needs {n_tris * K}")
    return level, vals.reshape(n_tris, K)
