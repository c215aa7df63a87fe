"""Volume fuels on animated transforms, through the CLI (scene: ``moving_scenes.voxel_box``).

The voxel fire burns in the fuel's start pose and carries its outputs to the
world by the fuel's pose at each frame. Checks read the output as a renderer
does: each output prim's ``ComputeLocalToWorldTransform`` at the frame, the
``Burn`` grid from the ``.vdb`` its field names then; the posed box comes
from pxr alone (the crate's local-to-world at the frame).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from pxr import Sdf, Usd, UsdGeom, UsdVol, Vt

import bad_scenes
import moving_scenes as ms
from usdfire.cli import main
from usdfire.stage.vdb import read_vdb

CRATE = "/World/Cart/Crate"
VOXEL = 0.04
#: burnt voxels and front points lie within this of the posed box (stage units): the
#: voxelisation ramp (1 voxel), a turning crate's trilinear resampling of the grid onto
#: world axes (1 voxel) and the half-voxel offset of voxel centres; the cart moves 0.6,
#: so a grid left at its start pose is off by far more
DILATE = 3 * VOXEL


def _l2w(prim, t) -> np.ndarray:
    """Column-vector 4x4 local-to-world of ``prim`` at ``t`` (pxr's row-vector matrix, transposed)."""
    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t)).T


def _apply(m, pts):
    return np.asarray(pts, np.float64) @ m[:3, :3].T + m[:3, 3]


def _in_crate(stage, t, world) -> np.ndarray:
    """(N,) distance outside the crate's posed box, in the crate's own frame (0 inside)."""
    crate = stage.GetPrimAtPath(CRATE)
    local = _apply(np.linalg.inv(_l2w(crate, t)), world)
    pts = np.asarray(UsdGeom.Mesh(crate).GetPointsAttr().Get(t), np.float64)
    lo, hi = pts.min(0), pts.max(0)
    return np.linalg.norm(np.maximum(lo - local, 0) + np.maximum(local - hi, 0), axis=1)


def _burnt_voxels(stage, t) -> np.ndarray:
    """World centres of the Burn grid's voxels holding > 5 % of its peak density at ``t``."""
    prim = next(p for p in stage.Traverse() if p.IsA(UsdVol.Volume) and "/Burn/" in str(p.GetPath()))
    field = stage.GetPrimAtPath(UsdVol.Volume(prim).GetFieldPath("density"))
    g = read_vdb(UsdVol.OpenVDBAsset(field).GetFilePathAttr().Get(t).resolvedPath)["density"]
    idx = np.argwhere(g.data > 0.05 * g.data.max())
    return _apply(_l2w(prim, t), g.origin + idx * g.voxel_size)


def test_info_names_a_moving_volume_fuel_transformed(tmp_path, capsys):
    assert main(["info", str(ms.voxel_box(tmp_path / "box.usda"))]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("volume fuel"))
    assert line.startswith(f"volume fuel {CRATE}:") and line.endswith(", transformed"), line


@pytest.mark.parametrize("turn", [False, True])
def test_voxel_fuel_burns_where_its_transform_carries_it(tmp_path, capsys, turn):
    scene = ms.voxel_box(tmp_path / "box.usda", turn=turn)
    out = tmp_path / "out" / "fire.usda"
    rc = main(["simulate", str(scene), "-o", str(out), "-q"])
    text = capsys.readouterr()
    assert rc == 0, text.out + text.err
    stage = Usd.Stage.Open(str(out))
    fronts = stage.GetPrimAtPath("/World/Fire/FrontPoints").GetChildren()[0]
    seen = 0
    for t in np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 1):
        burnt = _burnt_voxels(stage, t)
        assert len(burnt) and _in_crate(stage, t, burnt).max() <= DILATE, (t, "Burn")
        pts = UsdGeom.Points(fronts).GetPointsAttr().Get(t)
        if pts is not None and len(pts):
            world = _apply(_l2w(fronts, t), pts)
            assert _in_crate(stage, t, world).max() <= DILATE, (t, "FrontPoints")
            seen += len(world)
    assert seen > 0


def test_deforming_volume_fuels_are_refused_naming_the_prim(tmp_path, capsys):
    """A voxelised crate whose points are time-sampled, and a VDB fuel whose density is a
    file sequence: check and simulate both refuse, naming the prim, and write nothing."""
    seq = bad_scenes.volume_scene(tmp_path / "seq")
    stage = Usd.Stage.Open(str(seq))
    field = UsdVol.Volume(stage.GetPrimAtPath("/World/Log")).GetFieldPath("density")
    attr = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(field)).GetFilePathAttr()
    attr.Set(attr.Get(), 1.0)
    attr.Set(attr.Get(1.0), 3.0)
    stage.GetRootLayer().Save()
    cases = {ms.voxel_box(tmp_path / "deform.usda", deform=True): (f"{CRATE}.fire:fuel:voxelSize",
                                                                   "a deforming mesh cannot be burnt"),
             seq: (f"{field}.filePath", "is time-sampled")}
    for scene, (where, what) in cases.items():
        out = tmp_path / "out" / f"{scene.stem}.usda"
        for argv in (["check", str(scene)], ["simulate", str(scene), "-o", str(out), "-q"]):
            rc = main(argv)
            text = capsys.readouterr()
            msg = text.out + text.err
            assert rc == 1 and "Traceback" not in msg, msg
            assert any(where in ln and what in ln for ln in msg.splitlines()), msg
        assert not out.exists()


def test_volume_fuels_moving_differently_are_refused(tmp_path, capsys):
    """The voxel fire burns every volume fuel on one grid: a static voxelised pallet next
    to the moving crate is refused, naming the one that moves differently."""
    scene = ms.voxel_box(tmp_path / "two.usda")
    stage = Usd.Stage.Open(str(scene))
    tm = trimesh.creation.box(extents=(0.3, 0.1, 0.3))
    pallet = UsdGeom.Mesh.Define(stage, "/World/Pallet")
    pallet.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(tm.vertices, np.float32)))
    pallet.CreateFaceVertexCountsAttr([3] * len(tm.faces))
    pallet.CreateFaceVertexIndicesAttr(Vt.IntArray(tm.faces.reshape(-1).tolist()))
    ms._fuel(pallet.GetPrim())
    pallet.GetPrim().GetAttribute("fire:fuel:voxelSize").Set(VOXEL)
    stage.GetPrimAtPath("/World/Fire").GetRelationship("fire:fuels").AddTarget(Sdf.Path("/World/Pallet"))
    stage.GetRootLayer().Save()
    rc = main(["check", str(scene)])
    msg = "".join(capsys.readouterr())
    assert rc == 1 and any("/World/Pallet.xformOpOrder" in ln and "moves differently from the volume "
                           f"fuel {CRATE}" in ln for ln in msg.splitlines()), msg
