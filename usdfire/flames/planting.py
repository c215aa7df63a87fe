"""Planting flame roots on the burning region of a surface fuel.

A point p of a :class:`~usdfire.model.FuelMesh` is *burning* at time t
(seconds) when ``arrival(p) ≤ t < arrival(p) + fuel.burn_duration``, where
``arrival`` is the per-vertex arrival time of the front (seconds, ``inf`` =
never) interpolated barycentrically inside each face. A face with a vertex
that is never reached has ``arrival = inf`` inside (conservative: no flame is
ever planted where the front may not have been). On meshes whose faces are
larger than the front's detail, ``arrival`` is the surface solver's
:class:`~usdfire.fields.arrival.ArrivalLattice` instead: arrival times on a
lattice inside every face, so flames grow with the front inside faces that no
vertex of the front has reached yet (a floor of two triangles burns from its
first sub-step).

Flames are born by a Poisson process in space and time: births per stage
unit² per second = ``rate · d(p) · [p burning at τ]``, with d the fuel density
(per vertex, interpolated). With ``rate = flames_density / lifetime`` the
number of live flames on a steadily burning area A is Poisson with mean
``flames_density · ∫_A d dA`` (Little's law for an M/G/∞ population), which is
the schema's "flames per m² of burning surface".

The sampler is exact (no discretisation in time): candidates are drawn with
the majorant intensity ``rate · max_face(d)`` uniformly over the faces that
can burn in the window and over the window's duration, then thinned by
``d(p)/max_face(d)`` and by the burning test at their own birth time τ
(Lewis–Shedler thinning). Faces are chosen area-weighted (trimesh areas),
points uniformly inside them (the square-root barycentric trick).

Roots are stored as (face, barycentric), so a root stays attached to the
surface point where it was born even if the mesh moves.

Candles: :func:`candle_roots` gives one root per ``FireIgnition`` seed (its
projected surface point), for fuels with no spread.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from usdfire.fields.arrival import ArrivalLattice
from usdfire.model import FuelMesh, Ignition


@dataclass
class Roots:
    """Flame roots on one mesh."""

    face: np.ndarray    #: (N,) int64 triangle index
    bary: np.ndarray    #: (N, 3) float64 barycentric coordinates (sum 1, ≥ 0)
    birth: np.ndarray   #: (N,) float64 birth time, seconds

    @classmethod
    def empty(cls) -> "Roots":
        return cls(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))

    def __len__(self) -> int:
        return int(self.face.shape[0])


def face_areas(fuel: FuelMesh) -> np.ndarray:
    """(F,) triangle areas, stage units²."""
    return trimesh.triangles.area(fuel.points[fuel.faces])


def interpolate(values: np.ndarray, fuel: FuelMesh, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Barycentric interpolation of a per-vertex field at (face, bary) points.

    ``inf`` at any vertex of the face gives ``inf`` (never nan), whatever the
    weights.
    """
    v = np.asarray(values, dtype=np.float64)[fuel.faces[face]]        # (N, 3)
    anyinf = np.any(np.isinf(v), axis=1)
    out = np.sum(np.where(np.isinf(v), 0.0, v) * bary, axis=1)
    out[anyinf] = np.inf
    return out


