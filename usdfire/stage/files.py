"""The one guarded reader of files a stage points at: fuel VDBs, wind VDBs, sublayers, text.

Any failure — missing, a directory, empty, unreadable, another format, truncated,
corrupt — becomes a :class:`Problem` (or a :class:`StageError` carrying it)
naming the prim, the attribute and the path, instead of whatever exception the
library underneath raised (``OSError``, ``KeyError``, ``RuntimeError``,
``Tf.ErrorException``, ``UnicodeDecodeError``...).

VDB reads go through :mod:`usdfire.stage.vdb`; a grid's size is checked from
the file's metadata (active bounding box, active voxel count) before any voxel
is read, so a sparse file with two voxels far apart is refused with numbers
rather than densified over its bounding box.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path

from usdfire import limits
from usdfire.stage.problems import Problem, StageError

#: first bytes of every OpenVDB file (magic number 0x56444220, little-endian int64)
VDB_MAGIC = b" BDV\x00\x00\x00\x00"
#: first bytes of a USD crate (.usdc) file and of a text (.usda) layer
USDC_MAGIC = b"PXR-USDC"
USDA_MAGIC = b"#usda"


def file_problem(path: str | os.PathLike | None, prim: str, attribute: str,
                 what: str = "file", magic: bytes | None = None) -> Problem | None:
    """Why ``path`` cannot be read as ``what`` (None if it looks readable)."""
    if not path:
        return Problem(prim, attribute, f"the {what} path does not resolve to a file")
    p = Path(path)
    if not p.exists():
        return Problem(prim, attribute, f"{what} {p} does not exist")
    if p.is_dir():
        return Problem(prim, attribute, f"{what} {p} is a directory, not a file")
    if not p.is_file():
        return Problem(prim, attribute, f"{what} {p} is not a regular file")
    try:
        with open(p, "rb") as f:
            head = f.read(max(len(magic or b""), 8))
    except OSError as exc:
        return Problem(prim, attribute, f"{what} {p} cannot be read: {exc.strerror or exc}")
    if not head:
        return Problem(prim, attribute, f"{what} {p} is empty (0 bytes)")
    if magic and not head.startswith(magic):
        return Problem(prim, attribute, f"{what} {p} is not in that format (it starts with "
                                        f"{head[:8]!r}, expected {magic!r})")
    return None


def _stamp(path: str) -> tuple:
    st = os.stat(path)
    return (os.path.realpath(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _vdb_metadata(stamp: tuple):
    from usdfire.stage import vdb
    return vdb.read_grid_info(stamp[0])


@functools.lru_cache(maxsize=4)
def _vdb_grids(stamp: tuple, names: tuple[str, ...]):
    from usdfire.stage import vdb
    return vdb.read_vdb(stamp[0], names=list(names))


def _fail(prim: str, attribute: str, path, exc: BaseException) -> Problem:
    why = str(exc).strip() or type(exc).__name__
    return Problem(prim, attribute, f"VDB file {path} is corrupt or truncated: cannot be read "
                                    f"({type(exc).__name__}: {why})")


def vdb_grid_info(path, prim: str, attribute: str) -> dict:
    """Grid name -> :class:`usdfire.stage.vdb.GridInfo` of a .vdb, from its metadata only."""
    bad = file_problem(path, prim, attribute, "VDB file", VDB_MAGIC)
    if bad:
        raise StageError([bad])
    try:
        return _vdb_metadata(_stamp(str(path)))
    except Exception as exc:  # pyopenvdb raises OSError, KeyError, RuntimeError, ValueError...
        raise StageError([_fail(prim, attribute, path, exc)]) from None


def vdb_problems(path, prim: str, attribute: str, grid: str, vector: bool,
                 name_attribute: str) -> list[Problem]:
    """Everything that stops ``grid`` of the .vdb at ``path`` from being read and used."""
    try:
        info = vdb_grid_info(path, prim, attribute)
    except StageError as exc:
        return exc.problems
    if grid not in info:
        return [Problem(prim, name_attribute, f"grid {grid!r} not in {path} (has {sorted(info)})")]
    g = info[grid]
    if g.vector != vector:
        want = "a vec3 grid" if vector else "a float grid"
        return [Problem(prim, name_attribute, f"grid {grid!r} in {path} is {g.value_type}; expected {want}")]
    if g.dense_voxels > limits.MAX_GRID_VOXELS:
        return [Problem(prim, attribute,
                        f"grid {grid!r} in {path} has {g.active_voxels} active voxels spread over an "
                        f"active bounding box {g.bbox_min}..{g.bbox_max} of {g.dense_voxels:.3g} voxels "
                        f"({g.dense_bytes / 2**30:.3g} GiB dense); usdfire solves on dense grids of "
                        f"at most {limits.MAX_GRID_VOXELS:.3g} voxels: crop or split the VDB")]
    if not g.uniform_voxels:
        return [Problem(prim, attribute, f"grid {grid!r} in {path}: non-uniform voxel size "
                                         f"{g.voxel_size} is not supported")]
    try:
        grids = _vdb_grids(_stamp(str(path)), (grid,))
    except Exception as exc:
        return [_fail(prim, attribute, path, exc)]
    import numpy as np
    if not np.all(np.isfinite(grids[grid].data)):
        return [Problem(prim, attribute, f"grid {grid!r} in {path} holds non-finite values (NaN/inf)")]
    return []


def read_vdb_grid(path, prim: str, attribute: str, grid: str):
    """The :class:`usdfire.model.Grid` ``grid`` of a .vdb; :class:`StageError` naming prim/attribute/path."""
    info = vdb_grid_info(path, prim, attribute)
    if grid not in info:
        raise StageError([Problem(prim, attribute, f"grid {grid!r} not in {path} (has {sorted(info)})")])
    try:
        return _vdb_grids(_stamp(str(path)), (grid,))[grid]
    except Exception as exc:
        raise StageError([_fail(prim, attribute, path, exc)]) from None


def read_text(path, prim: str = "", attribute: str = "") -> str:
    """A text file (e.g. a ``.usda`` layer) as str: bytes that are not UTF-8 are replaced, not fatal."""
    bad = file_problem(path, prim or str(path), attribute, "text file")
    if bad:
        raise StageError([bad])
    return Path(path).read_bytes().decode("utf-8", errors="replace")


def layer_file_problem(path: str, owner: str) -> Problem | None:
    """Why the layer file at ``path`` (a sublayer or reference of ``owner``) cannot be opened."""
    ext = Path(path).suffix.lower()
    magic = {".usdc": USDC_MAGIC, ".usda": USDA_MAGIC}.get(ext)
    return file_problem(path, owner, "subLayers", "layer", magic)
