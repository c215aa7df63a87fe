"""OpenVDB files: the only module that touches ``pyopenvdb``.

Dense numpy grids (:class:`usdfire.model.Grid`) in and out. Debian's OpenVDB 10
bindings are built for numpy 1.x and ``copyFromArray`` ignores strides, so every
array is made C-contiguous float32 before it is copied in.

What is written, for Houdini, Blender and other OpenVDB readers:

* float grids (``density``, ``temperature``) are fog volumes (``class`` =
  fog volume) with background 0. A grid whose ``Grid.metadata["background"]``
  is b != 0 is stored as value - b, with b in the grid metadata
  ``value_offset``: the fluid's ``temperature`` (Kelvin, background the
  ambient) is stored as Kelvin **above the ambient**, 0 where the air is at
  ambient, as Houdini's and Blender's fire shaders expect; :func:`read_vdb`
  adds ``value_offset`` back, so readers of this module get Kelvin (a level
  set keeps its background as the OpenVDB background);
* vec3 grids are velocities: class ``unknown``, ``vector_type`` =
  contravariant relative (so a transform of the grid rotates and scales them
  like positions), in stage units per second along the world axes;
* only voxels that differ from the background are active (within
  :data:`SPARSE_TOLERANCE` of the grid's largest deviation: solver noise);
* ``creator`` = ``usdfire <version>`` on the file and every grid; any other
  ``Grid.metadata`` (e.g. ``units``) becomes string/float grid metadata,
  which Houdini shows as primitive attributes;
* ``half=True`` stores floats as 16-bit halves (``saveFloatAsHalf``).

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


#: OpenVDB vector types by the names its metadata uses
_VECTOR_TYPES = {"invariant": "INVARIANT", "covariant": "COVARIANT",
                 "covariant normalize": "COVARIANT_NORMALIZE",
                 "contravariant relative": "CONTRAVARIANT_RELATIVE",
                 "contravariant absolute": "CONTRAVARIANT_ABSOLUTE"}
#: a voxel within this fraction of the grid's largest |value - background| is stored
#: as background (inactive): float32 noise of a solver, not data
SPARSE_TOLERANCE = 1e-6
#: grid metadata: the value a float grid was stored relative to (added back on reading)
VALUE_OFFSET = "value_offset"


def creator() -> str:
    """``creator`` metadata of every file and grid written: ``usdfire <version>``."""
    import usdfire

    return f"usdfire {usdfire.__version__}"


def _to_vdb_grid(name: str, grid: Grid, half: bool = False):
    vdb = _require()
    data = np.asarray(grid.data)
    offset = float(grid.metadata.get("background") or 0.0)
    background = 0.0
    if data.ndim == 3 and grid.grid_class == "level_set":      # background = the band's outside distance
        background, offset = offset, 0.0
        out = vdb.FloatGrid(background)
    elif data.ndim == 3:
        out = vdb.FloatGrid(0.0)
    elif data.ndim == 4 and data.shape[3] == 3:
        out = vdb.Vec3SGrid()
        offset = 0.0
    else:
        raise ValueError(f"grid {name!r}: expected (nx, ny, nz) or (nx, ny, nz, 3), got {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"grid {name!r}: non-finite values")
    if not grid.voxel_size > 0:
        raise ValueError(f"grid {name!r}: voxel_size must be > 0, got {grid.voxel_size}")
    arr = np.ascontiguousarray(data, dtype=np.float32)
    if offset:
        arr = np.ascontiguousarray(arr - np.float32(offset))   # a field over the background value
    excess = float(np.abs(arr - background).max(initial=0.0))
    tol = SPARSE_TOLERANCE * excess
    out.copyFromArray(arr, (0, 0, 0), (tol, tol, tol) if data.ndim == 4 else tol)
    xform = vdb.createLinearTransform(voxelSize=float(grid.voxel_size))
    xform.translate(tuple(float(c) for c in grid.origin))  # post-multiplied: scale, then move
    out.transform = xform
    out.name = name
    if data.ndim == 4:
        # vectors are velocities (stage units / s, world axes): DCCs transform them with the grid
        vtype = str(grid.metadata.get("vector_type", "contravariant relative"))
        if vtype not in _VECTOR_TYPES:
            raise ValueError(f"grid {name!r}: vector_type {vtype!r} is not one of {sorted(_VECTOR_TYPES)}")
        out.vectorType = getattr(vdb.VectorType, _VECTOR_TYPES[vtype])
        out.gridClass = vdb.GridClass.UNKNOWN if grid.grid_class != "level_set" else vdb.GridClass.LEVEL_SET
    else:
        out.gridClass = getattr(vdb.GridClass, _CLASSES.get(grid.grid_class, "UNKNOWN"))
    out.creator = creator()
    out.saveFloatAsHalf = bool(half)
    for key, value in grid.metadata.items():
        if key not in ("background", "vector_type"):
            out[key] = value
    if offset:
        out[VALUE_OFFSET] = offset
    # the dense shape, so a grid whose border voxels are background reads back whole
    out["usdfire:dims"] = "x".join(str(int(n)) for n in data.shape[:3])
    return out


def write_vdb(path: str | os.PathLike, grids: dict[str, Grid], metadata: dict | None = None,
              half: bool = False) -> Path:
    """Write ``grids`` (name -> Grid) to one .vdb file; returns the path.

    See the module doc for what is stored; ``half``: float values stored as
    16-bit halves (``saveFloatAsHalf``; ~3 decimal digits, half the size).
    """
    vdb = _require()
    if not grids:
        raise ValueError(f"{path}: no grids to write")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    vdb_grids = [_to_vdb_grid(name, g, half) for name, g in grids.items()]
    meta = {"creator": creator()}
    meta.update(metadata or {})
    vdb.write(str(path), grids=vdb_grids, metadata=meta)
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
    offset = float(g[VALUE_OFFSET]) if VALUE_OFFSET in g.metadata else 0.0
    if offset:
        data += np.float32(offset)
    voxel = g.transform.voxelSize()
    if not np.allclose(voxel, voxel[0]):
        raise ValueError(f"grid {g.name!r}: non-uniform voxel size {voxel} is not supported")
    origin = np.array(g.transform.indexToWorld(tuple(int(c) for c in lo)), dtype=np.float64)
    cls = {"fog volume": "fog", "level set": "level_set"}.get(str(g.gridClass), "unknown")
    meta = {k: v for k, v in g.metadata.items() if not k.startswith("usdfire:") and k not in _VDB_BUILTIN_META}
    if offset:
        meta.pop(VALUE_OFFSET, None)
        meta["background"] = offset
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
