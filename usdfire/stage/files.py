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


#: seconds the isolated trial read of a VDB may take before the file is called corrupt
VDB_PROBE_SECONDS = 60.0


def vdb_layout_problem(data: bytes) -> str | None:
    """Why the bytes of a .vdb are not a whole OpenVDB file (None if its layout holds).

    Walks the header, the file metadata and every grid descriptor, checking that
    each length and offset lies inside the file: a truncated file is named here,
    before OpenVDB (which loops forever on some truncations) sees it.
    """
    import struct

    size = len(data)

    def need(o, n):
        if o < 0 or n < 0 or o + n > size:
            raise ValueError(f"truncated: needs bytes {o}..{o + n} but the file has {size}")

    def i32(o):
        need(o, 4)
        return struct.unpack_from("<i", data, o)[0]

    def count(o, what):
        n = i32(o)
        if not 0 <= n <= 100_000:
            raise ValueError(f"corrupt: {n} {what}")
        return n, o + 4

    def string(o):
        n = i32(o)
        need(o + 4, n)
        return data[o + 4:o + 4 + n], o + 4 + n

    try:
        need(0, 12)
        version = struct.unpack_from("<I", data, 8)[0]
        if not 222 <= version <= 300:
            return f"OpenVDB file version {version} is not supported (222..300)"
        o = 12 + 8
        need(o, 1)
        has_offsets = data[o]
        o += 1 + 36
        n_meta, o = count(o, "file metadata entries")
        for _ in range(n_meta):
            _, o = string(o)
            _, o = string(o)
            n = i32(o)
            need(o + 4, n)
            o += 4 + n
        if not has_offsets:
            return None
        n_grids, o = count(o, "grids")
        for _ in range(n_grids):
            name, o = string(o)
            _, o = string(o)
            _, o = string(o)
            need(o, 24)
            gpos, bpos, epos = struct.unpack_from("<qqq", data, o)
            o += 24
            if not (o <= gpos <= bpos <= epos <= size):
                return (f"truncated or corrupt: grid {name.decode('latin1')!r} spans bytes {gpos}..{epos} "
                        f"but the file has {size}")
            o = epos
    except ValueError as exc:
        return str(exc)
    return None


#: the trial read: parse every tree (sparse; no dense copy) and walk its active voxels' bounds
_PROBE = ("import sys\n"
          "import pyopenvdb as vdb\n"
          "grids, _ = vdb.readAll(sys.argv[1])\n"
          "for g in grids:\n"
          "    g.evalActiveVoxelBoundingBox(); g.activeVoxelCount()\n")


@functools.lru_cache(maxsize=64)
def _probe(stamp: tuple) -> str | None:
    """Read the file once in a child process: a crash or a hang there is a corrupt file, here."""
    import subprocess
    import sys

    path = stamp[0]
    with open(path, "rb") as f:
        layout = vdb_layout_problem(f.read())
    if layout:
        return layout
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE, path], capture_output=True, text=True,
                              timeout=VDB_PROBE_SECONDS, errors="replace")
    except subprocess.TimeoutExpired:
        return f"reading it did not finish in {VDB_PROBE_SECONDS:g} s"
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        last = lines[-1] if lines else ""
        if proc.returncode < 0:
            return f"reading it crashed OpenVDB (signal {-proc.returncode})"
        return last or f"reading it failed (exit {proc.returncode})"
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
        stamp = _stamp(str(path))
        why = _probe(stamp)
        if why:
            raise StageError([Problem(prim, attribute, f"VDB file {path} is corrupt or truncated: {why}")])
        return _vdb_metadata(stamp)
    except StageError:
        raise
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
