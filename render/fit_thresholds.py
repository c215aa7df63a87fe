"""Layer thresholds made differentiable: a smoothed layer membership and
reverse-mode AD through the march's loop.

In the renderer the layer of a sample is the innermost k with I ≥ θ_k: a step
of θ, whose derivative is zero almost everywhere. Here the step is replaced by

    s_k = sigmoid((ln I − ln θ_k) / τ),   w_k = s_k ∏_{j<k} (1 − s_j)

(innermost first), so sample weights move smoothly with θ; ε and σ at a
sample are the w-weighted sums of the layers'. As τ → 0 this is the
renderer's step; τ (default 0.05, a width in ln I, i.e. ~5 % of the field
value) trades gradient reach for faithfulness. Because θ moves σ, the
transmittance T depends on it, and the image is no longer linear in the look
(:mod:`usdfire.render.fit_render`'s basis does not apply): the whole march is taped.

**Reverse mode through the loop.** The march is a Dr.Jit loop with a
``max_iterations`` hint (``max_steps``). Dr.Jit 1.5's reverse mode of the
*symbolic* form of this loop stopped with "jit_var_schedule(): not permitted"
on this march (a loop of the same shape without the film and the sensor's
rays differentiates fine), so the loop runs in *evaluated* mode, which keeps
each iteration's state in memory: ~rays × steps × (a few floats), a few
hundred MB at 96×64 × 8 spp, and several times slower than the basis march.

The fitted thresholds are those of the smoothed model; the renderer then uses
the hard step with them (the two differ by pixels within ~τ of a layer edge).
"""
from __future__ import annotations

import mitsuba as mi
import drjit as dr

from usdfire.render.fit_render import PARTICLES, SMOKE, LookVars, camera_rays

#: default smoothing width τ of the layer membership, in units of ln I
TAU = 0.05


def _weights(I, th, tau: float):
    lnI = dr.log(dr.maximum(I, 1e-12))
    w, rest = [], mi.Float(1.0)
    for t in th:
        s = dr.rcp(1.0 + dr.exp(-(lnI - dr.log(t)) / tau))
        w.append(rest * s)
        rest = rest * (1.0 - s)
    return w


@dr.syntax
def _march(march, sampler, ray, active, t_surf, bounds, lv: LookVars, th, tau: float):
    """The layered march with smoothed layers; every sample on the AD tape."""
    with dr.suspend_grad():
        go, t0, n, dt, jitter = march._march_setup(sampler, ray, active, t_surf, bounds)
    K = len(th)
    inv_l = 1.0 / march.ref_length
    emit = [lv.intensity * (march._layer(march.layer_emission, k) * inv_l) * lv.colors[k] for k in range(K)]
    sig = [march._layer(march.layer_opacity, k) * inv_l for k in range(K)]
    L = mi.Color3f(0.0)
    Lf = mi.Color3f(0.0)
    T = mi.Float(1.0)
    i = mi.Float(0.0)
    while dr.hint(go & (i < n), label="fit_smooth_march", max_iterations=march.max_steps,
                  mode="evaluated"):
        p = ray(t0 + (i + jitter) * dt)
        sigma = mi.Float(0.0)
        e_fire = mi.Color3f(0.0)
        e_other = mi.Color3f(0.0)
        if dr.hint(march.field is not None, mode="scalar"):
            with dr.suspend_grad():
                I, c = march._flame_sample(p)
            for k, wk in enumerate(_weights(I, th, tau)):
                e_fire += wk * emit[k] * c
                sigma += wk * sig[k]
        for vol, group in zip(march.volumes, march.groups):
            with dr.suspend_grad():
                sv, ev = march._volume_sample(p, vol)
            sigma += sv
            ev = ev * (lv.exposure_gain if group == SMOKE else lv.particle_gain if group == PARTICLES else 1.0)
            if vol[4]:
                e_fire += ev
            else:
                e_other += ev
        att = dr.exp(-sigma * dt)
        w = dr.select(sigma * dt > 1e-6, (1.0 - att) / dr.maximum(sigma, 1e-20), dt)
        L = L + T * (e_fire + e_other) * w
        Lf = Lf + T * e_fire * w
        T = T * att
        i += 1.0
        i = dr.select(dr.detach(T) < 1e-3, n, i)
    return L, Lf, T


def render_smooth(march, scene, lv: LookVars, thresholds, seed: int = 0, spp: int = 8,
                  layer: str = "fire", tau: float = TAU):
    """(H, W, 3) ``mi.TensorXf`` of the ``fire`` layer or ``beauty`` of ``march``'s
    frame (a :class:`usdfire.render.fit_render.FitMarch` with its frame set) with look
    ``lv`` and ``thresholds`` (K mi.Float θ_k > 0, innermost first), in the AD
    graph of both (module doc)."""
    if layer not in ("fire", "beauty"):
        raise ValueError(f"layer must be 'fire' or 'beauty', got {layer!r}")
    if not tau > 0:
        raise ValueError(f"the smoothing width tau must be > 0, got {tau}")
    with dr.suspend_grad():
        sampler, ray, weight, pos, film = camera_rays(scene, seed, spp, [])
        si, Ls, _, _ = march._surface(scene, sampler, ray, mi.Bool(True))
        t_surf = dr.select(si.is_valid(), si.t, dr.inf)
    bounds = march._bounds()
    if bounds is None:
        L, Lf, T = mi.Color3f(0.0), mi.Color3f(0.0), mi.Float(1.0)
    else:
        L, Lf, T = _march(march, sampler, ray, mi.Bool(True), t_surf, bounds, lv, list(thresholds), tau)
    v = Lf if layer == "fire" else L + T * Ls
    block = film.create_block()
    block.put(pos, [v[0] * weight[0], v[1] * weight[1], v[2] * weight[2], mi.Float(1.0)])
    film.put_block(block)
    return film.develop()
