"""Triangle-mesh topology for front propagation (vectorised, any mesh size).

:func:`build_topology` turns ``(points, faces)`` into a :class:`MeshTopology`:

* faces re-wound so that neighbouring faces agree on orientation (per connected
  component, by a breadth-first tree over the face adjacency); the input vertex
  order is kept, so per-vertex results map straight back to the input mesh;
* per face: unit normal, area, mean edge length ``h`` (stage units), barycentric
  gradients (so that ``lambda_j(x) = grad[f, j] . (x - V[f, j+1])``);
* adjacency across each local edge ``j`` (the edge opposite corner ``j``, from
  corner ``j+1`` to ``j+2``): ``adj[f, j]`` is the neighbour face (-1 on an open
  border) and ``adj_edge[f, j]`` the local index of the same edge in it;
* non-manifold edges (3+ faces): each face is linked to the other face that makes
  the smallest turn (the straightest continuation across the edge);
* degenerate faces (area below ``1e-12 * h_median^2``) are flagged; the face walk
  steps over them, they get no normal.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

#: relative area below which a face counts as degenerate (times median h²)
DEGENERATE_REL_AREA = 1e-12


@dataclass
class MeshTopology:
    """Adjacency and per-face geometry of a triangle mesh (world space, stage units)."""

    points: np.ndarray      #: (V, 3) float64
    tri: np.ndarray         #: (F, 3) int64, consistently wound faces
    flipped: np.ndarray     #: (F,) bool, True where the input face was re-wound
    corners: np.ndarray     #: (F, 3, 3) corner positions
    normal: np.ndarray      #: (F, 3) unit normals (0 for degenerate faces)
    area: np.ndarray        #: (F,)
    h: np.ndarray           #: (F,) mean edge length (floored at 0.1 * median for degenerate faces)
    grad: np.ndarray        #: (F, 3, 3) barycentric gradients
    degenerate: np.ndarray  #: (F,) bool
    adj: np.ndarray         #: (F, 3) neighbour across local edge j, -1 = border
    adj_edge: np.ndarray    #: (F, 3) local edge index of the shared edge in the neighbour
    edge_id: np.ndarray     #: (F, 3) undirected edge id of each local edge
    edges: np.ndarray       #: (E, 2) vertex pairs (sorted) of the undirected edges
    edge_face: np.ndarray   #: (E,) a non-degenerate face holding each edge (-1 if none)
    edge_local: np.ndarray  #: (E,) local index of the edge in ``edge_face``
    nonmanifold: np.ndarray  #: (E,) bool, edge shared by 3+ faces
    border_next: np.ndarray  #: (V,) next vertex along the open border (face on the left), -1
    border_face: np.ndarray  #: (V,) face holding the border edge leaving each vertex, -1
    vertex_face: np.ndarray  #: (V,) one non-degenerate face touching each vertex, -1 if none
    h_median: float
    #: derived in __post_init__ (for the face walk and the stamping):
    gref: np.ndarray = field(init=False, repr=False)    #: (F, 3) grad[f, j] . V[f, j+1]
    opp: np.ndarray = field(init=False, repr=False)     #: (F, 3) vertex opposite edge j in adj[f, j], -1
    inward: np.ndarray = field(init=False, repr=False)  #: (F, 3, 3) unit grad (into the face from edge j)
    grad_norm: np.ndarray = field(init=False, repr=False)  #: (F, 3) |grad[f, j]| (1 / height over edge j)
    #: (F, 6) corners then opposite vertices (a border's missing one repeats corner j)
    near6: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        ref = self.corners[:, [1, 2, 0], :]
        self.gref = np.einsum("fij,fij->fi", self.grad, ref)
        g, k = self.adj, self.adj_edge
        self.opp = np.where(g >= 0, self.tri[np.maximum(g, 0), np.maximum(k, 0)], -1)
        self.near6 = np.ascontiguousarray(np.c_[self.tri, np.where(self.opp >= 0, self.opp, self.tri)])
        n = np.linalg.norm(self.grad, axis=2, keepdims=True)
        self.grad_norm = np.ascontiguousarray(n[..., 0])
        self.inward = np.divide(self.grad, n, out=np.zeros_like(self.grad), where=n > 1e-300)

    @property
    def n_faces(self) -> int:
        return int(self.tri.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.points.shape[0])

    def barycentric(self, face: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(N, 3) barycentric coordinates of points ``x`` (N, 3) in faces ``face`` (N,)."""
        g = np.take(self.grad, face, axis=0)
        return np.einsum("nij,nj->ni", g, x) - np.take(self.gref, face, axis=0)


