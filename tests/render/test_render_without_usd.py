"""The renderer works from plain records alone: with ``pxr`` made unimportable,
a frame built by hand (:mod:`usdfire.render_model`) renders with its fire, lit
floor and char where they should be, and a particle record becomes an emissive volume. The same records read
from a stage (:mod:`usdfire.stage.render_read`) give the same scene."""
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent(r"""
    import sys
    sys.modules["pxr"] = None            # any "import pxr" now raises ImportError
    import numpy as np
    from usdfire.render.frame import render_frame
    from usdfire.render.scene import scene_from_frame
    from usdfire.render.volume_records import volumes_from
    from usdfire.model import Look
    from usdfire.render_model import (CameraData, FlameSkeletons, LightData, MeshData, ParticleData,
                                      RenderFrame, SurfaceColor, VolumeFrame)

    # a 2 x 2 grey floor at y = 0 (Y up), a dome light, a camera at z = 3 looking down -Z
    floor = MeshData("/Floor", np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1.0]]),
                     np.array([[0, 2, 1], [0, 3, 2]]), np.eye(4),
                     SurfaceColor(fallback=np.full((4, 3), 0.5)), ignition=np.array([0, 0, np.inf, np.inf]),
                     burn_duration=1.0, scheme="none")
    cam = np.eye(4); cam[:3, 3] = [0.0, 0.5, 3.0]
    # five vertical flames 0.5 tall standing on the floor's middle
    xs = np.linspace(-0.3, 0.3, 5)
    pts = np.concatenate([np.stack([np.full(6, x), np.linspace(0, 0.5, 6), np.zeros(6)], 1) for x in xs])
    frame = RenderFrame(time=48.0, fps=24.0, up_axis="Y",
                        prims=[("/World", None), ("/Floor", floor),
                               ("/Dome", LightData("/Dome", "dome", np.eye(4), np.full(3, 0.05)))],
                        flames=FlameSkeletons(pts, np.full(5, 6), widths=np.full(5, 0.12),
                                           ids=np.arange(5)),
                        look=Look(), camera=CameraData("/Cam", 40.0, 0.01, 100.0, cam))
    fs = scene_from_frame(frame, (48, 36))
    assert fs.camera_path == "/Cam" and len(fs.flames) == 5
    assert fs.prim_keys == {"/World": "s0000", "/Floor": "s0000", "/Dome": "s0001"}, fs.prim_keys
    assert any(k.startswith("flame_light_") for k in fs.scene_dict)
    img = render_frame(frame, 48.0, (48, 36), spp=8)
    vols = volumes_from(VolumeFrame("Y", voxel=[ParticleData(
        "/Fire/Particles", np.array([[0.0, 1.2, 0.0], [0.05, 1.25, 0.0]]), np.full(2, 0.1),
        np.full(2, 1500.0), 1.0)]))
    assert "pxr" not in [m.split(".")[0] for m in sys.modules if sys.modules[m] is not None]
    np.save(sys.argv[1], img)
    print(len(vols), vols[0].name)
""")


def test_a_hand_built_frame_renders_without_usd(tmp_path):
    out = tmp_path / "img.npy"
    run = subprocess.run([sys.executable, "-c", SCRIPT, str(out)], cwd=ROOT, capture_output=True,
                         text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.split()[-2:] == ["1", "/Fire/Particles"]
    img = np.load(out)
    assert img.shape == (36, 48, 3) and np.all(np.isfinite(img))
    lum = img.mean(axis=2)
    # the flames stand in the middle above the floor line and are warm (red > 1.5 blue)
    fire = img[20:27, 18:30]
    sky = lum[:12].mean()
    assert fire[..., 0].mean() > 1.5 * fire[..., 2].mean() and lum[20:27, 18:30].mean() > sky + 0.3
    # the front half of the floor (not charred) is lit by the flames beside them: brighter
    # than the dome alone makes it (albedo 0.5 × radiance 0.05 = 0.025; the flames, 5 bodies
    # of ~0.4 nits and 0.06 units² each about 1 unit away, add ~0.015); the charred back
    # half just behind the flames' feet is darker than the lit front
    assert lum[30:, 18:30].mean() > 0.025 + 0.008
    assert lum[27:29, 4:12].mean() < lum[31:, 18:30].mean()


def test_stage_reader_and_plain_records_give_the_same_scene():
    import demo_stages as ds
    from usdfire.render.scene import scene_from_frame
    from usdfire.render_stage import build_scene
    from usdfire.stage.render_read import read_frame

    st = ds.burning_sphere_stage(n_flames=7)
    a = build_scene(st, 1.0, (32, 24))
    frame = read_frame(st, 1.0)
    b = scene_from_frame(frame, (32, 24))
    assert a.prim_keys == b.prim_keys and a.camera_path == b.camera_path == frame.camera.path
    np.testing.assert_array_equal(a.flames.points, b.flames.points)
    np.testing.assert_allclose(a.bounds, b.bounds)
    assert sorted(a.scene_dict) == sorted(b.scene_dict)
