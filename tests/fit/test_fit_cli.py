"""``usdfire fit`` through the command line: recover a known look from a
rendered target, check it on a held-out frame, and refuse bad input."""
from __future__ import annotations

import hashlib

import numpy as np
from pxr import Sdf, Usd

from fit_scene import TARGET_LOOK, write_look_layer, write_scene

from usdfire.cli import main


def _sha(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def _fire(stage_path, frame, res, spp, seed):
    """The fire layer of ``frame`` rendered by the production renderer."""
    from usdfire.render.frame import FrameOptions
    from usdfire.render_stage import render_layers

    return render_layers(Usd.Stage.Open(str(stage_path)), float(frame), res, spp=spp, seed=seed,
                         volumes=(), options=FrameOptions(aovs=True)).fire


def _rel_rmse(x, y) -> float:
    return float(np.sqrt(np.mean((x - y) ** 2)) / np.sqrt(np.mean(y ** 2)))


def _setup(tmp_path, res, spp):
    scene = write_scene(tmp_path / "scene.usda")
    target_layer = write_look_layer(scene, tmp_path / "target_look.usda")
    w, h = res
    rc = main(["render", target_layer, "--frames", "1:1", "-o", str(tmp_path / "target.####.exr"),
               "--resolution", f"{w}x{h}", "--spp", str(spp)])
    assert rc == 0
    return scene, target_layer, tmp_path / "target.0001.exr"


def _recover(tmp_path, res, target_spp, fit_spp, iterations, check_spp):
    scene, target_layer, target = _setup(tmp_path, res, target_spp)
    before = _sha(scene)
    out = tmp_path / "fitted.usda"
    w, h = res
    rc = main(["fit", scene, "--target", str(target), "--frame", "1", "-o", str(out),
               "--resolution", f"{w}x{h}", "--spp", str(fit_spp), "--iterations", str(iterations), "-q"])
    assert rc == 0
    assert _sha(scene) == before                               # STAGE never written
    # only the fitted opinions, on the FireSimulation prim, over the stage
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["./scene.usda"]
    spec = layer.GetPrimAtPath("/World/Fire")
    assert sorted(spec.attributes.keys()) == ["fire:look:intensity", "fire:look:layerColors"]
    assert [c.name for c in layer.GetPrimAtPath("/World").nameChildren] == ["Fire"]
    assert (tmp_path / "fitted.loss.png").stat().st_size > 0
    assert (tmp_path / "fitted.triptych.png").stat().st_size > 0
    # held-out frame 2, same seed for all three looks; the noise floor from a second seed
    tgt = _fire(target_layer, 2, res, check_spp, seed=2)
    floor = _rel_rmse(_fire(target_layer, 2, res, check_spp, seed=3), tgt)
    fit_err = _rel_rmse(_fire(out, 2, res, check_spp, seed=2), tgt)
    default_err = _rel_rmse(_fire(scene, 2, res, check_spp, seed=2), tgt)
    st = Usd.Stage.Open(str(out))
    fire = st.GetPrimAtPath("/World/Fire")
    A = float(fire.GetAttribute("fire:look:intensity").Get())
    outer = np.array(fire.GetAttribute("fire:look:layerColors").Get()[2], float)
    want = TARGET_LOOK["fire:look:intensity"] * np.array(TARGET_LOOK["fire:look:layerColors"][2])
    outer_err = float(np.linalg.norm(A * outer - want) / np.linalg.norm(want))
    print(f"\nheld-out fire layer rel. RMSE: fitted {fit_err:.4f}, default {default_err:.4f}, "
          f"noise floor (two seeds) {floor:.4f}; outer A·C rel. error {outer_err:.4f}")
    return fit_err, default_err, floor, outer_err


def test_fit_recovers_a_known_look(tmp_path):
    """The recovery case at 96×64: held-out fire layer within 5 % relative RMSE of
    the target look's, error down ≥ 5× from the default look's, outer layer
    intensity × colour within 10 % (relative error of the RGB vector). The
    tolerances are the issue's; measured here they are ~0.6 %, ~60× and ~4 %,
    beside a noise floor of ~1 % (two seeds of the target look at 64 spp).
    About 35 s on 2 shared cores, under the ~60 s line for heavy cases."""
    fit_err, default_err, floor, outer_err = _recover(tmp_path, (96, 64), target_spp=128, fit_spp=8,
                                                      iterations=120, check_spp=64)
    assert fit_err <= 0.05
    assert fit_err * 5 <= default_err
    assert outer_err <= 0.10


def test_fit_bad_input(tmp_path):
    """Bad input: a named exit code, one line naming the problem, nothing written."""
    scene = write_scene(tmp_path / "scene.usda")
    out = tmp_path / "o.usda"
    img = tmp_path / "t.exr"
    assert main(["fit", scene, "--target", str(img), "--frame", "1", "-o", str(out), "-q"]) == 1  # no target file
    assert main(["fit", scene, "--target", str(img), "--frame", "1", "-o", scene, "-q"]) == 2     # -o is STAGE
    assert main(["fit", scene, "--target", str(img), "--frame", "1", "-o", str(out),
                 "--params", "fire:look:isovalue", "-q"]) == 2                                   # not differentiable
    assert main(["fit", scene, "--target", str(img), "--frame", "1", "-o", str(out), "--lr", "-1", "-q"]) == 2
    assert main(["fit", scene, "--target", str(img), "--frame", "1", "-o", str(tmp_path / "o.txt"), "-q"]) == 2
    assert not out.exists()


def test_fit_refuses_exposure_without_smoke(tmp_path, capsys):
    """fire:look:exposure scales the smoke only: on a frame without smoke it is refused (1)."""
    scene, _, target = _setup(tmp_path, (24, 16), 4)
    out = tmp_path / "o.usda"
    rc = main(["fit", scene, "--target", str(target), "--frame", "1", "-o", str(out),
               "--params", "fire:look:exposure", "-q"])
    assert rc == 1
    assert "no Smoke volume" in capsys.readouterr().err
    assert not out.exists()


def test_png_target_is_srgb_decoded(tmp_path):
    """A PNG target is decoded from sRGB to linear: the beauty written as PNG reads
    back within 8-bit quantisation of the linear EXR's (1/255 in sRGB is at most
    ~0.6 % of a mid-grey in linear; compared where the beauty is below 1)."""
    from usdfire.render.aov import FrameLayers
    from usdfire.render.exr import write_exr, write_png
    from usdfire.render.fit_targets import load_target

    rng = np.random.default_rng(1)
    rgb = rng.uniform(0.02, 0.95, size=(16, 24, 3)).astype(np.float32)
    write_png(FrameLayers(rgb=rgb), str(tmp_path / "t.png"))
    write_exr(FrameLayers(rgb=rgb), str(tmp_path / "t.exr"))
    a, la = load_target(str(tmp_path / "t.png"), None)
    b, lb = load_target(str(tmp_path / "t.exr"), None)
    assert (la, lb) == ("beauty", "beauty")
    assert np.allclose(a, rgb, rtol=0.03, atol=2e-3)
    assert np.allclose(b, rgb, atol=1e-6)


def test_fit_two_frames_with_a_mask(tmp_path):
    """--frames 1:2 with a #### target and a --mask on the left half: both frames
    enter the loss, only masked pixels count (a target spoiled on the right half
    does not spoil the fit), and the fitted outer layer A·C comes within 15 %
    (24×16 pixels at 4 spp: noisier than the 96×64 case)."""
    from usdfire.render.aov import FrameLayers
    from usdfire.render.exr import write_exr

    scene = write_scene(tmp_path / "scene.usda")
    look = write_look_layer(scene, tmp_path / "look.usda")
    assert main(["render", look, "--frames", "1:2", "-o", str(tmp_path / "t.####.exr"),
                 "--resolution", "48x32", "--spp", "32"]) == 0
    for f in (1, 2):                                    # spoil the right half of each target
        from usdfire.render.fit_targets import load_target
        img, _ = load_target(str(tmp_path / f"t.000{f}.exr"), None)
        img[:, 24:] = 5.0
        write_exr(FrameLayers(rgb=img, fire=img), str(tmp_path / f"s.000{f}.exr"))
    mask = np.zeros((32, 48, 3), np.float32)
    mask[:, :24] = 1.0
    write_exr(FrameLayers(rgb=mask), str(tmp_path / "mask.exr"))
    out = tmp_path / "fit.usda"
    rc = main(["fit", scene, "--target", str(tmp_path / "s.####.exr"), "--frames", "1:2",
               "--mask", str(tmp_path / "mask.exr"), "-o", str(out), "--spp", "4",
               "--iterations", "60", "-q"])
    assert rc == 0
    composed = Usd.Stage.Open(str(out))
    fire = composed.GetPrimAtPath("/World/Fire")
    A = float(fire.GetAttribute("fire:look:intensity").Get())
    outer = np.array(fire.GetAttribute("fire:look:layerColors").Get()[2], float)
    want = TARGET_LOOK["fire:look:intensity"] * np.array(TARGET_LOOK["fire:look:layerColors"][2])
    assert np.linalg.norm(A * outer - want) / np.linalg.norm(want) < 0.15
    # one target per (frame, camera): two frames and one plain target is a usage of the wrong count
    assert main(["fit", scene, "--target", str(tmp_path / "s.0001.exr"), "--frames", "1:2",
                 "-o", str(tmp_path / "x.usda"), "-q"]) == 1
