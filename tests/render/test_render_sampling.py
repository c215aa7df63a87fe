"""Emitter sampling weights of an emitting mesh (the ember band of a burning sphere).

The ember mesh gets ``sampling_weight`` ∝ ∫ L dA / R² like the other lights
(:func:`usdfire.render.lights.set_sampling_weights`). A weight only changes
which light a shadow sample picks, never the expected image: that is checked
here by rendering the same frame with the weight as set and with the old
weight of 1.
"""
import numpy as np
import trimesh

import demo_stages as ds
from usdfire.render.scene import ensure_variant

ensure_variant()
import mitsuba as mi  # noqa: E402

from usdfire.render.field import bake  # noqa: E402
from usdfire.render.frame import field_params, reference_length  # noqa: E402
from usdfire.render_stage import build_scene  # noqa: E402


def _frame(res=(48, 36)):
    fs = build_scene(ds.burning_sphere_stage(n_flames=40), 1.0, res)
    return fs, mi.load_dict(fs.scene_dict)


def _glowing_mesh(scene):
    return next(s for s in scene.shapes() if s.is_mesh() and s.emitter() is not None)


def test_ember_mesh_weight_is_its_power():
    fs, scene = _frame()
    mesh = _glowing_mesh(scene)
    P = np.array(mesh.vertex_positions_buffer()).reshape(-1, 3)
    F = np.array(mesh.faces_buffer()).reshape(-1, 3)
    L = np.array(mesh.attribute_buffer("vertex_ember")).reshape(-1, 3).mean(1)
    lo, hi = fs.bounds
    R2 = (0.5 * np.linalg.norm(hi - lo)) ** 2
    power = float(np.sum(trimesh.Trimesh(P, F, process=False).area_faces * L[F].mean(1))) / R2
    # the strongest light is the distant key light (weight 1), of irradiance 0.25 (its
    # normalized intensity): the band's weight is its power over that; 1e-3 relative
    # (float32 buffers, the disc's solid angle π tan²θ for π sin²θ at θ = 0.27°)
    assert max(e.sampling_weight() for e in scene.emitters()) == 1.0
    assert np.isclose(mesh.emitter().sampling_weight(), power / 0.25, rtol=1e-3)
    # the band is dim next to the sun: it gets a small share of the shadow rays, not 1 in 3
    assert mesh.emitter().sampling_weight() < 0.05


def test_ember_weight_leaves_the_expected_image():
    fs, scene = _frame()
    baked = bake(fs.flames, field_params(fs.look))
    integ = mi.load_dict({"type": "layered_flames"})
    integ.set_frame(baked, fs.look, (), reference_length(fs, baked))
    weighted = np.array(mi.render(scene, integrator=integ, spp=256, seed=1))
    mesh = _glowing_mesh(scene)
    params = mi.traverse(mesh)
    params["emitter.sampling_weight"] = 1.0
    params.update()
    equal = np.array(mi.render(mi.load_dict(fs.scene_dict), integrator=integ, spp=256, seed=2))
    # the image means of two seeds differ by ~0.5 % at 256 spp; 2 % allows 4 sigma
    for rows in (slice(None), slice(24, None)):          # whole frame; the floor under the band
        a, b = weighted[rows].mean(), equal[rows].mean()
        assert abs(a - b) <= 0.02 * b, (rows, a, b)
