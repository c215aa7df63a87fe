"""The derivatives of the fit's picture: Dr.Jit AD through the look against
central finite differences of the integrator's own march (same seeds), and
the basis decomposition against that march's fire layer."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fit_scene import write_scene

import usdfire.backend  # noqa: F401  (Dr.Jit backend before Mitsuba)
import mitsuba as mi
import drjit as dr

from usdfire.render.fit_render import LookVars, SMOKE, constant_vars, render_fire
from usdfire.render.integrator import LayeredFlamesIntegrator
from usdfire.render.volumes import EmissiveVolume
from usdfire.fit.frames import fit_frame
from usdfire.stage.query import open_stage

RES = (48, 32)
SPP = 4
SEED = 5


def _smoke(lo=(-0.3, 0.25, -0.2), hi=(0.3, 0.55, 0.2), n=8, exposure_gain=1.0):
    """A glowing, absorbing slab above the flames (stands in for the simulated smoke)."""
    sig = np.full((n, n, n), 2.0, np.float32)
    em = np.zeros((n, n, n, 3), np.float32)
    em[...] = np.array([0.6, 0.25, 0.05], np.float32) * exposure_gain
    return EmissiveVolume("Smoke", np.array(lo), np.array(hi), sig, np.full(3, 0.5, np.float32), em)


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    path = write_scene(tmp_path_factory.mktemp("fitgrad") / "scene.usda")
    ff = fit_frame(open_stage(path), 1.0, RES)
    ff.march.set_frame(ff.march.field, ff.look, [_smoke()], ff.march.ref_length, [SMOKE])
    return ff


def _production(ff, look, gain=1.0):
    """The integrator's own march (not the basis) with ``look`` and the smoke × gain."""
    li = LayeredFlamesIntegrator(mi.Properties())
    li.skip_empty = False
    li.set_frame(ff.march.field, look, [_smoke(exposure_gain=gain)], ff.march.ref_length)
    return render_fire(li, ff.scene, seed=SEED, spp=SPP)


def test_basis_is_the_integrators_fire_layer(frame):
    """Same samples: Σ A C_k B_k + S equals the integrator's march pixel for pixel
    (float32 rounding of a different summation order: 1e-5 of the peak)."""
    b = frame.march.render_basis(frame.scene, seed=SEED, spp=SPP)
    img = np.array(b.image(constant_vars(frame.look)))
    ref = _production(frame, frame.look)
    assert ref.max() > 0.05
    assert np.max(np.abs(img - ref)) < 1e-5 * ref.max() + 1e-7


def test_ad_matches_central_differences(frame):
    """d loss / d (intensity, each colour channel, exposure) by AD vs central FD of
    full re-renders with the same seed, within 5 % (the issue's tolerance; with
    the same samples the two differ only by float32 rounding and the FD's
    O(h²) error on a quadratic loss, so far less in practice)."""
    look = frame.look
    rng = np.random.default_rng(0)
    target = _production(frame, look) * rng.uniform(0.5, 1.5, size=(RES[1], RES[0], 3)).astype(np.float32)

    def loss(img):
        return float(np.sum((img - target) ** 2))

    # AD
    A = mi.Float(float(look.intensity))
    cols = [mi.Color3f(*np.asarray(c, float).tolist()) for c in look.layer_colors]
    e = mi.Float(0.0)
    dr.enable_grad(A, e, *cols)
    b = frame.march.render_basis(frame.scene, seed=SEED, spp=SPP)
    img = b.image(LookVars(A, cols, dr.exp2(e), mi.Float(1.0)))
    dr.backward(dr.sum(dr.square(img - mi.TensorXf(target)), axis=None))
    ad = {"intensity": float(np.array(dr.grad(A)).ravel()[0]),
          "exposure": float(np.array(dr.grad(e)).ravel()[0])}
    for k, c in enumerate(cols):
        g = np.array(dr.grad(c)).ravel()
        for ch in range(3):
            ad[f"color{k}{'rgb'[ch]}"] = float(g[ch])

    # central differences of the integrator's march
    def fd(name, h):
        def at(s):
            lk, gain = look, 1.0
            if name == "intensity":
                lk = dataclasses.replace(look, intensity=look.intensity + s * h)
            elif name == "exposure":
                gain = 2.0 ** (s * h)
            else:
                k, ch = int(name[5]), "rgb".index(name[6])
                col = np.array(look.layer_colors, float)
                col[k, ch] += s * h
                lk = dataclasses.replace(look, layer_colors=col)
            return loss(_production(frame, lk, gain))
        return (at(+1) - at(-1)) / (2 * h)

    for name, g in ad.items():
        num = fd(name, 0.02)
        assert abs(g - num) <= 0.05 * abs(num) + 1e-6 * max(abs(v) for v in ad.values()), (name, g, num)
    assert all(abs(v) > 0 for v in ad.values())


