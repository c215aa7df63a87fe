"""Isolines of the arrival-time field on a triangle mesh (marching triangles).

:func:`extract_isoline` returns the closed boundary polylines of the reached
region ``{arrival <= now}``: how the front solver (:mod:`usdfire.surface.front`)
rebuilds its polylines after vertices died, so that merges, splits and closing
at a pole are ordinary cases. Chains ending on open mesh borders are closed
along the border through the reached border vertices. Positions in stage units
(world space), arrival times in seconds.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from usdfire.surface.topology import MeshTopology


def _list_rank(nxt: np.ndarray) -> np.ndarray:
    """Distance to the end of each chain of the successor array ``nxt`` (-1 = end)."""
    n = nxt.size
    dist = (nxt >= 0).astype(np.int64)
    p = nxt.copy()
    while np.any(p >= 0):
        m = p >= 0
        dist[m] += dist[p[m]] * 1  # accumulate
        newp = np.full(n, -1)
        newp[m] = p[p[m]]
        p = newp
    return dist


def extract_isoline(topo: MeshTopology, arrival: np.ndarray, now: float,
                    front_pos: np.ndarray, faces: np.ndarray | None = None) -> list[dict]:
    """Closed boundary polylines of the reached region {arrival <= now} (marching triangles).

    The crossing on an edge between a reached vertex u and an unreached one w sits at
    ``d_u / (d_u + d_w)`` from u, with d the distance to the nearest front vertex of
    ``front_pos`` (the explicit front, the best estimate of where it is now).
    Chains that end on open borders are closed along the border through the reached
    border vertices (those are pinned). Returns dicts with ``pos``, ``face``, ``pinned``.

    ``faces`` (optional, face ids) restricts the marching to those faces (a local
    repair); a chain cut where the subset ends (an end on an edge that is not an
    open border) is returned with ``broken=True`` and not closed.
    """
    if faces is None:
        inside = np.isfinite(arrival) & (arrival <= now)
        ins = inside[topo.tri]
        cnt = ins.sum(axis=1)
        mf = np.nonzero((cnt == 1) | (cnt == 2))[0]
    else:
        inside = arrival <= now                  # (inf compares False)
        ins = inside[topo.tri[faces]]
        cnt = ins.sum(axis=1)
        sub = np.nonzero((cnt == 1) | (cnt == 2))[0]
        mf = faces[sub]
        ins, cnt = ins[sub], cnt[sub]
    if mf.size == 0:
        return []
    if faces is None:
        insm = ins[mf]
        cnt = cnt[mf]
    else:
        insm = ins
    single = cnt == 1
    k = np.where(single, np.argmax(insm, axis=1), np.argmin(insm, axis=1))
    start_loc = np.where(single, (k + 2) % 3, (k + 1) % 3)
    end_loc = np.where(single, (k + 1) % 3, (k + 2) % 3)
    s_edge = topo.edge_id[mf, start_loc]
    e_edge = topo.edge_id[mf, end_loc]
    # crossing points on every straddling edge
    cross_edges = np.unique(np.r_[s_edge, e_edge])
    ev = topo.edges[cross_edges]
    u_in = inside[ev[:, 0]]
    u = np.where(u_in, ev[:, 0], ev[:, 1])
    w = np.where(u_in, ev[:, 1], ev[:, 0])
    if front_pos.shape[0]:
        tree = cKDTree(front_pos)
        # each mesh vertex once (it ends several straddling edges)
        uv, inv = np.unique(np.r_[u, w], return_inverse=True)
        dist, _ = tree.query(topo.points[uv])
        du, dw = dist[inv[:u.size]], dist[inv[u.size:]]
        lam = np.clip(du / np.maximum(du + dw, 1e-300), 0.02, 0.98)
    else:
        lam = np.full(u.size, 0.5)
    cpos = topo.points[u] + lam[:, None] * (topo.points[w] - topo.points[u])

    def epos(eids):
        return cpos[np.searchsorted(cross_edges, eids)]
    # successor of each segment: the segment starting on its end edge
    order = np.argsort(s_edge, kind="stable")
    ss = s_edge[order]
    loc = np.searchsorted(ss, e_edge)
    locc = np.minimum(loc, ss.size - 1)
    found = (loc < ss.size) & (ss[locc] == e_edge)
    nxt = np.where(found, order[locc], -1)
    nxt[nxt == np.arange(nxt.size)] = -1
    # keep the successor map injective (non-manifold edges may offer several)
    if np.any(nxt >= 0):
        tgt = nxt[nxt >= 0]
        src = np.nonzero(nxt >= 0)[0]
        _, first = np.unique(tgt, return_index=True)
        keep = np.zeros(src.size, dtype=bool)
        keep[first] = True
        nxt[src[~keep]] = -1
    m = nxt.size
    has_pred = np.zeros(m, dtype=bool)
    has_pred[nxt[nxt >= 0]] = True
    ok = nxt >= 0
    g = sparse.coo_matrix((np.ones(ok.sum()), (np.nonzero(ok)[0], nxt[ok])), shape=(m, m))
    ncomp, comp = csgraph.connected_components(g, directed=False)
    comp_open = np.zeros(ncomp, dtype=bool)
    comp_open[comp[~has_pred]] = True
    # cut each cycle before its smallest segment
    root = np.full(ncomp, m)
    np.minimum.at(root, comp, np.arange(m))
    cyc = ~comp_open[comp]
    cut = cyc & (nxt >= 0) & (nxt == root[comp])
    chain_nxt = nxt.copy()
    chain_nxt[cut] = -1
    dist = _list_rank(chain_nxt)
    order = np.lexsort((-dist, comp))
    comp_sorted = comp[order]
    cuts = np.nonzero(comp_sorted[1:] != comp_sorted[:-1])[0] + 1
    seg_face = mf
    vface = np.where(topo.degenerate[seg_face], topo.edge_face[s_edge], seg_face)
    out_open, out = [], []
    for segs in np.split(order, cuts):
        c = comp[segs[0]]
        if segs.size == 0:
            continue
        pos = epos(s_edge[segs])
        face = vface[segs]
        if comp_open[c]:
            last = segs[-1]
            efc = topo.edge_face[e_edge[last]]
            pos = np.vstack([pos, epos(e_edge[last:last + 1])])
            face = np.r_[face, efc if topo.degenerate[seg_face[last]] else seg_face[last]]
            if faces is not None and not (_on_border(topo, s_edge[segs[0]])
                                          and _on_border(topo, e_edge[last])):
                out.append(dict(pos=pos, face=face, pinned=np.zeros(len(face), dtype=bool),
                                broken=True))
                continue
            out_open.append(dict(pos=pos, face=face, start=s_edge[segs[0]], end=e_edge[last]))
        else:
            out.append(dict(pos=pos, face=face, pinned=np.zeros(len(face), dtype=bool)))
    out.extend(_close_along_border(topo, inside, out_open))
    return [c for c in out if (faces is not None and c.get("broken"))
            or (len(c["face"]) >= 3 and np.all(c["face"] >= 0))]


def _on_border(topo: MeshTopology, eid) -> bool:
    """Whether undirected edge ``eid`` lies on the open border."""
    a, b = topo.edges[int(eid)]
    return bool(topo.border_next[a] == b or topo.border_next[b] == a)


def _close_along_border(topo: MeshTopology, inside: np.ndarray, chains: list[dict]) -> list[dict]:
    """Join open chains (ending on border edges) through the reached border vertices."""
    if not chains:
        return []
    by_start = {int(c["start"]): i for i, c in enumerate(chains)}
    used = np.zeros(len(chains), dtype=bool)
    e = topo.edges
    nv_total = topo.n_vertices
    keys = e[:, 0] * nv_total + e[:, 1]          # sorted (np.unique order)
    result = []
    limit = topo.n_vertices + 10
    for i0 in range(len(chains)):
        if used[i0]:
            continue
        pos_parts, face_parts, pin_parts = [], [], []
        broken = False
        i = i0
        while True:
            used[i] = True
            c = chains[i]
            pin = np.zeros(len(c["face"]), dtype=bool)
            pin[0] = pin[-1] = True
            pos_parts.append(c["pos"])
            face_parts.append(c["face"])
            pin_parts.append(pin)
            a, b = e[c["end"]]
            if topo.border_next[a] == b and inside[b]:
                cur = b
            elif topo.border_next[b] == a and inside[a]:
                cur = a
            else:
                break                          # not a border edge: close with a chord
            bp, bf = [], []
            nxt_chain = -1
            for _ in range(limit):
                bp.append(topo.points[cur])
                bf.append(topo.border_face[cur])
                nv = topo.border_next[cur]
                if nv < 0:
                    break
                if inside[nv]:
                    cur = nv
                    continue
                lo, hi = min(cur, nv), max(cur, nv)
                eid = int(np.searchsorted(keys, lo * nv_total + hi))
                if eid >= keys.size or keys[eid] != lo * nv_total + hi:
                    eid = -1
                nxt_chain = by_start.get(eid, -1)
                broken = eid >= 0 and nxt_chain < 0      # its chain lies outside a subset
                break
            if bp:
                pos_parts.append(np.asarray(bp))
                face_parts.append(np.asarray(bf, dtype=np.int64))
                pin_parts.append(np.ones(len(bp), dtype=bool))
            if nxt_chain < 0 or used[nxt_chain]:
                break
            i = nxt_chain
        result.append(dict(pos=np.vstack(pos_parts), face=np.concatenate(face_parts),
                           pinned=np.concatenate(pin_parts), broken=broken))
    return result