def arrival_at(arrival, fuel: FuelMesh, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Arrival (seconds) at (face, bary) points of a per-vertex record (:func:`interpolate`)
    or of an :class:`ArrivalLattice`."""
    if isinstance(arrival, ArrivalLattice):
        return arrival.at(face, bary)
    return interpolate(arrival, fuel, face, bary)


def surface_points(fuel: FuelMesh, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """(N, 3) world positions of (face, bary) points, stage units."""
    tri = fuel.points[fuel.faces[face]]                                # (N, 3, 3)
    return np.einsum("nk,nkd->nd", bary, tri)


def extend_arrival(fuel: FuelMesh, arrival: np.ndarray, t_end: float, speed: float) -> np.ndarray:
    """Arrival times with the never-reached rim filled in, for interpolation inside faces.

    ``arrival`` is the solver's final field (seconds, inf = not reached by the
    end of the run, ``t_end``). A face with one reached and one unreached vertex
    holds part of the burning region, but barycentric interpolation with an inf
    corner would exclude the whole face, so flames would lag a full face behind
    the front. Each unreached vertex next to a reached one gets the arrival the
    front would have there at ``speed`` (stage units/s): min over reached edge
    neighbours u of a_u + |p_v − p_u| / speed, but never before ``t_end`` (it
    was not reached in the run: blocked, or not yet). Other vertices keep inf.
    """
    arrival = np.asarray(arrival, dtype=np.float64)
    if speed <= 0 or np.all(np.isfinite(arrival)) or not np.any(np.isfinite(arrival)):
        return arrival.copy()
    e = fuel.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    e = np.concatenate([e, e[:, ::-1]])                   # both directions: u -> v
    u, v = e[:, 0], e[:, 1]
    keep = np.isfinite(arrival[u]) & np.isinf(arrival[v])
    u, v = u[keep], v[keep]
    est = arrival[u] + np.linalg.norm(fuel.points[v] - fuel.points[u], axis=1) / speed
    out = arrival.copy()
    filled = np.full(arrival.shape, np.inf)
    np.minimum.at(filled, v, est)
    rim = np.isfinite(filled)
    out[rim] = np.maximum(filled[rim], t_end)
    return out


def is_burning(arrival_at: np.ndarray, t: np.ndarray | float, burn_duration: float) -> np.ndarray:
    """arrival ≤ t < arrival + burn_duration (inf arrival: never)."""
    a = np.asarray(arrival_at, dtype=np.float64)
    return np.isfinite(a) & (a <= t) & (t < a + burn_duration)


def _check(fuel: FuelMesh, arrival: np.ndarray) -> np.ndarray:
    arrival = np.asarray(arrival, dtype=np.float64)
    if arrival.shape != (fuel.vertex_count,):
        raise ValueError(f"{fuel.path}: arrival time has shape {arrival.shape}, expected "
                         f"({fuel.vertex_count},) (one per vertex)")
    if np.any(np.isnan(arrival)) or np.any(arrival == -np.inf):
        raise ValueError(f"{fuel.path}: primvars:fire:ignitionTime has nan or -inf values")
    if fuel.density.shape != (fuel.vertex_count,):
        raise ValueError(f"{fuel.path}: fire:fuel:density has {fuel.density.size} values, expected "
                         f"one per vertex ({fuel.vertex_count})")
    return arrival


def uniform_face_points(rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 3) barycentric coordinates uniform over a triangle."""
    r = rng.random((count, 2))
    s = np.sqrt(r[:, 0])
    return np.stack([1.0 - s, s * (1.0 - r[:, 1]), s * r[:, 1]], axis=1)


def plant_births(fuel: FuelMesh, arrival: np.ndarray, t0: float, t1: float, rate: float,
                 rng: np.random.Generator) -> Roots:
    """Flames born on ``fuel`` in the window (t0, t1] (seconds).

    ``arrival`` (V,) per-vertex arrival time, seconds (inf = never), or an
    :class:`ArrivalLattice` (seconds) of ``fuel.faces``;
    ``rate`` births per stage unit² per second at fuel density 1 (≥ 0).
    Returns the accepted roots with their birth times, sorted by birth time.
    Non-combustible fuels and zero-density parts get none.
    """
    lattice = isinstance(arrival, ArrivalLattice)
    if lattice:
        _check(fuel, np.zeros(fuel.vertex_count))
        if arrival.n_faces != fuel.faces.shape[0]:
            raise ValueError(f"{fuel.path}: arrival lattice has {arrival.n_faces} faces, "
                             f"expected {fuel.faces.shape[0]}")
    else:
        arrival = _check(fuel, arrival)
    if not fuel.combustible or rate <= 0.0 or t1 <= t0 or fuel.faces.shape[0] == 0:
        return Roots.empty()
    fd = fuel.density[fuel.faces]
    dmax = fd.max(axis=1)
    # a point of the face burns at some τ in (t0, t1] only if its arrival lies in
    # (t0 − burn, t1]; the interpolated arrival lies in [min, max] of the face
    if lattice:
        lo, hi = arrival.face_range()          # a lattice face burns in part (inf nodes: not yet)
        ok = np.isfinite(lo)
    else:
        fa = arrival[fuel.faces]                                       # (F, 3)
        lo, hi = fa.min(axis=1), fa.max(axis=1)
        ok = np.all(np.isfinite(fa), axis=1)
    can = ok & (lo <= t1) & (hi > t0 - fuel.burn_duration) & (dmax > 0.0)
    cand = np.flatnonzero(can)
    if cand.size == 0:
        return Roots.empty()
    w = face_areas(fuel)[cand] * dmax[cand]
    total = float(w.sum())
    if total <= 0.0:
        return Roots.empty()
    n = int(rng.poisson(rate * total * (t1 - t0)))
    if n == 0:
        return Roots.empty()
    face = cand[rng.choice(cand.size, size=n, p=w / total)]
    bary = uniform_face_points(rng, n)
    tau = rng.uniform(t0, t1, size=n)
    u = rng.random(n)
    a = arrival_at(arrival, fuel, face, bary)
    d = np.sum(fuel.density[fuel.faces[face]] * bary, axis=1)
    keep = is_burning(a, tau, fuel.burn_duration) & (u * dmax[face] < d)
    order = np.argsort(tau[keep], kind="stable")
    return Roots(face[keep][order], bary[keep][order], tau[keep][order])


