"""Refinement of subdivision-surface meshes before they reach Mitsuba.

A ``UsdGeom.Mesh`` whose ``subdivisionScheme`` is ``catmullClark`` (USD's
fallback) or ``loop`` is a control cage: drawn as is it shows its facets.
:func:`refine` fan-triangulates the cage and applies ``levels`` steps of Loop
subdivision with trimesh (:func:`trimesh.remesh.subdivide_loop`), and refines
per-vertex attributes (colours, ``st``, char fractions) with the same masks, so
they stay attached to the surface.

For ``loop`` cages this is the scheme itself. For ``catmullClark`` cages it is
an approximation: the Loop limit surface of the triangulated cage is smooth
and lies close to the Catmull-Clark limit surface, but not on it (quads are
split along one diagonal, which can show as a faint twist on coarse cages).
There is no maintained Python binding of OpenSubdiv on PyPI to do the exact
scheme. Creases, corners and ``interpolateBoundary`` are not honoured.
``bilinear`` and ``none`` meshes are drawn as authored.

The simulation itself (fronts, ignition times, flames) always runs on the
authored cage: only the picture is refined.
"""
from __future__ import annotations

import hashlib
import warnings
from collections import OrderedDict

import numpy as np

#: schemes refined by :func:`refine`
SMOOTH_SCHEMES = ("catmullClark", "loop")
#: refinement levels by default (each multiplies the triangle count by 4)
DEFAULT_LEVELS = 2
#: refinement stops before a mesh would exceed this many triangles (a dense cage
#: needs fewer levels to look smooth, and each level costs 4x the time)
MAX_TRIANGLES = 500_000
#: refined blocks kept between calls (frames of one render share cage and colours)
CACHE_SIZE = 32

_cache: "OrderedDict[tuple, np.ndarray]" = OrderedDict()


def array_digest(a: np.ndarray) -> bytes:
    """A cache key of an array's bytes and shape (16-byte BLAKE2b + the shape)."""
    a = np.ascontiguousarray(a)
    return hashlib.blake2b(a.view(np.uint8).reshape(-1), digest_size=16).digest() + str(a.shape).encode()


def _loop(block: np.ndarray, faces: np.ndarray, levels: int, faces_key: bytes):
    """trimesh Loop subdivision of one (V, 3) block, cached on (faces, levels, block)."""
    from trimesh.remesh import subdivide_loop

    key = (faces_key, levels, array_digest(block))
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    out = subdivide_loop(block, faces, iterations=levels)
    _cache[key] = out
    while len(_cache) > CACHE_SIZE:
        _cache.popitem(last=False)
    return out


def levels_for(n_triangles: int, scheme: str, levels: int = DEFAULT_LEVELS) -> int:
    """How many Loop steps a cage of ``n_triangles`` gets: 0 for non-smooth schemes,
    at most ``levels``, fewer when the result would pass :data:`MAX_TRIANGLES`."""
    if scheme not in SMOOTH_SCHEMES or n_triangles == 0:
        return 0
    k = 0
    while k < levels and n_triangles * 4 ** (k + 1) <= MAX_TRIANGLES:
        k += 1
    return k


def refine(points: np.ndarray, triangles: np.ndarray, levels: int,
           attributes: dict[str, np.ndarray] | None = None):
    """``levels`` Loop steps of a triangle mesh and its per-vertex ``attributes``.

    ``points`` (V, 3), ``triangles`` (T, 3) int, each attribute (V,) or (V, k).
    Returns (points (V', 3), triangles (T·4^levels, 3), refined attributes with
    the same trailing shapes). ``levels = 0`` returns the inputs unchanged.
    Results are cached on the content of the arrays (the cage and its colours are
    refined once per render, not once per frame); constant attributes are not
    refined at all.
    Raises ValueError (from trimesh) for non-manifold edges shared by more than
    two faces of one connected piece.
    """
    attributes = dict(attributes or {})
    P = np.asarray(points, dtype=np.float64)
    F = np.ascontiguousarray(triangles, dtype=np.int64)
    if levels <= 0:
        return P, F, attributes
    fkey = array_digest(F)
    P2, F2 = _loop(P, F, levels, fkey)
    out = {}
    for name, values in attributes.items():
        a = np.asarray(values, dtype=np.float64)
        flat = a.reshape(len(P), -1)
        if len(flat) and np.all(flat == flat[0]):   # Loop weights sum to 1: constants stay
            out[name] = np.broadcast_to(a[:1], (len(P2),) + a.shape[1:]).copy()
            continue
        cols = []
        for j in range(0, flat.shape[1], 3):       # trimesh refines 3 columns at a time
            block = np.zeros((len(P), 3))
            block[:, :min(3, flat.shape[1] - j)] = flat[:, j:j + 3]
            refined, F_attr = _loop(block, F, levels, fkey)
            if F_attr.shape != F2.shape or not np.array_equal(F_attr, F2):
                raise RuntimeError("subdivision topology differs between positions and attributes")
            cols.append(refined[:, :min(3, flat.shape[1] - j)])
        out[name] = np.concatenate(cols, axis=1).reshape((len(P2),) + a.shape[1:])
    return P2, F2, out


class SubdivisionWarning(UserWarning):
    """A subdivision cage the renderer draws unrefined."""


def refine_cage(where: str, points, triangles, scheme: str, attributes=None):
    """:func:`refine` with :func:`levels_for`; a cage trimesh cannot refine (edges
    shared by more than two faces) is drawn as authored, with a
    :class:`SubdivisionWarning` naming the prim ``where``."""
    levels = levels_for(len(triangles), scheme)
    try:
        return refine(points, triangles, levels, attributes)
    except ValueError as exc:
        warnings.warn(f"{where}: subdivisionScheme {scheme!r} not refined ({exc}); drawn as its cage",
                      SubdivisionWarning, stacklevel=2)
        return refine(points, triangles, 0, attributes)
