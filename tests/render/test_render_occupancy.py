"""Empty-space skipping: the occupancy grid is conservative (every point where
the trilinear field reaches the lowest layer threshold lies in an occupied
cell), and renders with and without skipping are the same image."""
import numpy as np
import pytest

import demo_stages as ds
from usdfire.backend import from_numpy
from usdfire.render.field import bake
from usdfire.render.frame import field_params
from usdfire.render.occupancy import build_occupancy
from usdfire.render_stage import build_scene, render_frame
from usdfire.render.volumes import EmissiveVolume


def test_occupancy_is_conservative():
    import mitsuba as mi
    st = ds.burning_sphere_stage(n_flames=30)
    fs = build_scene(st, 1.0, (32, 24))
    baked = bake(fs.flames, field_params(fs.look))
    th = float(np.min(fs.look.layer_thresholds))
    og = build_occupancy((baked.bbox_min, baked.bbox_max), baked, th, block=4)
    assert 0.0 < og.fraction < 0.5
    rng = np.random.default_rng(0)
    p = baked.bbox_min + rng.random((200_000, 3)) * (baked.bbox_max - baked.bbox_min)
    uvw = (p - baked.bbox_min) / (baked.bbox_max - baked.bbox_min)
    val = baked.texture.eval(mi.Point3f(*(from_numpy(mi.Float, uvw[:, c]) for c in range(3))))
    I = np.array(val[0])
    hot = I >= th
    assert hot.sum() > 100
    c = np.clip(np.floor((p[hot] - og.lo) / og.cell).astype(int), 0, np.array(og.dims) - 1)
    assert og.occ[c[:, 0], c[:, 1], c[:, 2]].all()
    lo, hi = og.occupied_bounds()
    assert np.all(p[hot] >= lo - 1e-6) and np.all(p[hot] <= hi + 1e-6)


def test_volume_boxes_are_occupied():
    v = EmissiveVolume("v", np.array([0.2, 0.2, 0.2]), np.array([0.4, 0.5, 0.6]),
                       np.ones((2, 2, 2), np.float32), np.zeros(3, np.float32),
                       np.zeros((2, 2, 2, 3), np.float32))
    og = build_occupancy((np.zeros(3), np.ones(3)), None, 0.0, [v])
    lo, hi = og.occupied_bounds()
    assert np.all(lo <= v.bbox_min) and np.all(hi >= v.bbox_max)
    assert og.fraction < 0.2


@pytest.mark.parametrize("block", [None, 1, 4])
def test_skipping_renders_the_same_image(block):
    # the skipped samples are exactly zero and the kept ones the same: equal to float round-off
    st = ds.burning_sphere_stage(n_flames=40)
    a = render_frame(st, 1.0, (64, 48), spp=4, seed=3, integrator_props={"skip_empty": False})
    b = render_frame(st, 1.0, (64, 48), spp=4, seed=3,
                     integrator_props={} if block is None else {"occupancy_block": block})
    assert np.abs(a - b).max() <= 1e-3 * max(1.0, float(a.max()))
    assert a.mean() > 0
