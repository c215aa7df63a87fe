"""The explicit fire front on a triangle mesh (Beaudoin, Paquet & Poulin 2001).

A front is a set of closed polylines stored flat: vertex ``i`` has a world
position ``pos[i]`` on face ``face[i]``, a unit direction ``dirv[i]`` (its last
outward normal), a ``pinned`` flag (it sits on an open mesh border and no longer
moves) and the id of its polyline ``loop[i]``; vertices of one polyline are
contiguous and ordered so that the burnt region is on the left when walking the
polyline seen from the (consistently wound) face normals -- hence the outward
normal is ``tangent x N``.

One step (:meth:`FrontSolver.step`), following docs/design.md:

1. outward normals from the polyline (central difference, projected to the face);
2. speed |v| per vertex (:mod:`usdfire.fields.speed`), direction untouched;
3. the face walk moves every vertex ``s * dt`` (:func:`usdfire.surface.walk.walk`),
   crossing edges with v' = eta (N x v) x N'; vertices reaching a border pin there;
4. stamp arrival times on the mesh vertices near each moved vertex: a vertex is
   reached once it lies behind the nearest front vertex, at
   ``T = t + ((x_v - p) . n) / s`` (the planar extrapolation, <= t);
5. kill front vertices that entered a face that burnt earlier (every corner
   stamped, interpolated arrival more than half an edge's travel before now);
6. if any vertex died, rebuild the touched polylines from the arrival field (the
   isoline "arrival = now" by marching triangles (:mod:`usdfire.surface.isolines`),
   closed along open borders;
   marched over LOCAL_REPAIR_RINGS face rings around the touched polylines, the
   whole mesh only when a rebuilt chain runs out of that band),
   otherwise resample: insert vertices where neighbours are more than
   ``SPACING_MAX * h`` apart (walking half way along the chord), drop vertices
   closer than ``SPACING_MIN * h`` (h = the face's mean edge length).

Merges of fronts, splits, closing at a sphere's antipode and burnt holes that
must not be re-entered all go through 5-6. Separate fronts never lose vertices:
a vertex only dies once the interpolated arrival of its face is KILL_MARGIN edge
lengths of travel earlier than now, i.e. where another front burnt that ground
(tests/surface/test_surface_repair.py).

Cost per step is a fixed number of array passes over the front: normals and
speeds are computed once (shared by :meth:`FrontSolver.max_dt` and
:meth:`FrontSolver.step`), the walk and the stamping use precomputed per-face
tables (``MeshTopology.gref``, ``near6``, ``inward``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from usdfire.fields.speed import SpeedModel
from usdfire.surface.front_kernels import walk    # Dr.Jit for many points, numpy otherwise
from usdfire.surface.isolines import extract_isoline
from usdfire.surface.topology import MeshTopology, fuel_term_at
from usdfire.surface.vectors import cross_rows, segment_lengths, unit
from usdfire.surface.walk import BORDER, project_to_face

SPACING_MAX = 0.4   #: insert a vertex where a segment is longer than this * h
SPACING_MIN = 0.1   #: remove a vertex where a segment is shorter than this * h
KILL_MARGIN = 0.5   #: a vertex dies this many edge lengths (h) inside burnt ground
LOCAL_REPAIR_RINGS = 3  #: repair marches faces this many rings around the touched polylines
CFL = 0.3           #: a vertex moves at most CFL * h per sub-step
SEED_VERTICES = 16  #: vertices of the initial circle around a seed
SEED_RADIUS = 0.25  #: initial circle radius (largest direction), times the seed face's h


@dataclass(frozen=True)
class SeedWalk:
    """What :meth:`FrontSolver.add_seed` walks to place a seed circle (stage units, seconds)."""

    faces: np.ndarray        #: (K,) the seed face, once per circle vertex
    points: np.ndarray       #: (K, 3) the seed point, once per circle vertex
    directions: np.ndarray   #: (K, 3) unit directions in the face plane
    distances: np.ndarray    #: (K,) how far each vertex walks: speed * tau0
    face: int                #: the seed face (a non-degenerate neighbour of the authored one)
    point: np.ndarray        #: (3,) the seed point projected into the face plane
    t_ignite: float          #: when the seed ignites
    speeds: np.ndarray       #: (K,) front speed along each direction at the seed


@dataclass(frozen=True)
class Seed:
    """A seed circle prepared by :meth:`FrontSolver.prepare_seed`: ``time`` (seconds)
    is when it exists; ``walk`` is what :meth:`FrontSolver.add_seed` walks."""

    walk: SeedWalk
    time: float


class FrontSolver:
    """Front state on one mesh plus the arrival-time field on its vertices."""

    def __init__(self, topo: MeshTopology, vertex_fuel: np.ndarray, speed: SpeedModel,
                 t0: float = 0.0, pose=None):
        """``pose``: None for a static fuel, else the posed surface of a moving one
        (:class:`usdfire.surface.posed.PosedSurface`): the front then walks ``topo``
        (the start pose) as (face, barycentric) points, and its speed is measured on
        the pose at the current time (see :meth:`_speed`)."""
        self.topo = topo
        self.pose = pose
        self.fuel = np.asarray(vertex_fuel, dtype=np.float64)   #: F = rho * O per vertex
        # uniform fuel (the common case): F at a front vertex needs no interpolation
        self._fuel_uniform = (float(self.fuel[0]) if self.fuel.size and
                              np.all(self.fuel == self.fuel[0]) else None)
        self.speed_model = speed
        self.t = float(t0)
        self.arrival = np.full(topo.n_vertices, np.inf)
        self.t_floor = np.inf                                 #: earliest ignition so far
        self.pos = np.zeros((0, 3))
        self.face = np.zeros(0, dtype=np.int64)
        self.dirv = np.zeros((0, 3))
        self.pinned = np.zeros(0, dtype=bool)
        self.loop = np.zeros(0, dtype=np.int64)
        #: (F,) the length the front's vertex spacing, sub-step and seed size follow
        #: (stage units): the face's h, capped by the pipeline on coarse meshes so a
        #: front smaller than a face is still resolved
        self.spacing_h = topo.h
        self.vertex_steps = 0
        self.repairs = 0
        self.full_repairs = 0         #: repairs that fell back to the whole-mesh isoline
        self._links_cache = None      #: (loop array, prv, nxt)
        self._ns_cache = None         #: (t, pos, face, dirv, pinned, loop, nrm, s) of max_dt()
        # undirected vertex graph, for filling single unreached vertices inside burnt ground
        e = topo.edges
        self._vnbr = sparse.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]],
                                        np.r_[e[:, 1], e[:, 0]])),
                                       shape=(topo.n_vertices,) * 2).tocsr()
        self._vdeg = np.diff(self._vnbr.indptr)       # one-ring size (edges are unique)
        self._best_r = np.full(topo.n_vertices, np.inf)  # scratch of _stamp (kept at +inf)
        self._first_i = np.full(topo.n_vertices, np.iinfo(np.int64).max)  # scratch of _stamp

    # ------------------------------------------------------------------ layout
    @property
    def n(self) -> int:
        return int(self.face.shape[0])

    def _links(self):
        """prev/next index of every vertex inside its (closed) polyline."""
        n = self.n
        c = self._links_cache
        if c is not None and c[0] is self.loop and len(c[1]) == n:
            return c[1], c[2]
        if n == 0:
            z = np.zeros(0, dtype=np.int64)
            return z, z
        cut = np.flatnonzero(self.loop[1:] != self.loop[:-1]) + 1
        starts = np.r_[0, cut]
        ends = np.r_[cut - 1, n - 1]
        nxt = np.arange(1, n + 1)
        nxt[ends] = starts
        prv = np.arange(-1, n - 1)
        prv[starts] = ends
        self._links_cache = (self.loop, prv, nxt)
        return prv, nxt

    def _take(self, keep: np.ndarray) -> None:
        for name in ("pos", "face", "dirv", "pinned", "loop"):
            setattr(self, name, getattr(self, name)[keep])

    def _renumber(self) -> None:
        if self.n:
            _, self.loop = np.unique(self.loop, return_inverse=True)

    def loops(self) -> list[np.ndarray]:
        """Positions of every polyline (each (k, 3), closed implicitly)."""
        if self.n == 0:
            return []
        cuts = np.nonzero(self.loop[1:] != self.loop[:-1])[0] + 1
        return np.split(self.pos, cuts)

    def curves(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(points (P, 3), counts (C,)) of every closed polyline with >= 3 vertices;
        with a ``pose`` and a time ``t`` (seconds) the points are posed at t."""
        if self.n == 0:
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        counts = np.bincount(self.loop)
        keep = counts[self.loop] >= 3
        c = counts[counts >= 3]
        if self.pose is not None and t is not None:
            return self.pose.place(self.face[keep], self.pos[keep], t), c.astype(np.int64)
        return self.pos[keep].copy(), c.astype(np.int64)

    def _speed(self, fuel: np.ndarray, face: np.ndarray, pos: np.ndarray, dirs: np.ndarray,
               t: float) -> np.ndarray:
        """|v| in units of ``topo`` per second at (face, pos) moving along ``dirs``.

        On a moving fuel the law is evaluated on the posed surface at ``t`` (position,
        outward normal, the wind relative to the surface's own velocity) and the
        posed normal speed is turned into the distance to walk on ``topo``."""
        if self.pose is None:
            return self.speed_model.speed(fuel, pos, dirs, t)
        x, n, stretch, u = self.pose.speed_terms(face, pos, dirs, t)
        return self.speed_model.speed(fuel, x, n, t, surface_velocity=u) / stretch

    # ------------------------------------------------------------------ physics
    def normals(self) -> np.ndarray:
        """Outward unit normals in the surface at every front vertex."""
        prv, nxt = self._links()
        pos = self.pos
        tau = np.take(pos, nxt, axis=0)
        tau -= np.take(pos, prv, axis=0)
        fn = np.take(self.topo.normal, self.face, axis=0)
        c = cross_rows(tau, fn)          # = (tau projected to the face) x N; |c| = |projected tau|
        ln = np.sqrt(np.einsum("ij,ij->i", c, c))
        bad = ln <= 1e-300
        ln[bad] = 1.0
        nrm = c / ln[:, None]
        if bad.any():
            nrm[bad] = self.dirv[bad]
        return nrm

    def speeds(self, nrm: np.ndarray) -> np.ndarray:
        """|v| (stage units/s) of every front vertex; 0 for pinned ones."""
        if self.n == 0:
            return np.zeros(0)
        if self._fuel_uniform is not None:
            fuel = np.full(self.n, self._fuel_uniform)
        else:
            fuel = fuel_term_at(self.topo, self.fuel, self.face, self.pos)
        s = self._speed(fuel, self.face, self.pos, nrm, self.t)
        s[self.pinned] = 0.0
        return s

    def _normals_speeds(self):
        """(normals, speeds) of the current state, computed once per state (max_dt + step)."""
        c = self._ns_cache
        if (c is not None and c[0] == self.t and c[1] is self.pos and c[2] is self.face
                and c[3] is self.dirv and c[4] is self.pinned and c[5] is self.loop):
            return c[6], c[7]
        nrm = self.normals()
        s = self.speeds(nrm)
        self._ns_cache = (self.t, self.pos, self.face, self.dirv, self.pinned, self.loop, nrm, s)
        return nrm, s

    def max_dt(self) -> float:
        """Largest stable sub-step: no vertex moves more than CFL * h of its face."""
        if self.n == 0:
            return np.inf
        _, s = self._normals_speeds()
        rate = s / self.spacing_h[self.face]
        m = float(rate.max()) if rate.size else 0.0
        return CFL / m if m > 0 else np.inf

    def prepare_seed(self, face: int, point: np.ndarray, t_ignite: float) -> "Seed | None":
        """A small circle around ``point`` on ``face``, ready to be added with
        :meth:`add_seed` at its :attr:`Seed.time`; None when the speed there is 0.

        Each of SEED_VERTICES directions walks ``s_k * tau0`` so the largest radius
        is SEED_RADIUS * h; the circle is the front at ``t_ignite + tau0``. Does
        not change the solver (seeds of several ignitions can be prepared first).
        """
        topo = self.topo
        f = int(face)
        if topo.degenerate[f]:
            nb = topo.adj[f][topo.adj[f] >= 0]
            nb = nb[~topo.degenerate[nb]]
            if nb.size == 0:
                return None
            f = int(nb[0])
        th = 2 * np.pi * np.arange(SEED_VERTICES) / SEED_VERTICES
        c = topo.corners[f]
        u = unit(c[1] - c[0])
        w = np.cross(topo.normal[f], u)
        d = np.cos(th)[:, None] * u + np.sin(th)[:, None] * w
        p = np.asarray(point, dtype=np.float64)
        p = p - np.dot(p - c[0], topo.normal[f]) * topo.normal[f]
        ff = np.full(SEED_VERTICES, f)
        pp = np.broadcast_to(p, (SEED_VERTICES, 3))
        fuel = fuel_term_at(topo, self.fuel, ff, pp)
        s = self._speed(fuel, ff, pp, d, t_ignite)
        if not np.any(s > 0):
            return None
        tau0 = SEED_RADIUS * self.spacing_h[f] / s.max()
        walk_in = SeedWalk(faces=ff, points=pp.copy(), directions=d, distances=s * tau0, face=f, point=p,
                           t_ignite=float(t_ignite), speeds=s)
        return Seed(walk=walk_in, time=float(t_ignite + tau0))

    def add_seed(self, seed: Seed) -> None:
        """Add a seed's circle prepared by :meth:`prepare_seed`."""
        w = seed.walk
        ff, pp, d, dist, f, p, t_ig, s = (w.faces, w.points, w.directions, w.distances, w.face, w.point,
                                          w.t_ignite, w.speeds)
        f2, p2, d2, st, _ = walk(self.topo, ff, pp, d, dist)
        # corners of the seed face inside the circle: planar distance / speed
        corner_v = self.topo.tri[f]
        r = np.linalg.norm(self.topo.points[corner_v] - p, axis=1)
        inside = r < dist.min()
        smin = max(float(s[s > 0].min()), 1e-300)
        self.arrival[corner_v[inside]] = np.minimum(self.arrival[corner_v[inside]],
                                                    t_ig + r[inside] / smin)
        self.t_floor = min(self.t_floor, t_ig)
        new_loop = (self.loop.max() + 1) if self.n else 0
        self.pos = np.vstack([self.pos, p2])
        self.face = np.r_[self.face, f2]
        self.dirv = np.vstack([self.dirv, d2])
        self.pinned = np.r_[self.pinned, st == BORDER]
        self.loop = np.r_[self.loop, np.full(len(f2), new_loop)]

    def step(self, dt: float) -> None:
        """Advance the front by ``dt`` seconds (dt <= :meth:`max_dt` for accuracy)."""
        if self.n == 0 or dt <= 0:
            self.t += max(dt, 0.0)
            return
        nrm, s = self._normals_speeds()
        self._ns_cache = None          # the state is changed in place below
        mv = np.nonzero(~self.pinned & (s > 0))[0]
        if mv.size == self.n:
            # every vertex moves: the walk's outputs are the new state
            want = s * dt
            f2, p2, d2, st, done = walk(self.topo, self.face, self.pos, nrm, want)
            self.face, self.pos, self.dirv = f2, p2, d2
            border = st == BORDER
            p_eff = p2
            if border.any():
                self.pinned = self.pinned | border
                p_eff = p2 + d2 * (want - done)[:, None]
            self.t += dt
            self.vertex_steps += self.n
            self._stamp(mv, s, p_eff)
            dead = self._dead(s)
            if dead.any():
                self.repair(dead)
            else:
                self.resample()
            return
        self.dirv[~self.pinned] = nrm[~self.pinned]
        if mv.size:
            want = s[mv] * dt
            f2, p2, d2, st, done = walk(self.topo, self.face[mv], self.pos[mv], nrm[mv], want)
            self.face[mv], self.pos[mv], self.dirv[mv] = f2, p2, d2
            self.pinned[mv[st == BORDER]] = True
            # a vertex stopped by a border stamps as if it had gone on past it
            p_eff = p2 + d2 * (want - done)[:, None]
        self.t += dt
        self.vertex_steps += self.n
        if mv.size:
            self._stamp(mv, s[mv], p_eff)
        dead = self._dead(s)
        if dead.any():
            self.repair(dead)
        else:
            self.resample()

    # ----------------------------------------------------------- arrival field
    def _stamp(self, idx: np.ndarray, s: np.ndarray, p: np.ndarray) -> None:
        """Stamp unreached mesh vertices that the moved vertices ``idx`` (now at ``p``) passed."""
        topo = self.topo
        f = self.face[idx]
        v = np.take(topo.near6, f, axis=0).ravel()       # 3 corners + 3 opposite vertices
        sel = np.flatnonzero(np.isinf(np.take(self.arrival, v)))
        if sel.size == 0:
            return
        v = v[sel]
        owner = sel // 6
        rel = np.take(topo.points, v, axis=0)
        rel -= np.take(p, owner, axis=0)
        r = np.einsum("ij,ij->i", rel, rel)
        # the nearest moved vertex of each candidate (a scatter-min, no sort)
        best = self._best_r
        np.minimum.at(best, v, r)
        win = np.flatnonzero(r == best[v])
        best[v] = np.inf
        v = v[win]
        if v.size > 1:
            # exact ties: the first pair (lowest moved-vertex index) wins
            first = self._first_i
            k = np.arange(v.size)
            np.minimum.at(first, v, k)
            keep = first[v] == k
            first[v] = np.iinfo(np.int64).max
            if not keep.all():
                win, v = win[keep], v[keep]
        owner, rel = owner[win], rel[win]
        dsg = np.einsum("ij,ij->i", rel, np.take(self.dirv, idx[owner], axis=0))
        inside = np.flatnonzero(dsg < 0)
        if inside.size == 0:
            return
        sv = s[owner[inside]]
        T = self.t + np.divide(dsg[inside], sv, out=np.zeros_like(sv), where=sv > 0)
        self.arrival[v[inside]] = np.clip(T, self.t_floor, self.t)

    def _dead(self, s: np.ndarray) -> np.ndarray:
        """Front vertices inside ground that burnt clearly earlier (never pinned ones)."""
        topo = self.topo
        Tc = np.take(self.arrival, np.take(topo.tri, self.face, axis=0))
        full = np.isfinite(Tc[:, 0] + Tc[:, 1] + Tc[:, 2]) & ~self.pinned   # (no -inf)
        dead = np.zeros(self.n, dtype=bool)
        if not full.any():
            return dead
        i = np.nonzero(full)[0]
        lam = np.clip(topo.barycentric(self.face[i], self.pos[i]), 0.0, None)
        lam /= np.maximum(lam.sum(axis=1, keepdims=True), 1e-300)
        Ti = np.sum(lam * Tc[i], axis=1)
        with np.errstate(divide="ignore"):
            margin = KILL_MARGIN * topo.h[self.face[i]] / s[i]
        dead[i] = Ti < self.t - margin
        return dead

    def fill_holes(self) -> None:
        """Stamp unreached vertices whose whole one-ring burnt and that no front vertex is near.

        Such a vertex was passed between two sub-steps or where fronts met; its arrival
        is relaxed from its neighbours' (one Dijkstra step at the calm-air speed s0 * F,
        at most now). Vertices with no fuel are never filled.
        """
        unr = ~np.isfinite(self.arrival) & (self.fuel > 0)
        if not unr.any():
            return
        reached = np.isfinite(self.arrival).astype(np.float64)
        deg = self._vdeg
        nreach = self._vnbr @ reached
        cand = np.nonzero(unr & (deg > 0) & (nreach == deg))[0]
        if cand.size == 0:
            return
        live = ~self.pinned
        if live.any():
            dist, _ = cKDTree(self.pos[live]).query(self.topo.points[cand])
            vf = np.maximum(self.topo.vertex_face[cand], 0)
            cand = cand[dist > self.topo.h[vf]]
        if cand.size == 0:
            return
        # one relaxation step over the edges: min_u T_u + |x_v - x_u| / (s0 F)
        sub = self._vnbr[cand].tocoo()
        v, u = cand[sub.row], sub.col
        fuel = np.maximum(np.maximum(self.fuel[v], self.fuel[u]), 1e-12)
        s = max(self.speed_model.base, 1e-300) * fuel
        Tv = self.arrival[u] + np.linalg.norm(self.topo.points[v] - self.topo.points[u], axis=1) / s
        best = np.full(self.topo.n_vertices, np.inf)
        np.minimum.at(best, v, Tv)
        self.arrival[cand] = np.minimum(best[cand], self.t)

    # ------------------------------------------------------------------ repair
    def repair(self, dead: np.ndarray) -> None:
        """Rebuild the polylines that lost vertices from the arrival field."""
        self.repairs += 1
        topo = self.topo
        touched = np.zeros(int(self.loop.max()) + 1, dtype=bool)
        touched[self.loop[dead]] = True
        tmask_v = touched[self.loop]
        # faces near touched / untouched polylines (one ring of faces)
        def marks(sel):
            m = np.zeros(topo.n_faces, dtype=bool)
            f = self.face[sel]
            m[f] = True
            nb = topo.adj[f].ravel()
            m[nb[nb >= 0]] = True
            return m
        near_t = marks(tmask_v)
        near_u = marks(~tmask_v)
        alive = ~dead
        self._take(alive)
        tmask_v = tmask_v[alive]
        self.fill_holes()
        chains = None
        if LOCAL_REPAIR_RINGS > 0:
            # march only the faces within a few rings of the touched polylines; a chain
            # of theirs cut by the band's edge (a merge reaching further) -> whole mesh
            band = self._dilate(near_t, LOCAL_REPAIR_RINGS)
            band_f = np.flatnonzero(band)
            near_band = self._dilate(band, 1)
            fsel = near_band[self.face]
            chains = extract_isoline(topo, self.arrival, self.t, self.pos[fsel], faces=band_f)
            if any(c.get("broken") and near_t[c["face"][c["face"] >= 0]].any() for c in chains):
                chains = None
            else:
                chains = [c for c in chains if not c.get("broken")]
        if chains is None:
            self.full_repairs += 1
            chains = extract_isoline(topo, self.arrival, self.t, self.pos)
        kept = []
        chain_faces = np.zeros(topo.n_faces, dtype=bool)
        for c in chains:
            ft = near_t[c["face"]].any()
            fu = near_u[c["face"]].any()
            if fu and not ft:
                continue                       # the untouched explicit polyline covers it
            kept.append(c)
            chain_faces[c["face"]] = True
            nb = topo.adj[c["face"]].ravel()
            chain_faces[nb[nb >= 0]] = True
        # untouched polylines survive unless a rebuilt chain now covers them
        keep_loop = np.zeros(int(self.loop.max()) + 1 if self.n else 0, dtype=bool)
        if self.n:
            um = ~tmask_v
            ids = np.unique(self.loop[um])
            keep_loop[ids] = True
            covered = np.unique(self.loop[um & chain_faces[self.face]])
            keep_loop[covered] = False
            self._take(keep_loop[self.loop])
        base = (int(self.loop.max()) + 1) if self.n else 0
        for i, c in enumerate(kept):
            m = len(c["face"])
            self.pos = np.vstack([self.pos, c["pos"]])
            self.face = np.r_[self.face, c["face"]]
            self.dirv = np.vstack([self.dirv, np.zeros((m, 3))])
            self.pinned = np.r_[self.pinned, c["pinned"]]
            self.loop = np.r_[self.loop, np.full(m, base + i)]
        self._renumber()
        if self.n:
            nrm = self.normals()
            zero = np.linalg.norm(self.dirv, axis=1) < 0.5
            self.dirv[zero] = nrm[zero]
        self.resample()

    def _dilate(self, mask: np.ndarray, rings: int) -> np.ndarray:
        """Face mask grown by ``rings`` rings of edge neighbours."""
        adj = self.topo.adj
        m = mask.copy()
        for _ in range(rings):
            nb = adj[np.flatnonzero(m)].ravel()
            m[nb[nb >= 0]] = True
        return m

    # ---------------------------------------------------------------- resample
    def resample(self, passes: int = 3) -> None:
        """Insert vertices on long segments, drop vertices on short ones, delete tiny loops."""
        topo = self.topo
        ln = hf = None                # segment lengths i -> nxt[i], h of each vertex's face
        for _ in range(passes):
            if self.n == 0:
                return
            prv, nxt = self._links()
            if ln is None:
                ln = segment_lengths(self.pos, nxt)
                hf = np.take(self.spacing_h, self.face)
            long = ln > SPACING_MAX * hf
            if not long.any():
                break
            i = np.nonzero(long)[0]
            pos_i, pos_n = self.pos[i], self.pos[nxt[i]]
            dvec = project_to_face(topo, self.face[i], pos_n - pos_i)
            f2, p2, _, st, _ = walk(topo, self.face[i], pos_i, dvec, 0.5 * ln[i])
            # only the split segments change length: i -> new, new -> nxt[i]
            sa, sb = p2 - pos_i, pos_n - p2
            ln = ln.copy()
            ln[i] = np.sqrt(np.einsum("ij,ij->i", sa, sa))
            ln_new = np.sqrt(np.einsum("ij,ij->i", sb, sb))
            d2 = unit(self.dirv[i] + self.dirv[nxt[i]])
            pin2 = (self.pinned[i] & self.pinned[nxt[i]]) | (st == BORDER)
            # new vertex after each i (i ascending): it lands at i + 1 + rank
            new_at = i + 1 + np.arange(i.size)
            is_new = np.zeros(self.n + i.size, dtype=bool)
            is_new[new_at] = True
            old_at = np.flatnonzero(~is_new)

            def merged(a, b):
                out = np.empty((a.shape[0] + b.shape[0],) + a.shape[1:], dtype=a.dtype)
                out[old_at] = a
                out[new_at] = b
                return out
            loop_i = self.loop[i]
            ln = merged(ln, ln_new)
            hf = merged(hf, np.take(self.spacing_h, f2))
            self.pos = merged(self.pos, p2)
            self.face = merged(self.face, f2)
            self.dirv = merged(self.dirv, d2)
            self.pinned = merged(self.pinned, pin2)
            self.loop = merged(self.loop, loop_i)
        for _ in range(2):
            if self.n == 0:
                return
            prv, nxt = self._links()
            if ln is None:
                ln_prev = segment_lengths(self.pos, prv)
                hf = np.take(self.spacing_h, self.face)
            else:
                ln_prev = np.take(ln, prv)       # |pos[i] - pos[prv[i]]| from the last pass
            ln = None
            short = ln_prev < SPACING_MIN * hf
            if not short.any():
                break
            rm = short & ~short[prv]
            if not rm.any():
                break
            self._take(~rm)
        if self.n:
            counts = np.bincount(self.loop)
            free = np.bincount(self.loop, weights=~self.pinned)
            # tiny loops, and loops lying wholly on the border (nothing left to burn)
            small = (counts[self.loop] < 3) | (free[self.loop] == 0)
            if small.any():
                self._take(~small)
                self._renumber()
                self.fill_holes()
