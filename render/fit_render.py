"""The fire layer of one frame as a differentiable function of the look (Dr.Jit AD).

With the layer thresholds held fixed, the march of :mod:`usdfire.render.integrator`
is *linear* in the look's emission numbers: the transmittance T depends only on
the extinctions σ_k (``layer_opacity``) and the volumes' σ_t, never on the
colours, the intensity or the exposure. So the fire layer of a pixel is exactly

    fire = Σ_k (A C_k) ⊙ B_k + 2^(e − e₀) S + (A / A₀) P + F

where B_k is the radiance layer k would send with unit colour and unit
intensity (the march's Σ T w c(u) g_k / ℓ over the samples inside layer k,
per RGB channel because the cooling colour c(u) is RGB), S the smoke's
blackbody emission as baked (at exposure e₀), P the flame particles' glow as
baked (at intensity A₀), F the emission no look number scales. The beauty adds
R (surfaces × T, and lit material).

:meth:`FitMarch.render_basis` marches once per (seed, spp) and returns
B_1..B_K, S, P, F, R as images (the symbolic loop needs no AD: nothing in it
depends on the parameters, which is Mitsuba's "detach what does not depend on
the parameters" taken to the end). :meth:`Basis.image` assembles the picture
from Dr.Jit values of the look (:class:`LookVars`, gradients enabled) inside
the AD graph, so a loss on it and ``dr.backward`` give the exact derivatives of
that Monte Carlo image with respect to every look number, at the cost of one
primal march instead of a reverse pass through the march's loop (whose
reverse mode would store every loop iteration: rays × ``max_steps`` × state).

**What this does not differentiate.** The layer thresholds: the layer is the
innermost k with I ≥ θ_k, a step of θ whose derivative is zero almost
everywhere, and θ also changes T (:mod:`usdfire.render.fit_thresholds` smooths the
step and tapes the march for them); the isovalue, which reshapes the field
bake, stays as authored.

:func:`render_fire` renders the fire layer of a plain look with the
integrator's own march and the same samples as :meth:`FitMarch.render_basis`
for one seed (the reference the gradient test differentiates by finite
differences).

Units: stage units; images are linear radiance like the EXR ``fire`` layer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire.backend import from_numpy
from usdfire.render.integrator import LayeredFlamesIntegrator

import mitsuba as mi
import drjit as dr


#: volume groups of :meth:`FitMarch.set_frame`: how the look scales each one's emission
SMOKE, PARTICLES, FIXED = "smoke", "particles", "fixed"


@dataclass
class LookVars:
    """The look as Dr.Jit values (each may have gradients enabled).

    ``intensity``: A > 0 (mi.Float, size 1); ``colors``: K mi.Color3f (size 1),
    innermost first, ≥ 0; ``exposure_gain``: 2^(e − e₀) on the smoke emission;
    ``particle_gain``: A / A₀ on the particle glow (mi.Float, size 1).
    """

    intensity: object
    colors: list
    exposure_gain: object
    particle_gain: object


def constant_vars(look, base=None) -> LookVars:
    """:class:`LookVars` of a plain look (no gradients); ``base`` is the look the
    volumes were baked with (default ``look``: unit gains)."""
    base = look if base is None else base
    cols = [mi.Color3f(*np.asarray(c, float).tolist()) for c in look.layer_colors]
    return LookVars(mi.Float(float(look.intensity)), cols,
                    mi.Float(2.0 ** (float(look.exposure) - float(base.exposure))),
                    mi.Float(float(look.intensity) / max(float(base.intensity), 1e-12)))


@dataclass
class Basis:
    """The images of one frame that the look combines (module doc), each (H, W, 3)
    float32 linear: ``layers`` (K, H, W, 3) B_k, ``smoke`` S, ``particles`` P,
    ``fixed`` F (fire emission no look number scales), ``rest`` R (beauty
    minus fire: surfaces, lit material)."""

    layers: np.ndarray
    smoke: np.ndarray
    particles: np.ndarray
    fixed: np.ndarray
    rest: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.rest.shape[:2]

    def image(self, lv: LookVars, layer: str = "fire"):
        """(H, W, 3) ``mi.TensorXf`` of the ``fire`` layer or the ``beauty`` with
        look ``lv``, attached to the AD graph of ``lv``'s values."""
        if layer not in ("fire", "beauty"):
            raise ValueError(f"layer must be 'fire' or 'beauty', got {layer!r}")
        H, W = self.shape
        n = H * W
        out = [from_numpy(mi.Float, self.fixed[..., c]) for c in range(3)]
        for k in range(len(self.layers)):
            e = lv.intensity * lv.colors[k]
            for c in range(3):
                out[c] = out[c] + e[c] * from_numpy(mi.Float, self.layers[k, ..., c])
        for c in range(3):
            out[c] = (out[c] + lv.exposure_gain * from_numpy(mi.Float, self.smoke[..., c])
                      + lv.particle_gain * from_numpy(mi.Float, self.particles[..., c]))
            if layer == "beauty":
                out[c] = out[c] + from_numpy(mi.Float, self.rest[..., c])
        flat = dr.zeros(mi.Float, 3 * n)
        idx = dr.arange(mi.UInt32, n) * 3
        for c in range(3):
            dr.scatter(flat, out[c], idx + c)
        return mi.TensorXf(flat, shape=(H, W, 3))


