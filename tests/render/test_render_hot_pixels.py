"""The white-blue dot of the sphere example: a hot pixel must be white, not wrap.

At frame 70 a merged flame point light sat millimetres from the sphere, so the
surface under it had radiance ~2e4; Mitsuba's float → 8-bit sRGB conversion wraps
such values to 0 in the brightest channel, which showed as a blue/cyan dot.
"""
import numpy as np

from usdfire.render.aov import FrameLayers
from usdfire.render.exr import write_png
from usdfire.render.frame import load_png
from usdfire.render.scene import flame_lights
from usdfire.render.field import FlameSkeletons
from usdfire.model import Look


def test_hot_pixels_are_white(tmp_path):
    rgb = np.array([[[2.2e4, 7.5e3, 900.0], [0.5, 0.5, 0.5], [np.nan, 1.0, 0.0]]], np.float32)
    write_png(FrameLayers(rgb=rgb), str(tmp_path / "hot.png"))
    got = load_png(str(tmp_path / "hot.png"))
    assert got[0, 0].tolist() == [255, 255, 255]
    assert got[0, 2, 0] == 0                     # nan -> 0, not a wrapped value


def test_merged_flame_light_sits_on_a_flame():
    """Flames standing round a unit sphere merge into one light: it sits at one of the
    flames' own light points (outside the sphere), not at their mean (inside it)."""
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    roots = np.stack([np.cos(a), np.zeros(12), np.sin(a)], 1)
    pts = np.concatenate([np.stack([r, r * 1.05 + [0, 0.1, 0], r * 1.1 + [0, 0.2, 0]]) for r in roots])
    fl = FlameSkeletons(pts, np.full(12, 3), widths=np.full(12, 0.05), ids=np.arange(12))
    lights = flame_lights(fl, Look(), max_lights=1)
    assert len(lights) == 1
    assert np.linalg.norm(lights[0]["position"]) > 1.0
