"""The face walk: move points on a triangle mesh along surface directions.

Each point lives on a face (face id + world position in that face's plane) and
moves ``p(t+dt) = p(t) + v dt`` inside its face. When it reaches an edge it
crosses into the neighbour face and its direction is re-projected there with
Beaudoin et al.'s rule

    v' = eta (N x v) x N'      (eta rescales to the original |v|),

then it continues with the distance it has left, possibly through several
faces in one step. All points are walked together: each iteration of the loop
advances every point that still has distance left to its next edge (numpy over
the active subset; no Python object per point).

Special cases: an open border stops the point on the border (status
``BORDER``); degenerate (zero-area) faces are stepped over through the edge the
point lies on; if the paper's rule gives a vector that does not enter the next
face (sharp folds, where it is ill-conditioned) the direction is unfolded about
the edge instead (the edge-parallel component kept, the rest turned into the
next face), which is the geodesic continuation.
"""
from __future__ import annotations

import numpy as np

from usdfire.surface.topology import MeshTopology
from usdfire.surface.vectors import cross_rows, unit_rows

OK, BORDER, STUCK = 0, 1, 2
#: a point leaves through an edge only when its direction's component out of the face
#: across that edge exceeds this (about the angle in radians): a point on a border edge
#: moving along it (a new front vertex between two on the border) slides instead of
#: stopping or not by the round-off of its direction
GRAZING = 1e-9
_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


