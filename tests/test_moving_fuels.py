"""Fire on moving and transformed assets, through the CLI (scenes: tests/moving_scenes.py).

Every check reads the output the way a renderer does: the composed stage, each
output prim's ``ComputeLocalToWorldTransform`` at the frame. The posed surface
it is compared with comes from pxr alone (``points`` at the frame and the
mesh's local-to-world; for the skinned arm ``UsdSkel.BakeSkinning`` on the
session layer), distances by trimesh.
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from pxr import Gf, Usd, UsdGeom, UsdSkel

import moving_scenes as ms
from usdfire.cli import main

#: fronts and flame roots lie on the posed surface within this fraction of its size: they are
#: barycentric points of the posed triangles, so only float32 storage of the points separates them
ON_SURFACE = 1e-4


def _run(capsys, scene, out):
    rc = main(["simulate", str(scene), "-o", str(out), "-q"])
    text = capsys.readouterr()
    assert rc == 0, text.out + text.err
    stage = Usd.Stage.Open(str(out))
    stage.SetEditTarget(stage.GetSessionLayer())
    UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode()))
    return stage


def _world(prim, points, t):
    M = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t))
    return np.asarray(points, dtype=np.float64) @ M[:3, :3] + M[3, :3]


def _posed(stage, path, t) -> trimesh.Trimesh:
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(t)).reshape(-1, 3)
    return trimesh.Trimesh(_world(mesh.GetPrim(), mesh.GetPointsAttr().Get(t), t), idx, process=False)


def _curves(stage, t, group):
    """{path: (world points (P, 3), counts, prim)} of the output curves under ``group``."""
    out = {}
    for prim in stage.Traverse():
        if prim.GetTypeName() == "BasisCurves" and f"/{group}" in str(prim.GetPath()):
            c = UsdGeom.BasisCurves(prim)
            pts = c.GetPointsAttr().Get(t)
            if pts is not None and len(pts):
                out[str(prim.GetPath())] = (_world(prim, pts, t),
                                            np.asarray(c.GetCurveVertexCountsAttr().Get(t)), prim)
    return out


def _roots(flames, t):
    """World positions of the attached flames' roots (first point of each curve)."""
    pts, counts, prim = flames
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    detached = np.asarray(prim.GetAttribute("primvars:fire:detached").Get(t), dtype=bool)
    return pts[starts][~detached]


def test_info_names_how_each_fuel_moves(tmp_path, capsys):
    cases = {ms.torch: "transformed", ms.arm: "skinned", ms.growing: "deforming", ms.nested: "static"}
    for make, kind in cases.items():
        scene = make(tmp_path / f"{make.__name__}.usda")
        assert main(["info", str(scene)]) == 0
        line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("surface fuel"))
        assert f", {kind}, " in line, line


@pytest.mark.parametrize("make,fuel", [(ms.torch, "/World/Carrier/Torch"), (ms.arm, "/World/Arm/Mesh"),
                                       (ms.growing, "/World/Blob")])
def test_fronts_and_flame_roots_lie_on_the_posed_surface(tmp_path, capsys, make, fuel):
    kw = dict(frames=10) if make is not ms.arm else dict(frames=8, edge=0.15)
    stage = _run(capsys, make(tmp_path / "scene.usda", **kw), tmp_path / "out" / "fire.usda")
    fronts_seen = roots_seen = 0
    for t in np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 1):
        surf = _posed(stage, fuel, t)
        size = float(np.linalg.norm(surf.extents))
        for pts, _, _ in _curves(stage, t, "Fronts").values():
            d = trimesh.proximity.closest_point(surf, pts)[1]
            assert d.max() <= ON_SURFACE * size, (t, d.max() / size)
            fronts_seen += len(pts)
        flames = _curves(stage, t, "Flames")
        for f in flames.values():
            roots = _roots(f, t)
            if len(roots):
                d = trimesh.proximity.closest_point(surf, roots)[1]
                assert d.max() <= ON_SURFACE * size, (t, d.max() / size)
                roots_seen += len(roots)
    assert fronts_seen > 0 and roots_seen > 0


