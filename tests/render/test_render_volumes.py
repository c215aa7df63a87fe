"""EmissiveVolume compositing: a homogeneous emitting/absorbing box matches the
closed-form emission-absorption solution L = e/σ (1 − e^{−σ ℓ}) + e^{−σ ℓ} L_bg."""
import numpy as np
import pytest
from pxr import Usd, UsdGeom

import demo_stages as ds
from usdfire.render_stage import render_frame
from usdfire.render.volumes import EmissiveVolume


def test_homogeneous_emissive_box_matches_closed_form():
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
    ds.add_camera(st, eye=(0, 0, 20.0), target=(0, 0, 0), focal=1000.0)  # ~2° fov: near-parallel rays
    n = 8
    sigma, e = 2.0, np.array([0.5, 0.3, 0.1])
    vol = EmissiveVolume("Box", [-1, -1, -0.5], [1, 1, 0.5], np.full((n, n, n), sigma, np.float32),
                         np.full(3, 0.0, np.float32), np.tile(e.astype(np.float32), (n, n, n, 1)))
    img = render_frame(st, 0.0, (16, 16), spp=4, volumes=[vol])
    centre = img[6:10, 6:10].reshape(-1, 3).mean(0)
    expect = e / sigma * (1 - np.exp(-sigma * 1.0))
    # rays are within 1° of the axis (path length +0.02 %); the jittered
    # midpoint march of a constant medium is exact; float32: 1e-3
    np.testing.assert_allclose(centre, expect, rtol=1e-3)