def project_to_face(topo: MeshTopology, face: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit tangent of ``v`` (N, 3) in the planes of ``face`` (N,); 0 where it vanishes."""
    nrm = topo.normal[face]
    t = v - np.sum(v * nrm, axis=1, keepdims=True) * nrm
    return unit_rows(t)[0]



def cross_edge_direction(topo: MeshTopology, f: np.ndarray, g: np.ndarray, k: np.ndarray,
                         d: np.ndarray, edge_vec: np.ndarray | None = None) -> np.ndarray:
    """Direction (unit) in face ``g`` of a point leaving face ``f`` with unit direction ``d``.

    ``k`` is the local index of the crossed edge in ``g``; ``edge_vec`` its direction
    (computed from the corners of ``g`` where needed if None).
    Paper rule v' = (N x v) x N', normalised; unfolding where that fails to enter ``g``.
    """
    nf, ng = np.take(topo.normal, f, axis=0), np.take(topo.normal, g, axis=0)
    # (N x v) x N' = v (N . N') - N (v . N')
    c = d * np.einsum("ij,ij->i", nf, ng)[:, None]
    c -= nf * np.einsum("ij,ij->i", d, ng)[:, None]
    dp, ln = unit_rows(c)
    inward = np.take(topo.inward.reshape(-1, 3), 3 * g + k, axis=0)   # from the edge into g
    enters = (ln > 1e-6) & (np.einsum("ij,ij->i", dp, inward) > 1e-9)
    if not np.all(enters):
        bad = ~enters
        if edge_vec is None:
            gb, kb = g[bad], k[bad]
            ev = topo.corners[gb, _PREV[kb]] - topo.corners[gb, _NEXT[kb]]
        else:
            ev = edge_vec[bad]
        e, _ = unit_rows(ev)
        along = np.sum(d[bad] * e, axis=1)
        perp = np.sqrt(np.clip(1.0 - along ** 2, 0.0, 1.0))
        dp[bad] = along[:, None] * e + perp[:, None] * inward[bad]
        dp[bad] = unit_rows(dp[bad])[0]
    return dp


def walk(topo: MeshTopology, face: np.ndarray, pos: np.ndarray, direction: np.ndarray,
         distance: np.ndarray, max_crossings: int = 64):
    """Walk points ``distance`` (N,) stage units along unit tangent ``direction`` (N, 3).

    Returns ``(face, pos, direction, status, travelled)``: new faces (N,), positions
    (N, 3), directions (re-projected after every crossing), status (OK, BORDER, STUCK)
    and the distance actually travelled (less than asked at a border).
    """
    face = np.array(face, dtype=np.int64, copy=True)
    pos = np.array(pos, dtype=np.float64, copy=True)
    d = np.array(direction, dtype=np.float64, copy=True)
    rem = np.array(distance, dtype=np.float64, copy=True)
    n = face.shape[0]
    status = np.zeros(n, dtype=np.int8)
    entry = np.full(n, -1, dtype=np.int64)
    active = np.nonzero(rem > 0)[0]
    grad, gref, gnorm = topo.grad, topo.gref, topo.grad_norm
    adj_flat, adj_edge_flat = topo.adj.ravel(), topo.adj_edge.ravel()
    any_degenerate = bool(topo.degenerate.any())
    for it in range(max_crossings):
        if active.size == 0:
            break
        if it == 0 and active.size == n:
            # views of the state: every row is read (finishing / crossing rows are
            # disjoint) before it is written below
            f, x, dv, r, ent = face, pos, d, rem, entry
        else:
            f = face[active]
            x = pos[active]
            dv = d[active]
            r = rem[active]
            ent = entry[active]
        g = np.take(grad, f, axis=0)                            # (n, 3, 3)
        lam = np.einsum("nij,nj->ni", g, x)
        lam -= np.take(gref, f, axis=0)
        rate = np.einsum("nij,nj->ni", g, dv)
        np.maximum(lam, 0.0, out=lam)
        neg = rate < -GRAZING * np.take(gnorm, f, axis=0)
        np.negative(rate, out=rate)
        t = np.divide(lam, rate, out=np.full_like(lam, np.inf), where=neg)
        if it > 0:
            has_ent = np.nonzero(ent >= 0)[0]
            t[has_ent, ent[has_ent]] = np.inf
        tj = t.min(axis=1)
        # every point goes min(t_edge, remaining): to its end point or to the edge
        tt = np.minimum(tj, r)
        xe = dv * tt[:, None]
        xe += x
        rnew = r - tt                                            # exactly 0 when finishing
        cr = np.flatnonzero(tj < r)
        if it == 0 and active.size == n:
            pos[...] = xe
            rem[...] = rnew
        else:
            pos[active] = xe
            rem[active] = rnew
        # points that reach an edge
        idx = active[cr]
        if idx.size == 0:
            active = idx
            break
        fj, jj = f[cr], np.argmin(t[cr], axis=1)
        xe = xe[cr]
        dcr = dv[cr]
        fk = 3 * fj + jj
        nb = np.take(adj_flat, fk)
        k = np.take(adj_edge_flat, fk)
        # step over degenerate faces: leave through the other edge the point lies on
        for _hop in range(4 if any_degenerate else 0):
            deg = (nb >= 0) & topo.degenerate[np.maximum(nb, 0)]
            if not deg.any():
                break
            di = np.nonzero(deg)[0]
            gd, kd, xd = nb[di], k[di], xe[di]
            best_k = np.full(di.size, -1)
            best_dist = np.full(di.size, np.inf)
            for off in (1, 2):
                kk = (kd + off) % 3
                a = topo.corners[gd, _NEXT[kk]]
                b = topo.corners[gd, _PREV[kk]]
                ab = b - a
                s = np.clip(np.sum((xd - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0, 1)
                dist = np.linalg.norm(a + s[:, None] * ab - xd, axis=1)
                better = dist < best_dist
                best_k = np.where(better, kk, best_k)
                best_dist = np.where(better, dist, best_dist)
            nb[di] = topo.adj[gd, best_k]
            k[di] = topo.adj_edge[gd, best_k]
        stop = nb < 0
        if any_degenerate:
            stop |= topo.degenerate[np.maximum(nb, 0)]
        if stop.any():
            status[idx[stop]] = BORDER
            go = ~stop
            gi, ng, kg, fg, dg = idx[go], nb[go], k[go], fj[go], dcr[go]
        else:
            gi, ng, kg, fg, dg = idx, nb, k, fj, dcr
        if gi.size:
            d[gi] = cross_edge_direction(topo, fg, ng, kg, dg)
            face[gi] = ng
            entry[gi] = kg
        active = gi[rem[gi] > 0]
    if active.size:
        status[active] = STUCK
    travelled = np.asarray(distance, dtype=np.float64) - rem
    return face, pos, d, status, travelled