def _face_geometry(points: np.ndarray, tri: np.ndarray):
    c = points[tri]                                     # (F, 3, 3)
    e = c[:, [2, 0, 1], :] - c[:, [1, 2, 0], :]         # edge opposite corner j: V[j+2]-V[j+1]
    cr = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    a2 = np.linalg.norm(cr, axis=1)                     # twice the area
    elen = np.linalg.norm(e, axis=2)
    return c, e, cr, a2, elen


def build_topology(points: np.ndarray, faces: np.ndarray, path: str = "") -> MeshTopology:
    """Build :class:`MeshTopology`; raises ValueError (naming ``path``) on bad input."""
    points = np.asarray(points, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise ValueError(f"{path}: points must be a finite (V, 3) array, got shape {points.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] == 0:
        raise ValueError(f"{path}: faceVertexIndices must triangulate to (F, 3), got {faces.shape}")
    if faces.min() < 0 or faces.max() >= points.shape[0]:
        raise ValueError(f"{path}: faceVertexIndices out of range [0, {points.shape[0]}): "
                         f"min {faces.min()}, max {faces.max()}")
    nV, nF = points.shape[0], faces.shape[0]

    # ---- undirected edges of each local edge j (opposite corner j) ----
    a = faces[:, [1, 2, 0]]
    b = faces[:, [2, 0, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = (lo * nV + hi).ravel()
    uniq, edge_id, counts = np.unique(key, return_inverse=True, return_counts=True)
    edge_id = edge_id.reshape(nF, 3)
    edges = np.stack([uniq // nV, uniq % nV], axis=1)

    c, e, cr, a2, elen = _face_geometry(points, faces)
    h = elen.mean(axis=1)
    pos_h = h[h > 0]
    h_med = float(np.median(pos_h)) if pos_h.size else 1.0
    degenerate = a2 < 2 * DEGENERATE_REL_AREA * h_med ** 2
    # an edge with coincident endpoints joins nothing
    he_face = np.repeat(np.arange(nF), 3)
    he_local = np.tile(np.arange(3), nF)
    he_edge = edge_id.ravel()

    # ---- pair half-edges: manifold (count 2) edges vectorised ----
    order = np.argsort(he_edge, kind="stable")
    sorted_edge = he_edge[order]
    starts = np.searchsorted(sorted_edge, np.arange(uniq.size))
    adj = np.full((nF, 3), -1, dtype=np.int64)
    adj_edge = np.full((nF, 3), -1, dtype=np.int64)
    two = np.nonzero(counts == 2)[0]
    h0, h1 = order[starts[two]], order[starts[two] + 1]
    adj[he_face[h0], he_local[h0]] = he_face[h1]
    adj_edge[he_face[h0], he_local[h0]] = he_local[h1]
    adj[he_face[h1], he_local[h1]] = he_face[h0]
    adj_edge[he_face[h1], he_local[h1]] = he_local[h0]

    # ---- non-manifold edges: the straightest continuation (rare; small loop) ----
    nonmanifold = counts > 2
    if nonmanifold.any():
        nrm = np.divide(cr, a2[:, None], out=np.zeros_like(cr), where=a2[:, None] > 0)
        # inward in-plane edge normal of each half-edge: N x edge (points to the corner)
        inward = np.cross(nrm[:, None, :], e)
        inward /= np.maximum(np.linalg.norm(inward, axis=2, keepdims=True), 1e-300)
        for eid in np.nonzero(nonmanifold)[0]:
            hs = order[starts[eid]:starts[eid] + counts[eid]]
            fs, ls = he_face[hs], he_local[hs]
            m = inward[fs, ls]                     # (k, 3)
            score = -(m @ m.T)                     # straight continuation: inward_g = -inward_f
            np.fill_diagonal(score, -np.inf)
            score[:, degenerate[fs]] -= 10.0       # prefer a real face
            best = np.argmax(score, axis=1)
            adj[fs, ls] = fs[best]
            adj_edge[fs, ls] = ls[best]
    # a face is never its own neighbour (duplicate faces sharing an edge twice)
    self_loop = adj == np.arange(nF)[:, None]
    adj[self_loop] = -1
    adj_edge[self_loop] = -1

    # ---- consistent orientation: parity along a BFS tree over the adjacency ----
    src = np.repeat(np.arange(nF), 3)
    dst = adj.ravel()
    ok = dst >= 0
    g = sparse.coo_matrix((np.ones(ok.sum()), (src[ok], dst[ok])), shape=(nF, nF)).tocsr()
    ncomp, label = csgraph.connected_components(g, directed=False)
    roots = np.unique(label, return_index=True)[1]
    # super-root node nF joined to one face per component -> a single BFS
    sup = sparse.coo_matrix((np.ones(roots.size), (np.full(roots.size, nF), roots)),
                            shape=(nF + 1, nF + 1))
    g2 = sparse.bmat([[g, None], [None, sparse.csr_matrix((1, 1))]]).tocsr() + sup.tocsr()
    _, pred = csgraph.breadth_first_order(g2, nF, directed=False, return_predecessors=True)
    pred = pred[:nF].astype(np.int64)
    pred[pred == nF] = -1
    pred[pred < 0] = -1
    has_pred = pred >= 0
    x = np.zeros(nF, dtype=np.int8)
    fp = np.nonzero(has_pred)[0]
    if fp.size:
        jloc = np.argmax(adj[fp] == pred[fp, None], axis=1)
        kloc = adj_edge[fp, jloc]
        x[fp] = (faces[fp, (jloc + 1) % 3] == faces[pred[fp], (kloc + 1) % 3]).astype(np.int8)
    # XOR along the path to the root by pointer jumping
    p = pred.copy()
    acc = x.copy()
    while np.any(p >= 0):
        m = p >= 0
        acc[m] ^= acc[p[m]]
        p_new = np.full_like(p, -1)
        p_new[m] = p[p[m]]
        p = p_new
    flipped = acc.astype(bool)

    # ---- apply the flips: swap corners 1 and 2 (local edges 1 and 2 swap too) ----
    tri = faces.copy()
    tri[flipped] = tri[flipped][:, [0, 2, 1]]
    perm = np.array([0, 2, 1])
    adj_f = adj.copy()
    adj_e = adj_edge.copy()
    adj_f[flipped] = adj[flipped][:, perm]
    adj_e[flipped] = adj_edge[flipped][:, perm]
    valid = adj_f >= 0
    nb_flipped = np.zeros_like(valid)
    nb_flipped[valid] = flipped[adj_f[valid]]
    adj_e = np.where(valid & nb_flipped, perm[np.maximum(adj_e, 0)], adj_e)
    edge_id_f = edge_id.copy()
    edge_id_f[flipped] = edge_id[flipped][:, perm]

    c, e, cr, a2, elen = _face_geometry(points, tri)
    normal = np.divide(cr, a2[:, None], out=np.zeros_like(cr), where=~degenerate[:, None])
    area = 0.5 * a2
    grad = np.cross(normal[:, None, :], e)
    grad = np.divide(grad, a2[:, None, None], out=np.zeros_like(grad),
                     where=~degenerate[:, None, None])
    h = np.maximum(elen.mean(axis=1), 0.1 * h_med)

    # ---- per edge: a non-degenerate face holding it ----
    nE = uniq.size
    edge_face = np.full(nE, -1, dtype=np.int64)
    edge_local = np.full(nE, -1, dtype=np.int64)
    good = ~degenerate[he_face]
    edge_face[edge_id_f.ravel()[good]] = he_face[good]
    edge_local[edge_id_f.ravel()[good]] = he_local[good]

    # ---- open border, walked with the face on the left (face order) ----
    border_next = np.full(nV, -1, dtype=np.int64)
    border_face = np.full(nV, -1, dtype=np.int64)
    bf, bl = np.nonzero(adj_f < 0)
    if bf.size:
        tail = tri[bf, (bl + 1) % 3]
        head = tri[bf, (bl + 2) % 3]
        border_next[tail] = head
        border_face[tail] = bf
    vertex_face = np.full(nV, -1, dtype=np.int64)
    nd = np.nonzero(~degenerate)[0]
    vertex_face[tri[nd].ravel()] = np.repeat(nd, 3)

    return MeshTopology(points=points, tri=tri, flipped=flipped, corners=c, normal=normal,
                        area=area, h=h, grad=grad, degenerate=degenerate, adj=adj_f,
                        adj_edge=adj_e, edge_id=edge_id_f, edges=edges, edge_face=edge_face,
                        edge_local=edge_local, nonmanifold=nonmanifold, border_next=border_next,
                        border_face=border_face, vertex_face=vertex_face, h_median=h_med)


def fuel_term_at(topo: MeshTopology, vertex_fuel: np.ndarray, face: np.ndarray,
                 x: np.ndarray) -> np.ndarray:
    """F = rho * O (precomputed per mesh vertex as ``vertex_fuel``) interpolated at x in face."""
    lam = np.clip(topo.barycentric(face, x), 0.0, None)
    lam /= np.maximum(lam.sum(axis=1, keepdims=True), 1e-300)
    return np.sum(lam * vertex_fuel[topo.tri[face]], axis=1)
