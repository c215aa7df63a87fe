"""OpenVDB files: the only module that touches ``pyopenvdb``.

Dense numpy grids (:class:`usdfire.model.Grid`) in and out. Debian's OpenVDB 10
bindings are built for numpy 1.x and ``copyFromArray`` ignores strides, so every
array is made C-contiguous float32 before it is copied in.

A float grid's ``metadata["background"]`` (e.g. ambient temperature) becomes the
OpenVDB background value: voxels equal to it are stored inactive.

Transform convention: voxel ``(i, j, k)`` is centred at
``origin + (i, j, k) * voxel_size`` (OpenVDB's cell-centred index space with a
linear transform: scale by ``voxel_size``, then translate by ``origin``).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from usdfire.model import Grid

try:
    import pyopenvdb as _vdb
except ImportError as exc:  # pragma: no cover - set-up problem, reported clearly
    _vdb = None
    _IMPORT_ERROR = exc
else:
    _IMPORT_ERROR = None

_CLASSES = {"fog": "FOG_VOLUME", "level_set": "LEVEL_SET", "unknown": "UNKNOWN"}


def _require():
    if _vdb is None:
        raise RuntimeError("pyopenvdb is not importable (run `make setup`: it links Debian's "
                           f"python3-openvdb into the venv): {_IMPORT_ERROR}")
    return _vdb


def _to_vdb_grid(name: str, grid: Grid):
    vdb = _require()
    data = np.asarray(grid.data)
    background = grid.metadata.get("background")
    if data.ndim == 3:
        out = vdb.FloatGrid(float(background or 0.0))
    elif data.ndim == 4 and data.shape[3] == 3:
        out = vdb.Vec3SGrid()
    else:
        raise ValueError(f"grid {name!r}: expected (nx, ny, nz) or (nx, ny, nz, 3), got {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"grid {name!r}: non-finite values")
    if not grid.voxel_size > 0:
        raise ValueError(f"grid {name!r}: voxel_size must be > 0, got {grid.voxel_size}")
    tol = (0.0, 0.0, 0.0) if data.ndim == 4 else 0.0
    out.copyFromArray(np.ascontiguousarray(data, dtype=np.float32), (0, 0, 0), tol)
    xform = vdb.createLinearTransform(voxelSize=float(grid.voxel_size))
    xform.translate(tuple(float(c) for c in grid.origin))  # post-multiplied: scale, then move
    out.transform = xform
    out.name = name
    out.gridClass = getattr(vdb.GridClass, _CLASSES.get(grid.grid_class, "UNKNOWN"))
    for key, value in grid.metadata.items():
        if key != "background":
            out[key] = value
    # the dense shape, so a grid whose border voxels are background reads back whole
    out["usdfire:dims"] = "x".join(str(int(n)) for n in data.shape[:3])
    return out


def write_vdb(path: str | os.PathLike, grids: dict[str, Grid], metadata: dict | None = None) -> Path:
    """Write ``grids`` (name -> Grid) to one .vdb file; returns the path."""
    vdb = _require()
    if not grids:
        raise ValueError(f"{path}: no grids to write")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    vdb_grids = [_to_vdb_grid(name, g) for name, g in grids.items()]
    vdb.write(str(path), grids=vdb_grids, metadata=dict(metadata or {}))
    return path


def _from_vdb_grid(g) -> Grid:
    dims = g["usdfire:dims"] if "usdfire:dims" in g.metadata else None
    if dims:
        shape = tuple(int(n) for n in dims.split("x"))
        lo = (0, 0, 0)
    else:
        lo, hi = g.evalActiveVoxelBoundingBox()
        shape = tuple(int(h - l + 1) for l, h in zip(lo, hi))
        if any(n <= 0 for n in shape):
            shape, lo = (1, 1, 1), (0, 0, 0)
    vec = g.valueTypeName.startswith("vec3")
    data = np.zeros(shape + ((3,) if vec else ()), dtype=np.float32)
    g.copyToArray(data, ijk=tuple(int(c) for c in lo))
    voxel = g.transform.voxelSize()
    if not np.allclose(voxel, voxel[0]):
        raise ValueError(f"grid {g.name!r}: non-uniform voxel size {voxel} is not supported")
    origin = np.array(g.transform.indexToWorld(tuple(int(c) for c in lo)), dtype=np.float64)
    cls = {"fog volume": "fog", "level set": "level_set"}.get(str(g.gridClass), "unknown")
    meta = {k: v for k, v in g.metadata.items() if not k.startswith("usdfire:") and k not in _VDB_BUILTIN_META}
    return Grid(data=data, voxel_size=float(voxel[0]), origin=origin, grid_class=cls, metadata=meta)


_VDB_BUILTIN_META = {"class", "file_bbox_min", "file_bbox_max", "file_compression",
                     "file_mem_bytes", "file_voxel_count", "name", "value_type",
                     "is_saved_as_half_float", "vector_type", "is_local_space", "creator"}


def read_vdb(path: str | os.PathLike) -> dict[str, Grid]:
    """Read every grid of a .vdb file as dense :class:`Grid` objects (name -> Grid)."""
    vdb = _require()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"VDB file not found: {path}")
    grids, _meta = vdb.readAll(str(path))
    return {g.name: _from_vdb_grid(g) for g in grids}


def read_file_metadata(path: str | os.PathLike) -> dict:
    """File-level metadata of a .vdb file."""
    return dict(_require().readMetadata(str(path)))