def expected_births(fuel: FuelMesh, rate: float, duration: float) -> float:
    """Expected number of births on a fuel burning everywhere for ``duration`` s:
    rate · duration · ∫ d dA (exact for per-vertex linear d: area/3 per vertex)."""
    area = face_areas(fuel)
    return float(rate * duration * np.sum(area * fuel.density[fuel.faces].mean(axis=1)))


def barycentric_of(fuel: FuelMesh, face: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of ``points`` (N, 3) projected into ``face`` (N,), clamped
    to the triangle (trimesh's closest-point barycentrics, renormalised)."""
    tri = fuel.points[fuel.faces[face]]
    b = trimesh.triangles.points_to_barycentric(tri, points)
    b = np.clip(np.nan_to_num(b, nan=1.0 / 3.0), 0.0, None)
    s = b.sum(axis=1, keepdims=True)
    return np.where(s > 0, b / np.where(s > 0, s, 1.0), 1.0 / 3.0)


def candle_roots(fuel: FuelMesh, ignitions: list[Ignition]) -> tuple[Roots, np.ndarray]:
    """One root per ignition seed on ``fuel``, born at the ignition's ``fire:time``.

    Seeds whose face is unknown (``-1``) are projected with trimesh's closest
    point. Seeds on zero fuel density, or on a non-combustible fuel, get none.
    Returns ``(roots, ignition_index)`` with the index of each root's ignition.
    """
    if not fuel.combustible or not ignitions:
        return Roots.empty(), np.zeros(0, np.int64)
    faces, pts, birth, owner = [], [], [], []
    for j, ig in enumerate(ignitions):
        sp = np.asarray(ig.surface_points, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(ig.faces, dtype=np.int64).reshape(-1)
        if f.shape[0] != sp.shape[0]:
            raise ValueError(f"{ig.path}: fire:points has {sp.shape[0]} projected seeds but "
                             f"{f.shape[0]} faces")
        if np.any(f < 0) or np.any(f >= fuel.faces.shape[0]):
            mesh = trimesh.Trimesh(fuel.points, fuel.faces, process=False)
            sp, _, f = trimesh.proximity.closest_point(mesh, sp)
            f = np.asarray(f, dtype=np.int64)
        faces.append(f)
        pts.append(sp)
        birth.append(np.full(f.shape[0], float(ig.time)))
        owner.append(np.full(f.shape[0], j, dtype=np.int64))
    face = np.concatenate(faces)
    bary = barycentric_of(fuel, face, np.concatenate(pts))
    birth = np.concatenate(birth)
    owner = np.concatenate(owner)
    d = np.sum(fuel.density[fuel.faces[face]] * bary, axis=1)
    keep = d > 0.0
    return Roots(face[keep], bary[keep], birth[keep]), owner[keep]
