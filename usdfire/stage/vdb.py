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
from dataclasses import dataclass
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
    from usdfire.stage.reproducible import stable_vdb_uuid
    stable_vdb_uuid(path)   # same grids -> same bytes (OpenVDB's header UUID is random)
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


@dataclass(frozen=True)
class GridInfo:
    """One grid of a .vdb file as its metadata describes it (no voxel read)."""

    name: str
    value_type: str               #: e.g. "float", "vec3s"
    active_voxels: int            #: active voxel count stored in the file
    bbox_min: tuple[int, int, int]  #: active bounding box, index space (inclusive)
    bbox_max: tuple[int, int, int]
    voxel_size: tuple[float, float, float]
    dims: tuple[int, int, int] | None = None  #: the dense shape usdfire recorded when it wrote the file
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: world position of index (0, 0, 0)

    @property
    def vector(self) -> bool:
        return self.value_type.startswith("vec3")

    @property
    def shape(self) -> tuple[int, int, int]:
        """Dense shape of the active bounding box (what :func:`read_vdb` allocates)."""
        if self.dims:
            return self.dims
        return tuple(max(int(h) - int(l) + 1, 1) for l, h in zip(self.bbox_min, self.bbox_max))

    @property
    def index_lo(self) -> tuple[int, int, int]:
        """Index of the first voxel :func:`read_vdb` reads."""
        return (0, 0, 0) if self.dims else self.bbox_min

    @property
    def dense_voxels(self) -> int:
        n = 1
        for s in self.shape:
            n *= s
        return n

    @property
    def dense_bytes(self) -> int:
        return self.dense_voxels * 4 * (3 if self.vector else 1)

    @property
    def uniform_voxels(self) -> bool:
        return bool(np.allclose(self.voxel_size, self.voxel_size[0]))


def read_grid_info(path: str | os.PathLike) -> dict[str, GridInfo]:
    """Name -> :class:`GridInfo` for every grid of a .vdb, from the file's metadata only.

    Sizes are known before any voxel is read, so a caller can refuse a sparse grid
    whose active bounding box is far too big to densify (two voxels 3000 apart
    span 2.7e10 voxels) instead of allocating it.
    """
    vdb = _require()
    out = {}
    for g in vdb.readAllGridMetadata(str(path)):
        meta = g.metadata
        lo = tuple(int(c) for c in meta.get("file_bbox_min", (0, 0, 0)))
        hi = tuple(int(c) for c in meta.get("file_bbox_max", (-1, -1, -1)))
        out[g.name] = GridInfo(name=g.name, value_type=str(g.valueTypeName),
                               active_voxels=int(meta.get("file_voxel_count", 0)),
                               bbox_min=lo, bbox_max=hi,
                               voxel_size=tuple(float(c) for c in g.transform.voxelSize()),
                               dims=tuple(int(n) for n in meta["usdfire:dims"].split("x"))
                               if "usdfire:dims" in meta else None,
                               origin=tuple(float(c) for c in g.transform.indexToWorld((0, 0, 0))))
    return out


def read_vdb(path: str | os.PathLike, names: list[str] | None = None) -> dict[str, Grid]:
    """Read grids of a .vdb file as dense :class:`Grid` objects (name -> Grid).

    Each grid is densified over its active bounding box only (or the dense shape
    usdfire recorded when it wrote the file). ``names``: only these grids (all
    when None). Check sizes first with :func:`read_grid_info` (the guarded reader
    :mod:`usdfire.stage.files` does).
    """
    vdb = _require()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"VDB file not found: {path}")
    if names is None:
        grids, _meta = vdb.readAll(str(path))
    else:
        grids = [vdb.read(str(path), name) for name in names]
    return {g.name: _from_vdb_grid(g) for g in grids}


def read_file_metadata(path: str | os.PathLike) -> dict:
    """File-level metadata of a .vdb file."""
    return dict(_require().readMetadata(str(path)))
