"""Fire on coarse meshes through the CLI: the burnt region inside faces no vertex reached.

Scenes from :mod:`coarse_scenes` (plain pxr): a 2 m floor of two triangles
ignited at its centre and a van-like box of six quads. Run with
``usdfire simulate`` and read back from the written layer.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd

sys.path.insert(0, str(Path(__file__).parent))
from coarse_scenes import DENSITY, SPEED, quad_scene, van_scene  # noqa: E402

from usdfire import cli  # noqa: E402


def _simulate(tmp, make):
    scene = make(tmp / "scene.usda")
    out = tmp / "fire.usda"
    assert cli.main(["simulate", str(scene), "-o", str(out)]) == 0
    return Usd.Stage.Open(str(out))


@pytest.fixture(scope="module")
def quad(tmp_path_factory):
    return _simulate(tmp_path_factory.mktemp("quad"), quad_scene)


def _front(stage, tc):
    prim = next(p for p in stage.Traverse() if "/Fronts/" in str(p.GetPath()))
    pts = prim.GetAttribute("points").Get(tc)
    return np.zeros((0, 3)) if pts is None else np.array(pts, dtype=np.float64)


def _flame_roots(stage, tc):
    fl = stage.GetPrimAtPath("/World/Fire/Flames")
    pts = np.array(fl.GetAttribute("points").Get(tc) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.array(fl.GetAttribute("curveVertexCounts").Get(tc) or [], dtype=np.int64)
    return pts[np.r_[0, np.cumsum(counts)[:-1]]] if counts.size else np.zeros((0, 3))


def test_quad_front_curves_from_frame_2(quad):
    """The ignition is at frame 1; frame 2 already holds a closed front around the
    seed, though no vertex is within 1.4 m."""
    pts = _front(quad, 2)
    assert len(pts) >= 3
    r = np.linalg.norm(pts[:, [0, 2]], axis=1)
    # one frame at SPEED m/s: the radius is SPEED/24 (±50 %: the seed circle's own time)
    assert 0.5 * SPEED / 24 < r.mean() < 1.5 * SPEED / 24


def test_quad_flames_match_burnt_area_at_1s(quad):
    """At 1 s (frame 25) the live flames number density × burnt area within 30 %
    (Poisson noise ~7 % at ~200 flames, plus the lag of a growing area over a
    0.1 s lifetime), and every root lies inside the front."""
    front = _front(quad, 25)
    r_front = np.linalg.norm(front[:, [0, 2]], axis=1)
    area = np.pi * r_front.mean() ** 2
    roots = _flame_roots(quad, 25)
    expected = DENSITY * area
    assert abs(len(roots) - expected) <= 0.3 * expected, (len(roots), expected)
    r_roots = np.linalg.norm(roots[:, [0, 2]], axis=1)
    # inside the front, up to the lattice's interpolation (a few mm at this size)
    assert r_roots.max() <= r_front.max() + 0.01


def test_quad_lattice_written_and_per_vertex_kept(quad):
    mesh = quad.GetPrimAtPath("/World/Floor")
    level = mesh.GetAttribute("fire:ignitionTimeLattice:level").Get()
    vals = mesh.GetAttribute("primvars:fire:ignitionTimeLattice").Get()
    assert level > 1 and len(vals) == 2 * (level + 1) * (level + 2) // 2
    ig = np.array(mesh.GetAttribute("primvars:fire:ignitionTime").Get())
    assert ig.shape == (4,) and np.all(np.isinf(ig))    # no vertex reached in 1.5 s


def _char_disc(stage, png=None):
    """(edge radius (48,) of the charred region around the centre per 7.5° sector,
    front radius) of a 200-pixel top view at 1.5 s (frame 37, flames left out so the
    floor is seen); the picture is written to ``png`` when given."""
    import mitsuba as mi

    import usdfire.render.integrator  # noqa: F401  (registers layered_flames)
    from usdfire.render.scene import scene_from_frame
    from usdfire.stage.render_read import read_frame

    res = 200
    frame = read_frame(stage, 37.0, None, with_flames=False)
    frame.flames = None
    fs = scene_from_frame(frame, (res, res))
    integ = mi.load_dict({"type": "layered_flames"})
    integ.set_frame(None, fs.look, (), None)
    img = np.array(mi.render(mi.load_dict(fs.scene_dict), integrator=integ, spp=8))[..., :3]
    if png is not None:
        mi.util.write_bitmap(str(png), img)
    from scipy import ndimage

    # 8 spp of dome light leave dark speckles on the floor: a 5-pixel median, then the
    # connected dark region holding the centre
    g = ndimage.median_filter(img[..., 1], size=5)
    floor = np.median(g[g > 0.05])
    lab, _ = ndimage.label(g < 0.25 * floor)       # char and embers: almost no green
    charred = lab == lab[res // 2, res // 2]
    assert lab[res // 2, res // 2] > 0
    # pixel -> floor coordinates (camera 3.2 m above the centre, fov from 36 mm / 35 mm)
    half = 3.2 * 18.0 / 35.0
    c = (np.arange(res) + 0.5) / res * 2 * half - half
    X, Z = np.meshgrid(c, c)
    ang = np.arctan2(Z, X)
    rad = np.hypot(X, Z)
    bins = np.linspace(-np.pi, np.pi, 49)
    edge = []
    for a0, a1 in zip(bins[:-1], bins[1:]):
        m = charred & (ang >= a0) & (ang < a1)
        edge.append(rad[m].max())
    return np.array(edge), np.linalg.norm(_front(stage, 37)[:, [0, 2]], axis=1).mean()


def test_quad_top_view_char_disc_is_the_front(quad):
    """Rendered from above at 1.5 s, the charred disc's radius matches the front's
    within 10 % and its edge is round (radius std / mean ≤ 5 %)."""
    edge, r_front = _char_disc(quad)
    assert abs(edge.mean() - r_front) <= 0.1 * r_front, (edge.mean(), r_front)
    assert edge.std() / edge.mean() <= 0.05, edge.std() / edge.mean()


def test_subdivided_quad_char_disc_is_the_front(tmp_path):
    """The same quad with subdivisionScheme left unauthored (USD's fallback
    catmullClark): the renderer draws its Loop refinement, and the char read on the
    cage's lattice is still the front's disc, within the same 10 % and 5 % (the flat
    cage refines to the same plane, so the picture's geometry is the quad's)."""
    stage = _simulate(tmp_path, lambda p: quad_scene(p, scheme=None))
    floor = stage.GetPrimAtPath("/World/Floor")
    assert not floor.GetAttribute("subdivisionScheme").HasAuthoredValue()
    edge, r_front = _char_disc(stage, tmp_path / "subdivided_quad.png")
    assert abs(edge.mean() - r_front) <= 0.1 * r_front, (edge.mean(), r_front)
    assert edge.std() / edge.mean() <= 0.05, edge.std() / edge.mean()


def test_van_box_burns_from_the_first_second(tmp_path):
    """A box of six large quads ignited on its roof has a front from frame 2 and
    flames by 1 s, and its lattice holds burnt area though no vertex is reached."""
    stage = _simulate(tmp_path, van_scene)
    assert len(_front(stage, 2)) >= 3
    assert len(_flame_roots(stage, 25)) > 20
    mesh = stage.GetPrimAtPath("/World/Van")
    vals = np.array(mesh.GetAttribute("primvars:fire:ignitionTimeLattice").Get())
    assert np.sum(vals <= 25) > 10
