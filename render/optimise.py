"""Fit look numbers to target images: reparameterised look, loss, Adam.

The fitted numbers (``fire:look:*``) and how they are kept in range:

* ``fire:look:layerColors`` C_k = exp(c_k) ≥ 0 per channel (a channel tends to
  0 but never reaches it);
* ``fire:look:intensity`` A = exp(a) > 0;
* ``fire:look:exposure`` e (stops, any real), which scales the smoke's
  blackbody emission by 2^(e − e₀);
* ``fire:look:layerThresholds`` θ_k, kept positive and in order (innermost
  highest): θ_K = exp(t), ln θ_k − ln θ_{k+1} = exp(g_k). Fitted through the
  smoothed layers of :mod:`usdfire.render.fit_thresholds` (a taped march, several
  times slower than the linear basis of :mod:`usdfire.render.fit_render`).

**Degenerate pairs.** The flames' emission is A · C_k: scaling A by s and every
C_k by 1/s gives the same picture. When both are fitted the pair is *tied*:
the colours are normalised so that their summed luminance Σ_k Y(C_k) stays that
of the starting look (C_k = exp(c_k) · Σ Y(C⁰) / Σ_j Y(exp(c_j)), Y the
Rec. 709 luminance), and A carries the brightness. Exposure and intensity
scale different emitters (smoke vs flames and flame particles), so they are
not degenerate when both appear in the targets; a fit of the exposure on
frames without smoke has no gradient and is refused by the caller.

**Loss.** Σ over targets of the relative masked squared error
Σ m (x − y)² / Σ m y² (x the render, y the target, m the mask in [0, 1]),
so targets of any brightness weigh the same.

**Optimiser.** ``mi.ad.Adam`` on (c, a, e); the learning rate decays
exponentially to a tenth over the iterations so the last iterates settle
below the Monte Carlo jitter of the gradients. Every iteration renders new
samples (seed = iteration), so the gradient is unbiased and the fit does not
overfit one noise pattern.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from usdfire.render.fit_render import Basis, LookVars
from usdfire import tokens as T
from usdfire.backend import from_numpy

import mitsuba as mi
import drjit as dr

INTENSITY = T.LOOK_INTENSITY
COLORS = T.LOOK_LAYER_COLORS
EXPOSURE = T.LOOK_EXPOSURE
THRESHOLDS = T.LOOK_LAYER_THRESHOLDS
#: the look numbers a fit can change
FITTABLE = (INTENSITY, COLORS, EXPOSURE, THRESHOLDS)
#: look numbers the gradients cannot reach, and why
UNREACHABLE = {
    T.LOOK_ISOVALUE: "the isovalue reshapes the flame field itself (the per-frame bake)",
}
DEFAULT_PARAMS = (INTENSITY, COLORS)
#: Rec. 709 luminance weights (linear RGB)
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
#: smallest colour channel a fit starts from (log parameterisation)
MIN_CHANNEL = 1e-4


def check_params(names) -> tuple[str, ...]:
    """The look names of ``--params`` in a fixed order; ValueError naming a bad one."""
    out = []
    for n in names:
        if n in UNREACHABLE:
            raise ValueError(f"--params {n}: not differentiable yet ({UNREACHABLE[n]})")
        if n not in FITTABLE:
            raise ValueError(f"--params {n!r}: unknown (fittable: {', '.join(FITTABLE)})")
        if n not in out:
            out.append(n)
    if not out:
        raise ValueError("--params: nothing to fit")
    return tuple(n for n in FITTABLE if n in out)


@dataclass
class Target:
    """One image to match: ``basis(seed, spp) -> Basis`` of its frame and camera,
    ``image`` (H, W, 3) linear, ``mask`` (H, W) in [0, 1] or None, ``layer``
    ``"fire"`` or ``"beauty"``."""

    basis: Callable[[int, int], Basis]
    image: np.ndarray
    mask: np.ndarray | None = None
    layer: str = "fire"
    label: str = ""
    #: ``smooth(look_vars, thresholds, seed, spp, layer) -> TensorXf``: the taped,
    #: smoothed-layer render (:func:`usdfire.render.fit_thresholds.render_smooth`), needed
    #: when the thresholds are fitted
    smooth: Callable | None = None


@dataclass
class FitResult:
    """Fitted look numbers, the loss per iteration, and what was tied."""

    intensity: float
    colors: np.ndarray
    exposure: float
    thresholds: np.ndarray | None = None
    losses: list[float] = field(default_factory=list)
    params: tuple[str, ...] = ()
    tie: str = ""


class LookParameters:
    """The optimised variables of a fit and the look they map to (module doc)."""

    def __init__(self, look, params, exposure0: float | None = None):
        self.look = look
        self.params = check_params(params)
        self.exposure0 = float(look.exposure if exposure0 is None else exposure0)
        self.col0 = np.maximum(np.asarray(look.layer_colors, float), MIN_CHANNEL)
        self.y0 = float(np.sum(np.asarray(look.layer_colors, float) @ LUMINANCE))
        self.tied = INTENSITY in self.params and COLORS in self.params
        if self.tied and not self.y0 > 0:
            raise ValueError("fire:look:layerColors are all black: the intensity × colour tie "
                             "needs a colour with some luminance to start from")

    def initial(self) -> dict:
        """Starting values of the optimised variables (mi.Float each)."""
        v = {}
        if COLORS in self.params:
            v["log_color"] = from_numpy(mi.Float, np.log(self.col0))
        if INTENSITY in self.params:
            v["log_intensity"] = mi.Float(float(np.log(max(float(self.look.intensity), 1e-6))))
        if EXPOSURE in self.params:
            v["exposure"] = mi.Float(float(self.look.exposure))
        if THRESHOLDS in self.params:
            th = np.asarray(self.look.layer_thresholds, float)      # innermost (highest) first
            gaps = np.log(np.maximum(np.log(th[:-1] / th[1:]), 1e-3))
            v["log_threshold"] = mi.Float(float(np.log(th[-1])))
            if len(gaps):
                v["log_gap"] = from_numpy(mi.Float, gaps)
        return v

    def thresholds(self, opt) -> list:
        """θ_k innermost first, kept positive and in order: θ_K = exp(t), and
        ln θ_k − ln θ_{k+1} = exp(g_k) > 0."""
        K = len(self.look.layer_thresholds)
        if THRESHOLDS not in self.params:
            return [mi.Float(float(t)) for t in self.look.layer_thresholds]
        out = [dr.exp(opt["log_threshold"])]
        for k in range(K - 2, -1, -1):
            out.insert(0, out[0] * dr.exp(dr.exp(dr.gather(mi.Float, opt["log_gap"], mi.UInt32(k)))))
        return out

    def _colors(self, opt):
        K = len(self.col0)
        if COLORS not in self.params:
            return [mi.Color3f(*c.tolist()) for c in np.asarray(self.look.layer_colors, float)]
        x = dr.exp(opt["log_color"])
        idx = [[mi.UInt32(3 * k + c) for c in range(3)] for k in range(K)]
        cols = [mi.Color3f(*(dr.gather(mi.Float, x, i) for i in idx[k])) for k in range(K)]
        if self.tied:
            y = sum(dr.dot(mi.Color3f(*LUMINANCE.tolist()), c) for c in cols)
            cols = [c * (self.y0 / y) for c in cols]
        return cols

    def vars(self, opt) -> LookVars:
        """:class:`LookVars` of the current variables (in the AD graph of ``opt``)."""
        A0 = float(self.look.intensity)
        A = dr.exp(opt["log_intensity"]) if INTENSITY in self.params else mi.Float(A0)
        gain_e = (dr.exp2(opt["exposure"] - self.exposure0) if EXPOSURE in self.params
                  else mi.Float(2.0 ** (float(self.look.exposure) - self.exposure0)))
        return LookVars(A, self._colors(opt), gain_e, A / max(A0, 1e-12))

    def values(self, opt) -> tuple[float, np.ndarray, float, np.ndarray]:
        """(intensity, (K, 3) colours, exposure, (K,) thresholds) of the current variables."""
        def num(x):
            return float(np.array(x).ravel()[0])
        with dr.suspend_grad():
            lv = self.vars(opt)
            A = num(lv.intensity)
            cols = np.array([[num(c[i]) for i in range(3)] for c in lv.colors])
            e = num(opt["exposure"]) if EXPOSURE in self.params else float(self.look.exposure)
            th = np.array([num(t) for t in self.thresholds(opt)])
        return A, cols, e, th

    def tie_note(self) -> str:
        if self.tied:
            return (f"intensity × colour tied: the colours keep the starting summed luminance "
                    f"Σ Y(C_k) = {self.y0:.4g}; the intensity carries the brightness")
        if COLORS in self.params:
            return "intensity held: the colours carry the brightness"
        return "colours held"


def relative_loss(img, target: Target):
    """Σ m (x − y)² / Σ m y² of one target (a Dr.Jit Float, in the AD graph of ``img``)."""
    y = from_numpy(mi.TensorXf, target.image)
    if target.mask is not None:
        m = from_numpy(mi.TensorXf, np.repeat(target.mask[..., None], 3, axis=-1))
    else:
        m = 1.0
    den = float(np.sum((target.image * (1.0 if target.mask is None else target.mask[..., None])) ** 2))
    if not den > 0:
        raise ValueError(f"{target.label or 'target'}: the target is black where the mask is set")
    return dr.sum(m * dr.square(img - y), axis=None) / den


def fit_look(targets: list[Target], look, params=DEFAULT_PARAMS, iterations: int = 100,
             spp: int = 8, lr: float = 0.08, exposure0: float | None = None,
             progress: Callable[[int, float], None] | None = None) -> FitResult:
    """Fit the look numbers ``params`` of ``look`` to ``targets`` (module doc).

    ``iterations`` ≥ 1 Adam steps, each rendering every target's basis with
    ``spp`` ≥ 1 samples per pixel (seed = iteration); ``lr`` > 0 the starting
    learning rate of the log-parameters; ``exposure0`` the exposure the smoke
    grids were baked with (default: the look's). ``progress(i, loss)`` is called after each step.
    """
    if iterations < 1 or spp < 1 or not lr > 0:
        raise ValueError(f"iterations and spp must be >= 1 and lr > 0, got {iterations}, {spp}, {lr}")
    lp = LookParameters(look, params, exposure0)
    taped = THRESHOLDS in lp.params
    if taped and any(t.smooth is None for t in targets):
        raise ValueError("fitting fire:look:layerThresholds needs the smoothed render of every target")
    opt = mi.ad.Adam(lr=lr, params=lp.initial())
    losses = []
    for it in range(iterations):
        opt.set_learning_rate(lr * 0.1 ** (it / max(iterations - 1, 1)))
        total = 0.0
        for j, t in enumerate(targets):
            seed = it * len(targets) + j
            if taped:
                img = t.smooth(lp.vars(opt), lp.thresholds(opt), seed, spp, t.layer)
            else:
                img = t.basis(seed, spp).image(lp.vars(opt), t.layer)
            loss = relative_loss(img, t)
            dr.backward(loss)
            total += float(np.array(loss).ravel()[0])
        opt.step()
        losses.append(total)
        if progress is not None:
            progress(it, total)
    A, cols, e, th = lp.values(opt)
    return FitResult(A, cols, e, th, losses, lp.params, lp.tie_note())