def test_exposure_and_intensity_recovered_together(frame):
    """Exposure (smoke) and intensity (flames) are not a degenerate pair: a target
    with the smoke one stop up and the flames 1.5× brighter gives back both
    (within 0.05 stop and 3 %: the fit's Monte Carlo jitter at 4 spp is ~1 %)."""
    from usdfire.render.optimise import Target, fit_look

    look = frame.look
    truth = dataclasses.replace(look, intensity=1.5 * look.intensity)
    b = frame.march.render_basis(frame.scene, seed=99, spp=64)
    lv = constant_vars(truth, look)
    lv.exposure_gain = mi.Float(2.0)
    target = np.array(b.image(lv))
    res = fit_look([Target(frame.basis, target)], look, ("fire:look:intensity", "fire:look:exposure"),
                   iterations=80, spp=4, lr=0.08)
    assert abs(res.exposure - 1.0) < 0.05, res.exposure
    assert abs(res.intensity / truth.intensity - 1.0) < 0.03, res.intensity
    assert res.losses[-1] < 0.05 * res.losses[0]


def test_threshold_gradients_of_the_smoothed_layers(frame):
    """d loss / d θ_k through the taped, smoothed march (render.fit_thresholds) vs
    central differences of the same smoothed march, same seed: within 5 %."""
    from usdfire.render.fit_thresholds import render_smooth

    look = frame.look
    rng = np.random.default_rng(2)
    target = _production(frame, look) * rng.uniform(0.5, 1.5, size=(RES[1], RES[0], 3)).astype(np.float32)
    lv = constant_vars(look)

    def loss_at(th_values, grad=False):
        th = [mi.Float(float(t)) for t in th_values]
        if grad:
            dr.enable_grad(*th)
        img = render_smooth(frame.march, frame.scene, lv, th, seed=SEED, spp=SPP)
        loss = dr.sum(dr.square(img - mi.TensorXf(target)), axis=None)
        if not grad:
            return float(np.array(loss).ravel()[0])
        dr.backward(loss)
        return [float(np.array(dr.grad(t)).ravel()[0]) for t in th]

    th0 = np.asarray(look.layer_thresholds, float)
    ad = loss_at(th0, grad=True)
    for k in range(len(th0)):
        h = 0.01 * th0[k]
        up, dn = th0.copy(), th0.copy()
        up[k] += h
        dn[k] -= h
        num = (loss_at(up) - loss_at(dn)) / (2 * h)
        assert abs(ad[k] - num) <= 0.05 * abs(num), (k, ad[k], num)
        assert abs(num) > 0


@pytest.mark.heavy
def test_thresholds_recovered_from_a_hard_render(frame):
    """A target rendered with the renderer's hard layers at thresholds (20, 9, 4.5)
    instead of (16, 8, 4): fitting the thresholds alone through the smoothed
    layers gives them back within 10 % each, and the loss drops 5× (the smoothed
    model is not the hard one: ~1 % of the image differs at τ = 0.05)."""
    from usdfire.render.optimise import Target, fit_look

    look = frame.look
    truth = dataclasses.replace(look, layer_thresholds=np.array([20.0, 9.0, 4.5]))
    target = np.array(frame.basis(77, 64, truth).image(constant_vars(look)))
    res = fit_look([Target(frame.basis, target, smooth=frame.smooth)], look,
                   ("fire:look:layerThresholds",), iterations=40, spp=4, lr=0.05)
    assert np.all(np.abs(res.thresholds / truth.layer_thresholds - 1) < 0.10), res.thresholds
    assert res.losses[-1] * 5 < res.losses[0]
