"""What a DCC or a viewer finds in simulate's output, on a studio-shaped asset.

The asset is composed like a published one: centimetres, Z up, the prop's
geometry brought in by a reference and named ``Render``, a fire setup layer
over it. It holds a surface fuel (fronts, flames), a burning wood volume and
a non-combustible metal volume (Voxel on Fire: ``Burn/*``, particles) and a
small stable-fluids domain (smoke VDBs). One ``usdfire simulate`` run in a
subprocess (its stderr is checked for USD warnings) serves every test.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import usdfire  # noqa: F401

import numpy as np
import pyopenvdb
import pytest
import trimesh
from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol

from usd_helpers import add_vdb_volume
from usdfire.model import Grid, Look
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel
from usdfire.stage.vdb import read_vdb, write_vdb
from usdfire.stage.layers import OutputLayer
from usdfire.stage.read import open_stage, stage_info
from usdfire.stage.validate_usd import usd_validation_problems
from usdfire.stage.write import FRONT_COLOR, UsdSink, look_display_color

REPO = Path(__file__).resolve().parents[2]
N_FRAMES = 4


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _stage_metadata(stage, fps, frames_per_second):
    """cm, Z up, frames 1..N_FRAMES (stage metadata counts only on a stage's root layer)."""
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(fps)
    if frames_per_second is not None:
        stage.SetFramesPerSecond(frames_per_second)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(N_FRAMES)


def build_studio_scene(root: Path, fps: float = 24.0, frames_per_second: float | None = 30.0) -> Path:
    """prop.usda (referenced geometry), asset.usda (cm, Z up), scene.usda (the fire setup)."""
    root.mkdir(parents=True, exist_ok=True)
    # the prop: a 30 cm sphere under /Prop/geo/Render, as a published asset names it
    prop = Usd.Stage.CreateNew(str(root / "prop.usda"))
    UsdGeom.SetStageUpAxis(prop, "Z")
    UsdGeom.SetStageMetersPerUnit(prop, 0.01)
    UsdGeom.Xform.Define(prop, "/Prop")
    UsdGeom.Scope.Define(prop, "/Prop/geo")
    tm = trimesh.creation.icosphere(subdivisions=2, radius=30.0)
    mesh = UsdGeom.Mesh.Define(prop, "/Prop/geo/Render")
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in tm.vertices])
    mesh.CreateFaceVertexCountsAttr([3] * len(tm.faces))
    mesh.CreateFaceVertexIndicesAttr(tm.faces.reshape(-1).tolist())
    prop.SetDefaultPrim(prop.GetPrimAtPath("/Prop"))
    prop.GetRootLayer().Save()
    # volumes: a wood block (burns) and a metal bar (does not), 2 cm voxels
    n, h = 12, 2.0
    block = np.zeros((n, n, n), np.float32)
    block[2:-2, 2:-2, 2:-2] = 1.0
    write_vdb(root / "wood.vdb", {"density": Grid(data=block, voxel_size=h, origin=np.array([60.0, -12.0, 0.0]))})
    bar = np.zeros((n, 4, 4), np.float32)
    bar[1:-1, 1:3, 1:3] = 1.0
    write_vdb(root / "metal.vdb", {"density": Grid(data=bar, voxel_size=h, origin=np.array([60.0, -30.0, 0.0]))})
    # the asset: cm, Z up, the prop referenced in, the two volumes
    asset = Usd.Stage.CreateNew(str(root / "asset.usda"))
    _stage_metadata(asset, fps, frames_per_second)
    world = UsdGeom.Xform.Define(asset, "/World")
    asset.SetDefaultPrim(world.GetPrim())
    ball = UsdGeom.Xform.Define(asset, "/World/Ball")
    ball.GetPrim().GetReferences().AddReference("./prop.usda")
    ball.AddTranslateOp().Set(Gf.Vec3d(0, 0, 30))
    add_vdb_volume(asset, "/World/Wood", "./wood.vdb")
    add_vdb_volume(asset, "/World/Metal", "./metal.vdb")
    asset.GetRootLayer().Save()
    # the fire setup, layered over the asset
    layer = Sdf.Layer.CreateNew(str(root / "scene.usda"))
    layer.subLayerPaths.append("./asset.usda")
    stage = Usd.Stage.Open(layer)
    _stage_metadata(stage, fps, frames_per_second)      # the setup layer repeats the asset's
    stage.SetDefaultPrim(stage.GetPrimAtPath("/World"))
    apply_fuel(stage.GetPrimAtPath("/World/Ball/geo/Render"), burn_duration=2.0)
    apply_fuel(stage.GetPrimAtPath("/World/Wood"), burn_duration=1.0)
    apply_fuel(stage.GetPrimAtPath("/World/Metal"), combustible=False)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Ball/geo/Render", points=[(30, 0, 0)])
    add_ignition(stage, "/World/Fire/IgniteWood", target="/World/Wood", points=[(80, 0, 12)])
    add_simulation(stage, "/World/Fire", spread_speed=0.3, end_time=N_FRAMES, seed=2,
                   flames_density=20, fluid_enabled=True, fluid_resolution=(12, 12, 16))
    layer.Save()
    return root / "scene.usda"