class FitMarch(LayeredFlamesIntegrator):
    """The layered-flames march split by what the look scales (module doc).

    ``max_steps`` (≥ 1, default 768) and the other integrator parameters
    (``layer_emission``, ``layer_opacity``, ``cooling``, ``tip_color``,
    ``emitter_samples``) as in :class:`usdfire.render.integrator.LayeredFlamesIntegrator`.
    """

    def __init__(self, props: dict | None = None):
        p = mi.Properties()
        for k, v in (props or {}).items():
            p[k] = v
        p["skip_empty"] = False
        super().__init__(p)
        self.groups: list[str] = []

    def set_frame(self, field, look, volumes=(), ref_length=None, groups=None) -> None:
        """As :meth:`LayeredFlamesIntegrator.set_frame`, plus ``groups``: per volume
        :data:`SMOKE`, :data:`PARTICLES` or :data:`FIXED` (default: all fixed)."""
        volumes = list(volumes)
        groups = list(groups) if groups is not None else [FIXED] * len(volumes)
        if len(groups) != len(volumes) or any(g not in (SMOKE, PARTICLES, FIXED) for g in groups):
            raise ValueError(f"FitMarch: one group per volume ({SMOKE}, {PARTICLES}, {FIXED}), "
                             f"got {groups} for {len(volumes)} volume(s)")
        super().set_frame(field, look, volumes, ref_length)
        self.groups = groups

    @dr.syntax
    def _march_basis(self, sampler, ray, active, t_surf, bounds):
        """The march of :meth:`LayeredFlamesIntegrator._march`, accumulating
        B_1..B_K, S, P, F and the non-fire emission separately; returns
        (list of K+4 Color3f, T)."""
        march, t0, n, dt, jitter = self._march_setup(sampler, ray, active, t_surf, bounds)
        K = len(self.look.layer_thresholds)
        th = [float(x) for x in self.look.layer_thresholds]
        inv_l = 1.0 / self.ref_length
        gain = [self._layer(self.layer_emission, k) * inv_l for k in range(K)]
        sig = [self._layer(self.layer_opacity, k) * inv_l for k in range(K)]
        acc = [mi.Color3f(0.0) for _ in range(K + 4)]    # B_1..B_K, S, P, F, other
        T = mi.Float(1.0)
        i = mi.Float(0.0)
        while dr.hint(march & (i < n), label="fit_basis_march", max_iterations=-1):
            p = ray(t0 + (i + jitter) * dt)
            sigma = mi.Float(0.0)
            e = [mi.Color3f(0.0) for _ in range(K + 4)]
            if dr.hint(self.field is not None, mode="scalar"):
                I, c = self._flame_sample(p)
                done = mi.Bool(False)
                for k in range(K):                      # unrolled: innermost first
                    here = ~done & (I >= th[k])
                    e[k] = dr.select(here, c * gain[k], 0.0)
                    sigma += dr.select(here, sig[k], 0.0)
                    done |= here
            for vol, group in zip(self.volumes, self.groups):
                sv, ev = self._volume_sample(p, vol)
                sigma += sv
                j = K + (0 if group == SMOKE else 1 if group == PARTICLES else 2)
                e[j if vol[4] else K + 3] += ev
            att = dr.exp(-sigma * dt)
            w = dr.select(sigma * dt > 1e-6, (1.0 - att) / dr.maximum(sigma, 1e-20), dt)
            for j in range(K + 4):
                acc[j] = acc[j] + T * e[j] * w
            T = T * att
            i += 1.0
            i = dr.select(T < 1e-3, n, i)
        return acc, T

    def render_basis(self, scene, seed: int = 0, spp: int = 8) -> Basis:
        """March the frame of :meth:`set_frame` seen by ``scene``'s first sensor
        into a :class:`Basis` (``seed`` and ``spp`` choose the samples)."""
        K = len(self.look.layer_thresholds)
        names = [f"b{j}.{ch}" for j in range(K + 4) for ch in "RGB"]
        sampler, ray, weight, pos, film = camera_rays(scene, seed, spp, names)
        si, Ls, _, _ = self._surface(scene, sampler, ray, mi.Bool(True))
        t_surf = dr.select(si.is_valid(), si.t, dr.inf)
        bounds = self._bounds()
        if bounds is None:
            acc, T = [mi.Color3f(0.0) for _ in range(K + 4)], mi.Float(1.0)
        else:
            acc, T = self._march_basis(sampler, ray, mi.Bool(True), t_surf, bounds)
        acc[K + 3] = acc[K + 3] + T * Ls            # the rest of the beauty: other emission + surfaces
        vals = [a[c] * weight[c] for a in acc for c in range(3)]
        img = _splat(film, pos, [mi.Float(0.0)] * 3, vals)
        b = img[..., 3:].reshape(img.shape[0], img.shape[1], K + 4, 3)
        b = np.ascontiguousarray(np.moveaxis(b, 2, 0))
        return Basis(layers=b[:K], smoke=b[K], particles=b[K + 1], fixed=b[K + 2], rest=b[K + 3])