def test_torch_trails_its_flames(tmp_path, capsys):
    """Carried along +arc at ~1.6 m/s through still air, the flames lean back: the mean tip
    lies behind the mean root along the direction of travel (a static torch's flames rise
    straight up, tip - root along the travel direction ~ 0)."""
    stage = _run(capsys, ms.torch(tmp_path / "torch.usda", frames=12), tmp_path / "out" / "fire.usda")
    t = stage.GetEndTimeCode()
    carrier = stage.GetPrimAtPath("/World/Carrier/Torch")
    tip0 = _world(carrier, [(0.0, 0.25, 0.0)], t - 1)[0]
    tip1 = _world(carrier, [(0.0, 0.25, 0.0)], t)[0]
    travel = (tip1 - tip0) / np.linalg.norm(tip1 - tip0)
    pts, counts, prim = next(iter(_curves(stage, t, "Flames").values()))
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    lean = (pts[starts + counts - 1] - pts[starts]) @ travel
    assert np.mean(lean) < -0.2 * np.mean(np.linalg.norm(pts[starts + counts - 1] - pts[starts], axis=1))


@pytest.mark.parametrize("animated", [False, True])
def test_outputs_land_on_the_fuel_under_transformed_ancestors(tmp_path, capsys, animated):
    """A metre asset under a x100 ancestor in a cm stage (animated: also moving and turning).

    At every frame the fronts and the attached flames lie inside the fuel's world box
    dilated by 1.2 x peak flame length (the longest a flame grows), and detached flames
    inside the box swept over the last lifetime dilated by that plus the buoyant rise
    over a lifetime. Written without cancelling the ancestor they land 100x off."""
    stage = _run(capsys, ms.nested(tmp_path / "shot.usda", animated=animated), tmp_path / "o" / "fire.usda")
    sim = stage.GetPrimAtPath("/World/Asset/Fire")
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    peak = float(sim.GetAttribute("fire:flames:peakLength").Get()) / mpu
    life = float(sim.GetAttribute("fire:flames:lifetime").Get())
    rise = np.sqrt(9.81 / mpu * peak) * life
    fps = stage.GetTimeCodesPerSecond()
    seen = 0
    for t in np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 1):
        box = _posed(stage, "/World/Asset/Geom/Ball", t).bounds
        window = [_posed(stage, "/World/Asset/Geom/Ball", u).bounds
                  for u in np.arange(max(stage.GetStartTimeCode(), t - life * fps), t + 1)]
        swept = np.array([np.min([w[0] for w in window], 0), np.max([w[1] for w in window], 0)])
        for group in ("Fronts", "Flames"):
            for pts, counts, prim in _curves(stage, t, group).values():
                seen += len(pts)
                if group == "Fronts":
                    inside, lo, hi = pts, box[0] - 1.2 * peak, box[1] + 1.2 * peak
                    assert np.all((inside >= lo) & (inside <= hi)), (t, group)
                    continue
                det = np.asarray(prim.GetAttribute("primvars:fire:detached").Get(t), dtype=bool)
                per = np.repeat(det, counts)
                lo, hi = box[0] - 1.2 * peak, box[1] + 1.2 * peak
                assert np.all((pts[~per] >= lo) & (pts[~per] <= hi)), (t, "attached flames")
                lo, hi = swept[0] - 1.2 * peak - rise, swept[1] + 1.2 * peak + rise
                assert np.all((pts[per] >= lo) & (pts[per] <= hi)), (t, "detached flames")
    assert seen > 0


def test_changing_topology_is_refused_naming_prim_and_frame(tmp_path, capsys):
    scene = ms.changing_topology(tmp_path / "sheet.usda", change_at=5)
    out = tmp_path / "out" / "fire.usda"
    for argv in (["check", str(scene)], ["simulate", str(scene), "-o", str(out), "-q"]):
        rc = main(argv)
        text = capsys.readouterr()
        msg = text.out + text.err
        assert rc == 1 and "Traceback" not in msg, msg
        assert any("/World/Sheet.faceVertexIndices" in ln and "frame 5" in ln
                   for ln in msg.splitlines()), msg
    assert not out.exists()


def test_renumbered_shot_is_identical(tmp_path, capsys):
    """Frames 1.. and 1001..: the same fronts and flames, sample for sample (exact: the solver
    clock starts at the first frame, and USD interpolates both animations with the same weights)."""
    a = _run(capsys, ms.torch(tmp_path / "a.usda", start=1, frames=8), tmp_path / "oa" / "fire.usda")
    b = _run(capsys, ms.torch(tmp_path / "b.usda", start=1001, frames=8), tmp_path / "ob" / "fire.usda")
    for t in range(1, 9):
        ca, cb = _curves(a, t, "Fire"), _curves(b, t + 1000, "Fire")
        assert ca.keys() == cb.keys()
        for k in ca:
            assert np.array_equal(ca[k][1], cb[k][1]) and np.array_equal(ca[k][0], cb[k][0]), (t, k)
