"""Smooth shading: a coarse UV sphere without normals looks like a fine one, and
authored faceVarying normals keep a cube's hard edges.

Frames are built by hand (:mod:`usdfire.render_model`) and rendered through the
same scene translation and integrator as a stage."""
from __future__ import annotations

import numpy as np
import trimesh

from usdfire.model import Look
from usdfire.render_model import CameraData, LightData, MeshData, RenderFrame, SurfaceColor


def _uv_sphere(n_lon: int, n_lat: int, r: float = 1.0):
    """A UV sphere of n_lon × n_lat quads split into triangles (poles as fans)."""
    th = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    T, PH = np.meshgrid(th, ph, indexing="ij")
    P = np.c_[np.sin(T).ravel() * np.cos(PH).ravel(), np.cos(T).ravel(), np.sin(T).ravel() * np.sin(PH).ravel()]
    P = np.vstack([[0, 1, 0], P, [0, -1, 0]]) * r
    idx = lambda i, j: 1 + i * n_lon + (j % n_lon)   # noqa: E731
    tris = []
    for j in range(n_lon):
        tris.append((0, idx(0, j + 1), idx(0, j)))
        tris.append((len(P) - 1, idx(n_lat - 2, j), idx(n_lat - 2, j + 1)))
    for i in range(n_lat - 2):
        for j in range(n_lon):
            a, b, c, d = idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)
            tris += [(a, b, c), (a, c, d)]
    return P, np.array(tris, dtype=np.int64)


def _render(mesh: MeshData, res=(160, 120), spp=16):
    import mitsuba as mi

    import usdfire.render.integrator  # noqa: F401
    from usdfire.render.scene import scene_from_frame

    cam = np.eye(4)
    cam[:3, 3] = [0.0, 0.0, 3.2]
    key = np.eye(4)
    a = np.radians(40.0)                              # the light comes from the upper left
    key[:3, :3] = trimesh.transformations.rotation_matrix(a, [1, 1, 0])[:3, :3]
    frame = RenderFrame(time=1.0, fps=24.0, up_axis="Y",
                        prims=[("/Mesh", mesh),
                               ("/Key", LightData("/Key", "distant", key, np.full(3, 2.0)))],
                        flames=None, look=Look(), camera=CameraData("/Cam", 50.0, 0.01, 100.0, cam))
    fs = scene_from_frame(frame, res)
    integ = mi.load_dict({"type": "layered_flames"})
    integ.set_frame(None, fs.look, (), None)
    return np.array(mi.render(mi.load_dict(fs.scene_dict), integrator=integ, spp=spp, seed=1))[..., :3]


def _mesh(P, tris, **kw):
    return MeshData("/Mesh", P, tris, np.eye(4), SurfaceColor(fallback=np.full((len(P), 3), 0.6)),
                    scheme="none", **kw)


def test_coarse_sphere_matches_fine_sphere():
    """A 32 × 16 UV sphere without normals renders within 1.5 % relative RMSE of a
    40 k+ triangle sphere (flat shading was ~4 % off). 16 spp of one distant light
    and the same seed: the noise is ~0.5 %; 1.5 % is the bound asked for."""
    Pc, tc = _uv_sphere(32, 16)
    fine = trimesh.creation.icosphere(subdivisions=6)      # 81 920 triangles
    assert len(fine.faces) >= 40_000
    a = _render(_mesh(Pc, tc))
    b = _render(_mesh(np.asarray(fine.vertices), np.asarray(fine.faces, dtype=np.int64)))
    lum_a, lum_b = a.mean(-1), b.mean(-1)
    from scipy import ndimage

    # shading, not outline: pixels 2 px inside both silhouettes (the 32-gon outline lies
    # up to ~0.3 px inside the circle, and a partly covered edge pixel differs by tens of %)
    on = ndimage.binary_erosion((lum_a > 0.01) & (lum_b > 0.01), iterations=2)
    rel = np.sqrt(np.mean((lum_a[on] - lum_b[on]) ** 2)) / np.mean(lum_b[on])
    assert rel <= 0.015, rel


def test_cube_with_facevarying_normals_keeps_hard_edges():
    """Authored faceVarying normals (one per face corner, the face's own) are used as
    given: every picture vertex normal equals its face normal, so the cube's faces
    stay flat; without them the 30° crease angle keeps them flat too."""
    from usdfire.render.picture_mesh import picture_mesh

    box = trimesh.creation.box()
    P, tris = np.asarray(box.vertices), np.asarray(box.faces, dtype=np.int64)
    fn = np.asarray(box.face_normals)
    corner = np.repeat(fn[:, None, :], 3, axis=1)
    for kw in ({"corner_normals": corner}, {}):
        pm = picture_mesh(_mesh(P, tris, **kw), 1.0, 24.0)
        c = pm.points[pm.tris]
        f = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        f /= np.linalg.norm(f, axis=1, keepdims=True)
        for k in range(3):
            assert np.allclose(pm.normals[pm.tris[:, k]], f, atol=1e-6)
