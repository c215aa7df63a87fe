"""Layout scale: native instances and PointInstancers render as Mitsuba instances
(one shapegroup per prototype, one instance per copy), the same picture as the
expanded scene, within a memory budget; a fuel inside an instance is drawn as
its de-instanced copy; ``render`` has a memory preflight."""
from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux, Vt

import demo_stages as ds
import layout_stage as ls
from usdfire.render_stage import render_frame
from usdfire.stage.query import open_stage
from usdfire.stage.render_read import read_frame

HERE = Path(__file__).parent


def _render(st, res=(64, 36), spp=4):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return render_frame(st, 1.0, resolution=res, spp=spp, seed=1)


def _rel_rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def test_native_instances_are_one_group_and_the_fuel_its_own_copy(tmp_path):
    st = open_stage(str(ls.write_layout(tmp_path, n=12, subdiv=1, burning=5)))
    fr = read_frame(st, 1.0)
    assert len(fr.instances) == 1
    g = fr.instances[0]
    assert len(g.transforms) == 11 and "/World/Props/Prop_0005" not in g.instances
    burning = dict(fr.prims)["/World/Props/Prop_0005/Geom"]
    assert burning.ignition is not None                     # the de-instanced copy carries the fire


def test_instances_render_the_expanded_picture(tmp_path):
    """Instanced and expanded (every copy a plain prim) give the same image: tolerance
    1 % relative RMSE (same samples; only BVH traversal order differs, float32 rounding)."""
    a = _render(open_stage(str(ls.write_layout(tmp_path / "i", n=12, subdiv=1))))
    b = _render(open_stage(str(ls.write_layout(tmp_path / "e", n=12, subdiv=1, instanceable=False))))
    assert a.mean() > 0.01
    assert _rel_rmse(a, b) < 0.01


def _instancer_stage(explicit: bool):
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdGeom.Xform.Define(st, "/World")
    box = [[-0.2, 0, -0.2], [0.2, 0, -0.2], [0.2, 0, 0.2], [-0.2, 0, 0.2],
           [-0.2, 0.5, -0.2], [0.2, 0.5, -0.2], [0.2, 0.5, 0.2], [-0.2, 0.5, 0.2]]
    faces = [[0, 1, 2, 3], [4, 7, 6, 5], [0, 4, 5, 1], [1, 5, 6, 2], [2, 6, 7, 3], [3, 7, 4, 0]]
    pos = np.array([[-1.0, 0, 0], [0, 0, -0.5], [1.0, 0, 0.3], [0.4, 0.2, 1.0]])
    orient = [Gf.Quath(1, 0, 0, 0), Gf.Quath(0.92388, 0, 0.38268, 0), Gf.Quath(0.7071, 0, 0.7071, 0),
              Gf.Quath(0.92388, 0.38268, 0, 0)]
    scales = np.array([[1, 1, 1], [1.5, 1, 1], [1, 2, 1], [0.7, 0.7, 0.7]], float)
    pi = UsdGeom.PointInstancer.Define(st, "/World/Scatter")
    UsdGeom.Xformable(pi).AddTranslateOp().Set(Gf.Vec3d(0.1, 0, -0.2))
    proto = ds.add_mesh(st, "/World/Scatter/Prototypes/Box", box, faces, color=(0.7, 0.5, 0.3))
    UsdGeom.Xformable(proto).AddTranslateOp().Set(Gf.Vec3d(0, 0.05, 0))    # prototype root transform
    pi.CreatePrototypesRel().SetTargets([proto.GetPath()])
    pi.CreateProtoIndicesAttr(Vt.IntArray([0] * len(pos)))
    pi.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(pos.astype(np.float32)))
    pi.CreateOrientationsAttr(orient)
    pi.CreateScalesAttr(Vt.Vec3fArray.FromNumpy(scales.astype(np.float32)))
    if explicit:
        xf = pi.ComputeInstanceTransformsAtTime(Usd.TimeCode(1.0), Usd.TimeCode(1.0))
        W = UsdGeom.Xformable(pi).ComputeLocalToWorldTransform(Usd.TimeCode(1.0))
        st.RemovePrim("/World/Scatter")
        for i, m in enumerate(xf):
            c = ds.add_mesh(st, f"/World/Copy{i}", box, faces, color=(0.7, 0.5, 0.3))
            UsdGeom.Xformable(c).AddTransformOp().Set(Gf.Matrix4d(m) * W)
    ds.add_mesh(st, "/World/Ground", [[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 3, 2, 1]])
    lt = UsdLux.DistantLight.Define(st, "/World/Sun")
    lt.CreateNormalizeAttr(True)
    lt.AddRotateXYZOp().Set(Gf.Vec3f(-60, 25, 0))
    UsdLux.DomeLight.Define(st, "/World/Sky").CreateIntensityAttr(0.1)
    ds.add_camera(st, eye=(0.5, 2.5, 4.0), target=(0, 0.2, 0), focal=30.0)
    return st


