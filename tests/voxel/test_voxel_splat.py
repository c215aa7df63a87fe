"""Splats: colour layers by distance from the centre, kernel weights, material volume."""
import numpy as np
import pytest

from usdfire.render.splat import material_volume, splat_particles


def test_layers_by_distance_from_splat_centre():
    h = 0.01
    shape = (41, 41, 41)
    origin = np.zeros(3)
    centre = np.array([[0.2, 0.2, 0.2]])                 # exactly voxel (20, 20, 20)
    cols = np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    v = splat_particles(centre, np.array([0.37]), np.array([1400.0]), origin, h, shape,
                        layer_colors=cols, layer_thresholds=np.array([1.0, 2.0, 3.0]))
    r = 0.185                                             # no voxel exactly on a layer edge
    idx = np.indices(shape).reshape(3, -1).T
    rho = np.linalg.norm(idx * h - centre, axis=1) / r
    em = v.emission.reshape(-1, 3)
    # kernel (1 - rho^2)^2 times the layer colour: closed form, float32 storage
    k = np.clip(1 - rho ** 2, 0, None) ** 2
    layer = np.minimum(np.searchsorted([1 / 3, 2 / 3, 1.0], rho), 2)
    expect = k[:, None] * cols[layer]
    np.testing.assert_allclose(em, expect, atol=1e-6)
    assert np.all(em[rho >= 1] == 0)
    # innermost yellow, then red, then blue
    assert em[np.argmin(rho)] @ [0, 1, 0] > 0.99
    assert v.bbox_min == pytest.approx(-0.005) and v.bbox_max[0] == pytest.approx(0.405)


def test_cold_particles_do_not_glow_and_bad_layers_raise():
    v = splat_particles(np.array([[0.05, 0.05, 0.05]]), np.array([0.04]), np.array([293.15]),
                        np.zeros(3), 0.01, (10, 10, 10))
    assert v.emission.max() == 0 and v.sigma_t.max() > 0
    with pytest.raises(ValueError):
        splat_particles(np.zeros((1, 3)), np.ones(1), np.ones(1), np.zeros(3), 0.1, (4, 4, 4),
                        layer_thresholds=np.array([2.0, 1.0, 3.0]))


def test_material_volume_extinction():
    d = np.zeros((4, 4, 4), np.float32)
    d[1:3, 1:3, 1:3] = 0.8
    v = material_volume(d, np.zeros(3), 0.1, density_scale=10.0)
    np.testing.assert_allclose(v.sigma_t, 10.0 * d)
    assert v.emission.max() == 0