def camera_rays(scene, seed: int, spp: int, aovs: list[str]):
    """(sampler, rays, weights, film positions, film) of ``scene``'s first sensor,
    through Mitsuba's own differentiable-integrator helpers, film prepared for ``aovs``."""
    from mitsuba.python.ad.integrators.common import ADIntegrator

    sensor = scene.sensors()[0]
    sampler, _ = ADIntegrator.prepare(None, sensor, int(seed), int(spp), aovs)
    ray, weight, pos = ADIntegrator.sample_rays(None, scene, sensor, sampler)
    return sampler, ray, weight, pos, sensor.film()


def _splat(film, pos, rgb, aovs) -> np.ndarray:
    """Splat per-ray values through the film's reconstruction filter → (H, W, 3 + len(aovs))."""
    block = film.create_block()
    block.put(pos, list(rgb) + [mi.Float(1.0)] + list(aovs))
    film.put_block(block)
    return np.array(film.develop(), dtype=np.float32)


def render_fire(march: LayeredFlamesIntegrator, scene, seed: int = 0, spp: int = 8) -> np.ndarray:
    """(H, W, 3) fire layer of ``march``'s frame and look with the integrator's own
    march (:meth:`LayeredFlamesIntegrator._march`), sampled like
    :meth:`FitMarch.render_basis` with the same ``seed`` and ``spp``."""
    sampler, ray, weight, pos, film = camera_rays(scene, seed, spp, [])
    si, _, _, _ = march._surface(scene, sampler, ray, mi.Bool(True))
    t_surf = dr.select(si.is_valid(), si.t, dr.inf)
    bounds = march._bounds()
    if bounds is None:
        return np.zeros(tuple(film.crop_size())[::-1] + (3,), np.float32)
    _, _, Lf, _ = march._march(sampler, ray, mi.Bool(True), t_surf, bounds)
    return _splat(film, pos, [Lf[c] * weight[c] for c in range(3)], [])[..., :3]