def simulate(scene: Path, out: Path, *extra: str, umask: int | None = None) -> subprocess.CompletedProcess:
    """``usdfire simulate`` in a subprocess (real process: warnings on stderr, umask, exit code)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))

    def pre():
        if umask is not None:
            os.umask(umask)

    return subprocess.run([sys.executable, "-m", "usdfire.cli", "simulate", str(scene), "-o", str(out),
                           "-q", *extra], capture_output=True, text=True, env=env, preexec_fn=pre,
                          timeout=600)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("studio")
    scene = build_studio_scene(root)
    inputs = {p: _sha(p) for p in root.iterdir() if p.is_file()}
    proc = simulate(scene, root / "out" / "fire.usd", umask=0o022)
    assert proc.returncode == 0, proc.stderr
    stage = Usd.Stage.Open(str(root / "out" / "fire.usd"))
    return root, stage, proc, inputs


def _fire(stage, rel):
    return stage.GetPrimAtPath(f"/World/Fire/{rel}")


def test_no_usd_warning_and_inputs_untouched(run):
    root, stage, proc, inputs = run
    assert "Could not load sublayer" not in proc.stderr and "Warning" not in proc.stderr, proc.stderr
    assert {p: _sha(p) for p in inputs} == inputs
    layer = Sdf.Layer.FindOrOpen(str(root / "out" / "fire.usd"))
    assert list(layer.subLayerPaths) == ["../scene.usda"]
    assert usd_validation_problems(stage) == []


def test_display_colors_and_opacity(run):
    _, stage, _, _ = run
    fire_color = look_display_color(Look())
    flames = UsdGeom.BasisCurves(_fire(stage, "Flames"))
    parts = UsdGeom.Points(_fire(stage, "Particles"))
    fronts = UsdGeom.BasisCurves(_fire(stage, "Fronts/World__Ball__geo__Render"))
    for gprim, color in ((flames, fire_color), (parts, fire_color), (fronts, FRONT_COLOR)):
        pv = gprim.GetDisplayColorPrimvar()
        assert pv.HasAuthoredValue() and pv.GetInterpolation() == UsdGeom.Tokens.constant
        assert np.allclose(np.asarray(pv.Get(3))[0], color, atol=1e-6)
        assert gprim.GetDisplayOpacityPrimvar().HasAuthoredValue()
    # flames: the mean of the look's layer colours (orange); fronts: a colour no fire has
    assert fire_color[0] > fire_color[1] > fire_color[2]
    assert np.linalg.norm(np.subtract(FRONT_COLOR, fire_color)) > 0.5


def test_front_widths_in_stage_units_from_the_mesh_scale(run):
    _, stage, _, _ = run
    fronts = UsdGeom.BasisCurves(_fire(stage, "Fronts/World__Ball__geo__Render"))
    assert fronts.GetWidthsInterpolation() == UsdGeom.Tokens.constant
    widths = np.asarray(fronts.GetWidthsAttr().Get(N_FRAMES))
    # 0.4 % of the 60 cm sphere's bounding-box diagonal, in cm: ~0.4 cm, not 0.4 m
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Ball/geo/Render"))
    pts = np.asarray(mesh.GetPointsAttr().Get())
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    assert widths.shape == (1,) and widths[0] == pytest.approx(0.004 * diag, rel=1e-5)
    assert 0.2 < widths[0] < 1.0
    assert len(fronts.GetWidthsAttr().GetTimeSamples()) == 1       # constant: written once


def test_groups_are_scopes_and_fronts_are_guides(run):
    _, stage, _, _ = run
    for group in ("Fronts", "Burn", "FrontPoints"):
        assert _fire(stage, group).GetTypeName() == "Scope", group
    for rel in ("Fronts", "Fronts/World__Ball__geo__Render", "FrontPoints/World__Wood"):
        assert UsdGeom.Imageable(_fire(stage, rel)).ComputePurpose() == UsdGeom.Tokens.guide, rel
    for rel in ("Flames", "Particles", "Smoke", "Burn/World__Wood"):
        assert UsdGeom.Imageable(_fire(stage, rel)).ComputePurpose() == UsdGeom.Tokens.default_, rel


def test_no_degenerate_extents(run):
    _, stage, _, _ = run
    saw_empty = False
    for prim in Usd.PrimRange(stage.GetPrimAtPath("/World/Fire")):
        if not prim.IsA(UsdGeom.Boundable):
            continue
        ext_attr = UsdGeom.Boundable(prim).GetExtentAttr()
        for code in range(1, N_FRAMES + 1):
            ext = np.asarray(ext_attr.Get(code))
            assert ext.shape == (2, 3), prim.GetPath()
            assert not np.all(ext == 0), f"{prim.GetPath()} at {code}: a box at the origin"
            if prim.IsA(UsdGeom.PointBased):
                pts = np.asarray(UsdGeom.PointBased(prim).GetPointsAttr().Get(code))
                if len(pts) == 0:
                    assert np.all(ext[0] > ext[1])                 # USD's empty box
                    saw_empty = True
                else:
                    assert np.all(pts.min(0) >= ext[0] - 1e-3) and np.all(pts.max(0) <= ext[1] + 1e-3)
    assert saw_empty            # the run has frames with nothing in them (flames before they grow)


def test_consumed_input_volume_hidden_by_an_over(run):
    root, stage, _, _ = run
    for name in ("Wood", "Metal"):
        assert UsdGeom.Imageable(stage.GetPrimAtPath(f"/World/{name}")).ComputeVisibility() == "invisible"
        assert UsdGeom.Imageable(_fire(stage, f"Burn/World__{name}")).ComputeVisibility() == "inherited"
    layer = Sdf.Layer.FindOrOpen(str(root / "out" / "fire.usd"))
    assert layer.GetPrimAtPath("/World/Wood").specifier == Sdf.SpecifierOver
    # the asset alone still shows it
    assert UsdGeom.Imageable(Usd.Stage.Open(str(root / "scene.usda")).GetPrimAtPath("/World/Wood")
                             ).ComputeVisibility() == "inherited"


def test_static_grid_written_once_and_changing_ones_per_frame(run):
    root, stage, _, _ = run
    (cache,) = (root / "out").glob("fire_vdb.*")
    metal = UsdVol.OpenVDBAsset(_fire(stage, "Burn/World__Metal/density"))
    assert len(metal.GetFilePathAttr().GetTimeSamples()) == 1
    assert len(list(cache.glob("World_Fire_Burn_World__Metal.*.vdb"))) == 1
    assert len(UsdVol.Volume(_fire(stage, "Burn/World__Metal")).GetExtentAttr().GetTimeSamples()) == 1
    wood = UsdVol.OpenVDBAsset(_fire(stage, "Burn/World__Wood/density"))
    assert len(wood.GetFilePathAttr().GetTimeSamples()) > 2        # it burns: new grids
    # every frame still resolves to a file holding its grid
    for code in range(1, N_FRAMES + 1):
        path = metal.GetFilePathAttr().Get(code).resolvedPath
        assert path and "density" in {g.name for g in pyopenvdb.readAll(path)[0]}
    # no two files of one field hold the same voxels
    digests = set()
    for f in cache.glob("World_Fire_Burn_World__Wood.*.vdb"):
        d = hashlib.sha256(read_vdb(f)["density"].data.tobytes()).hexdigest()
        assert d not in digests
        digests.add(d)


def test_vdb_tags_as_dccs_expect(run):
    _, stage, _, _ = run
    smoke = UsdVol.Volume(_fire(stage, "Smoke"))
    vel_field = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(smoke.GetFieldPath("vel")))
    path = vel_field.GetFilePathAttr().Get(N_FRAMES).resolvedPath
    grids = {g.name: g for g in pyopenvdb.readAll(path)[0]}
    vel = grids["vel"]
    assert vel.vectorType == pyopenvdb.VectorType.CONTRAVARIANT_RELATIVE
    assert vel.gridClass == pyopenvdb.GridClass.UNKNOWN
    assert vel.creator == f"usdfire {usdfire.__version__}" and vel["units"] == "stage units / s"
    assert pyopenvdb.readMetadata(path)["creator"] == f"usdfire {usdfire.__version__}"
    for name in ("density", "temperature"):
        field = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(smoke.GetFieldPath(name)))
        g = pyopenvdb.read(field.GetFilePathAttr().Get(N_FRAMES).resolvedPath, name)
        assert g.gridClass == pyopenvdb.GridClass.FOG_VOLUME and g.background == 0.0
        dims = tuple(int(v) for v in g["usdfire:dims"].split("x"))
        a = np.zeros(dims, np.float32)
        g.copyToArray(a)
        # active voxels only where the value differs from the background
        assert g.activeVoxelCount() == np.count_nonzero(a) < a.size
    assert "K" in pyopenvdb.read(UsdVol.OpenVDBAsset(stage.GetPrimAtPath(smoke.GetFieldPath("temperature")))
                                 .GetFilePathAttr().Get(N_FRAMES).resolvedPath, "temperature")["units"]
    assert vel_field.GetVectorDataRoleHintAttr().Get() == "Vector"


def test_points_carry_ids_and_velocities(run):
    _, stage, _, _ = run
    parts = UsdGeom.Points(_fire(stage, "Particles"))
    ids = {c: np.asarray(parts.GetIdsAttr().Get(c)) for c in range(1, N_FRAMES + 1)}
    assert parts.GetIdsAttr().GetTypeName() == Sdf.ValueTypeNames.Int64Array
    for c in range(1, N_FRAMES + 1):
        pts = np.asarray(parts.GetPointsAttr().Get(c))
        vel = np.asarray(parts.GetVelocitiesAttr().Get(c))
        assert len(ids[c]) == len(pts) == len(vel) and len(np.unique(ids[c])) == len(ids[c])
    a, b = N_FRAMES - 1, N_FRAMES
    common = np.intersect1d(ids[a], ids[b])
    assert len(common) > 0                                 # particles keep their id from frame to frame
    pa = np.asarray(parts.GetPointsAttr().Get(a))[np.searchsorted(ids[a], common)]
    pb = np.asarray(parts.GetPointsAttr().Get(b))[np.searchsorted(ids[b], common)]
    va = np.asarray(parts.GetVelocitiesAttr().Get(a))[np.searchsorted(ids[a], common)]
    step = (pb - pa) * stage.GetTimeCodesPerSecond()      # stage units / s
    cos = np.sum(step * va, 1) / (np.linalg.norm(step, axis=1) * np.linalg.norm(va, axis=1) + 1e-12)
    assert np.median(cos) > 0.8                            # velocities point where the particles go


def test_crate_by_default_text_when_asked_and_frames_per_second_kept(run, fire_stage, tmp_path):
    root, stage, _, _ = run
    assert (root / "out" / "fire.usd").read_bytes()[:8] == b"PXR-USDC"
    assert Sdf.Layer.FindOrOpen(str(root / "out" / "fire.usd")).framesPerSecond == 30
    assert stage.GetTimeCodesPerSecond() == 24 and stage.GetFramesPerSecond() == 30
    # -o x.usda: text; an input without framesPerSecond gets none (never invented)
    info = stage_info(open_stage(fire_stage))
    for name in ("fire.usda", "fire.usdc"):
        out = OutputLayer(tmp_path / name, fire_stage, info)
        UsdSink(out).points("Particles", 1, np.zeros((2, 3)))
        out.commit()
    text = (tmp_path / "fire.usda").read_text()
    assert text.startswith("#usda 1.0") and "framesPerSecond" not in text
    assert (tmp_path / "fire.usdc").read_bytes()[:8] == b"PXR-USDC"


def test_half_floats(tmp_path):
    d = np.random.default_rng(1).random((32, 32, 32)).astype(np.float32)
    full = write_vdb(tmp_path / "full.vdb", {"density": Grid(data=d, voxel_size=1.0, origin=np.zeros(3))})
    half = write_vdb(tmp_path / "half.vdb", {"density": Grid(data=d, voxel_size=1.0, origin=np.zeros(3))}, half=True)
    g = pyopenvdb.read(str(half), "density")
    assert g.saveFloatAsHalf and not pyopenvdb.read(str(full), "density").saveFloatAsHalf
    assert half.stat().st_size < 0.75 * full.stat().st_size
    a = np.zeros_like(d)
    g.copyToArray(a)
    assert np.allclose(a, d, rtol=1e-3, atol=1e-3)


def test_velocity_grids_one_convention_written_and_read(tmp_path):
    """A vel grid as usdfire writes it (stage units/s) read back as a wind field at
    speed 1 m/s gives the same wind, in a centimetre stage too."""
    from usd_helpers import make_grid_mesh, new_stage
    from usdfire.stage.author import add_wind
    from usdfire.stage.read import read

    vel = np.zeros((4, 4, 4, 3), np.float32)
    vel[..., 0] = 150.0                                    # 150 cm/s = 1.5 m/s along +x
    write_vdb(tmp_path / "wind.vdb", {"vel": Grid(data=vel, voxel_size=10.0, origin=np.zeros(3))})
    stage = new_stage(tmp_path / "s.usda", meters_per_unit=0.01)
    mesh = make_grid_mesh(stage, "/World/Plane", size=30.0)
    apply_fuel(mesh.GetPrim())
    add_ignition(stage, "/World/Fire/Ign", target="/World/Plane", points=[(15, 0, 15)])
    add_wind(stage, "/World/Fire/Draft", type="field", file="./wind.vdb", field_name="vel", speed=1.0)
    add_simulation(stage, "/World/Fire")
    stage.GetRootLayer().Save()
    inputs = read(str(tmp_path / "s.usda"))
    from usdfire.fields.wind import user_wind

    w = user_wind(inputs.winds, np.array([[15.0, 15.0, 15.0]]), 0.0)
    assert w == pytest.approx(np.array([[150.0, 0.0, 0.0]]), rel=1e-5)