def test_point_instancer_matches_explicit_copies():
    """PointInstancer copies (positions, orientations, scales, the prototype root's own
    transform, the instancer's transform) land where explicit copies with
    ComputeInstanceTransformsAtTime's matrices do; the prototype is not drawn at its
    own place. Tolerance 1 % relative RMSE (as above)."""
    a = _render(_instancer_stage(False))
    b = _render(_instancer_stage(True))
    assert _rel_rmse(a, b) < 0.01


LAYOUT_SCRIPT = r"""
import json, resource, sys, warnings
sys.path.insert(0, {here!r})
warnings.simplefilter("ignore")
from usdfire.stage.query import open_stage
from usdfire.render_stage import render_frame
st = open_stage({path!r})
img = render_frame(st, 1.0, resolution=({w}, {h}), spp={spp})
print(json.dumps({{"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "mean": float(img.mean())}}))
"""


def layout_peak(path: Path, w: int, h: int, spp: int) -> dict:
    """Render ``path`` in a fresh process; its peak RSS (MB) and the image mean."""
    code = LAYOUT_SCRIPT.format(here=str(HERE), path=str(path), w=w, h=h, spp=spp)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.heavy
def test_layout_renders_within_a_memory_budget(tmp_path):
    """300 copies of a 20 k-triangle subdivided prop (1280-triangle cage, 2 levels), one
    burning: the render process peaks under 1.5 GB (measured ~0.55 GB; expanded,
    the same layout is 6 M triangles and passed 12 GB). Heavy: ~1 min, mostly a fresh
    process compiling the integrator; the default suite checks the structure
    (one group per prototype) and the picture against the expanded scene."""
    r = layout_peak(ls.write_layout(tmp_path, n=300, subdiv=3), 96, 54, 1)
    assert r["mean"] > 0.01
    assert r["peak_mb"] < 1536, r


@pytest.mark.heavy
def test_layout_target_500_instances_320x180_under_4gb(tmp_path):
    r = layout_peak(ls.write_layout(tmp_path, n=500, subdiv=3), 320, 180, 4)
    assert r["peak_mb"] < 4096, r


def test_render_preflight_refuses_over_memory(tmp_path, monkeypatch, capsys):
    from usdfire import cli
    from usdfire.stage import render_counts

    path = ls.write_layout(tmp_path, n=20, subdiv=1)
    monkeypatch.setattr(render_counts, "available_memory", lambda: 10 * 2 ** 20)
    out = tmp_path / "f.####.png"
    assert cli.main(["render", str(path), "-o", str(out), "--frames", "1:1", "--spp", "1",
                     "--resolution", "32x18"]) == 1
    err = capsys.readouterr().err
    assert "exceeds the 10 MiB" in err and "geometry ~" in err and "--force" in err
    assert not (tmp_path / "f.0001.png").exists()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert cli.main(["render", str(path), "-o", str(out), "--frames", "1:1", "--spp", "1",
                         "--resolution", "32x18", "--force"]) == 0
    assert (tmp_path / "f.0001.png").exists()


def test_render_estimate_counts_unique_geometry(tmp_path):
    from usdfire.render_preflight import BYTES_PER_TRIANGLE
    from usdfire.stage.render_counts import render_estimate

    st = open_stage(str(ls.write_layout(tmp_path, n=50, subdiv=2)))
    est = render_estimate(st, [1.0], (320, 180), 4)
    geo = next(p for p in est.parts if p.name == "geometry")
    # one prototype (320-triangle cage → 5120) + the de-instanced copy (5120) + the ground (2 triangles)
    assert geo.memory_bytes < (2 * 5120 + 2) * BYTES_PER_TRIANGLE + 50 * 4096 + 1
    assert "49 instance copies" in geo.detail
    assert any(p.name == "flame field" for p in est.parts)
    assert "render preflight" in est.lines()[0]


def test_info_prints_the_render_preflight(fire_stage, capsys):
    from usdfire import cli

    assert cli.main(["info", str(fire_stage)]) == 0
    out = capsys.readouterr().out
    assert "render preflight (640x360, 16 spp)" in out and "geometry:" in out and "film:" in out
