"""Shadow rays of smooth-shaded triangle meshes start on the smooth surface.

A coarse mesh shaded with interpolated normals still casts shadows with its
flat facets: near the terminator a point whose smooth normal faces the light is
shadowed by its own neighbouring facet, and the lit area ends in facet-shaped
steps (what the flame light showed on the example sphere). The fix of Hanika,
"Hacking the shadow terminator" (Ray Tracing Gems II, 2021): move the shadow
ray's origin from the hit point p on the triangle (A, B, C, vertex normals
n_A, n_B, n_C, barycentrics b) to

    p' = p − Σ_i b_i · min(0, (p − P_i) · n_i) · n_i,

the point of the smooth "Phong" surface over p (p' = p where the triangle is
flat or convex-side safe). Only the visibility test moves; the BSDF is still
evaluated at p.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi


def shadow_origin(si, active):
    """p' of the module doc for triangle-mesh hits with vertex normals (else si.p).

    Hits on instanced copies keep p: their mesh's vertices are in the prototype's
    space, not the world space of ``si.p``, and the instance's transform is not
    reachable from the hit."""
    p = mi.Point3f(si.p)
    is_mesh = active & si.is_valid() & si.shape.is_mesh() & (si.instance == mi.ShapePtr(None))
    mesh = mi.MeshPtr(si.shape)
    is_mesh &= mesh.has_vertex_normals()
    idx = mesh.face_indices(si.prim_index, is_mesh)
    A = mesh.vertex_position(idx[0], is_mesh)
    B = mesh.vertex_position(idx[1], is_mesh)
    C = mesh.vertex_position(idx[2], is_mesh)
    nA = mesh.vertex_normal(idx[0], is_mesh)
    nB = mesh.vertex_normal(idx[1], is_mesh)
    nC = mesh.vertex_normal(idx[2], is_mesh)
    e1, e2, v = B - A, C - A, p - A
    d00, d01, d11 = dr.dot(e1, e1), dr.dot(e1, e2), dr.dot(e2, e2)
    d20, d21 = dr.dot(v, e1), dr.dot(v, e2)
    den = d00 * d11 - d01 * d01
    ok = is_mesh & (den > 0)
    inv = dr.select(ok, dr.rcp(den), 0.0)
    b1 = (d11 * d20 - d01 * d21) * inv
    b2 = (d00 * d21 - d01 * d20) * inv
    b0 = 1.0 - b1 - b2
    off = (b0 * dr.minimum(dr.dot(p - A, nA), 0.0) * nA
           + b1 * dr.minimum(dr.dot(p - B, nB), 0.0) * nB
           + b2 * dr.minimum(dr.dot(p - C, nC), 0.0) * nC)
    return dr.select(ok, p - off, p)


def shadow_start(si, active):
    """A copy of ``si`` at p' (:func:`shadow_origin`), where every shadow ray of the hit starts.

    Computed once per hit: the mesh lookups of p' are the same for all of its shadow rays."""
    s2 = mi.SurfaceInteraction3f(si)
    s2.p = shadow_origin(si, active)
    return s2


def occluded(scene, start, ds, active):
    """True where the emitter sample ``ds`` is hidden from ``start`` (:func:`shadow_start`)."""
    ray = start.spawn_ray(ds.d)
    ray.maxt = dr.select(dr.isinf(ds.dist), dr.inf, ds.dist * (1.0 - mi.math.ShadowEpsilon))
    return scene.ray_test(ray, active)
