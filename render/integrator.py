"""The layered-flame integrator (Mitsuba 3, Python): flames + emissive volumes
composited over directly lit surfaces."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire.backend import MITSUBA_VARIANT, from_numpy
import mitsuba as mi
import drjit as dr

from usdfire.render import film_accumulate
from usdfire.render.terminator import occluded, shadow_start
from usdfire.render.units import RenderUnits

if not mi.variant():
    mi.set_variant(MITSUBA_VARIANT)


#: emitter samples (shadow rays) per surface hit by default. With the multi-jittered
#: pixel samples and the ember band sampled by its power, 3 leave every measured scene
#: as noisy as 4 did with independent samples and a weight of 1, or less (RMSE to a
#: 1024 spp image at 64 spp: candle 1.29 vs 1.27, bench frame 1.85 vs 2.50 sRGB levels);
#: 4 take 12-13 % off that noise for 1.05-1.2x the frame time (bench/bench_render.py)
EMITTER_SAMPLES = 3

#: the integrator's AOV channels (film names; render.aov maps them to EXR layers)
AOV_CHANNELS = ("fire_r", "fire_g", "fire_b", "albedo_r", "albedo_g", "albedo_b",
                "normal_x", "normal_y", "normal_z", "depth_hit", "alpha", "hit")


@dataclass
class StepCounts:
    """Per-ray step counts of one render, for the benchmarks (``dr.sum`` them after it)."""

    planned: object = None      #: samples each ray's march plans (mi.Float)
    taken: object = None        #: samples the skipping march evaluated (mi.Float)
    iterations: object = None   #: its loop iterations, evaluations and jumps (mi.Float)


class LayeredFlamesIntegrator(mi.SamplingIntegrator):
    r"""
    .. _integrator-layered_flames:

    Layered flames (:monosp:`layered_flames`)
    -----------------------------------------

    .. pluginparameters::

     * - step
       - |float|
       - Ray-march step, stage units. 0 (default) = half the baked voxel size.
     * - max_steps
       - |int|
       - Largest number of march steps per ray (default: 768, ≥ 1). Longer
         paths through the flame volume take larger steps.
     * - layer_emission
       - |string|
       - Comma-separated emission gain per layer, innermost first
         (default ``"1.6, 1.0, 0.6"``; ≥ 0). Missing entries repeat the last.
     * - layer_opacity
       - |string|
       - Comma-separated extinction per layer, innermost first, per unit of
         the reference length ℓ (default ``"0.5, 0.3, 0.15"``; ≥ 0).
     * - cooling
       - |float|
       - Colour cooling with height along a flame, in [0, 1] (default 0.8).
     * - tip_color
       - |string|
       - RGB the colour tends to at the flame tip (default ``"1.0, 0.28, 0.06"``).
     * - emitter_samples
       - |int|
       - Emitter samples per surface hit for direct lighting (default:
         :data:`EMITTER_SAMPLES` = 3, ≥ 1); each traces a shadow ray only
         where it would add light (not for a light below the surface's
         horizon or a dark texel of an emitting mesh: those add exactly 0
         either way).
     * - hide_emitters
       - |bool|
       - Hide directly visible emitters (default: no).
     * - aovs
       - |bool|
       - Also return the AOV channels of :data:`AOV_CHANNELS` (default: no):
         the fire emission alone (flames and fire volumes, attenuated like the
         beauty, no surfaces), the first hit's diffuse albedo and world-space
         shading normal (turned to face the camera; 0 on a miss), the hit
         distance times the hit mask (stage units; camera rays are unit
         length), alpha (1 on a surface or inside a flame layer, else the
         opacity 1 − T of the volumes) and the hit mask.
     * - skip_empty
       - |bool|
       - Empty-space skipping (default: yes): march only the box of occupied
         cells of a coarse occupancy grid (:mod:`usdfire.render.occupancy`) and jump
         over its empty cells. The samples kept are the same as without it,
         and the skipped ones are exactly zero, so the image is the same.
     * - pixel_film
       - |bool|
       - Accumulate the film per pixel (default: yes) where
         :func:`usdfire.render.film_accumulate.applies` (LLVM, a filter wider
         than the box): the same image as Mitsuba's per-sample splat to float
         round-off, without its atomic adds. No: Mitsuba's own ``render``.
     * - occupancy_block
       - |int|
       - Cell edge of that grid in field voxels (default: 2, ≥ 1; finer cells
         follow the flames closer: fewer zero samples evaluated, more jumps).

    **What it computes.** Each camera ray is intersected with the scene's
    surfaces (distance t_s). The part of the ray inside the flame volume (the
    box of every skeleton's bounding volume, see :mod:`usdfire.render.field`) and inside
    every :class:`usdfire.render.volumes.EmissiveVolume`, cut at t_s, is marched with
    jittered steps. At a sample with flame field I and field-weighted
    normalised height u ∈ [0, 1] (0 at the flame roots, 1 at the tips), the
    *layer* is the innermost k with I ≥ θ_k (``fire:look:layerThresholds``
    sorted innermost = highest first). Layer k is a homogeneous emitting,
    absorbing medium with

    * emitted radiance per unit length  ε = A · g_k · C_k ⊙ cool(u) / ℓ
    * extinction                        σ = o_k / ℓ

    where A is ``fire:look:intensity``, C_k ``fire:look:layerColors``, g_k
    ``layer_emission``, o_k ``layer_opacity`` and ℓ the median flame width of
    the frame (so a flame looks the same at any scale). cool(u) =
    lerp(1, tip_color, cooling · u^1.5) models temperature falling with
    distance from the base (white-yellow core, orange body, red tips).
    Emissive volumes add their own σ_t and emission at the same sample.
    With transmittance T, one step of length Δ adds T ε (1 − e^{−σΔ}) / σ and
    multiplies T by e^{−σΔ} (Beer–Lambert). For piecewise-constant layers this
    is exactly a function of the path lengths inside each layer, as in
    Beaudoin et al. 2001. Finally the surface radiance (emission + one
    emitter sample of direct lighting through the BSDF, which includes the
    flame light points added by :func:`usdfire.render.scene.flame_lights`; the
    environment on a miss) is added times T. Volumes do not scatter
    (single scattering is not implemented).

    Data for a frame is attached with :meth:`set_frame` after construction.
    """

    def __init__(self, props: mi.Properties = None):
        props = props if props is not None else mi.Properties()
        super().__init__(props)

        def fl(name, default):
            return float(props.get(name, default)) if name in props else float(default)

        def vec(name, default):
            s = props.get(name, default) if name in props else default
            try:
                vals = [float(x) for x in str(s).replace(";", ",").split(",") if x.strip()]
            except ValueError:
                raise ValueError(f"layered_flames: parameter '{name}' must be numbers, got {s!r}")
            if not vals or any((not np.isfinite(v)) or v < 0 for v in vals):
                raise ValueError(f"layered_flames: parameter '{name}' must be >= 0, got {s!r}")
            return vals

        self.step = fl("step", 0.0)
        if self.step < 0 or not np.isfinite(self.step):
            raise ValueError(f"layered_flames: 'step' must be >= 0, got {self.step}")
        self.max_steps = int(props.get("max_steps", 768)) if "max_steps" in props else 768
        if self.max_steps < 1:
            raise ValueError(f"layered_flames: 'max_steps' must be >= 1, got {self.max_steps}")
        self.layer_emission = vec("layer_emission", "1.6, 1.0, 0.6")
        self.layer_opacity = vec("layer_opacity", "0.5, 0.3, 0.15")
        self.cooling = fl("cooling", 0.8)
        if not 0.0 <= self.cooling <= 1.0:
            raise ValueError(f"layered_flames: 'cooling' must be in [0, 1], got {self.cooling}")
        tip = vec("tip_color", "1.0, 0.28, 0.06")
        if len(tip) != 3:
            raise ValueError(f"layered_flames: 'tip_color' needs 3 values, got {tip}")
        self.tip_color = tip
        self.emitter_samples = (int(props.get("emitter_samples", EMITTER_SAMPLES)) if "emitter_samples" in props
                                else EMITTER_SAMPLES)
        if self.emitter_samples < 1:
            raise ValueError(f"layered_flames: 'emitter_samples' must be >= 1, got {self.emitter_samples}")
        self.hide_emitters = bool(props.get("hide_emitters", False)) if "hide_emitters" in props else False
        self.aovs = bool(props.get("aovs", False)) if "aovs" in props else False
        self.skip_empty = bool(props.get("skip_empty", True)) if "skip_empty" in props else True
        self.pixel_film = bool(props.get("pixel_film", True)) if "pixel_film" in props else True
        self.occupancy_block = int(props.get("occupancy_block", 2)) if "occupancy_block" in props else 2
        if self.occupancy_block < 1:
            raise ValueError(f"layered_flames: 'occupancy_block' must be >= 1, got {self.occupancy_block}")
        self.occupancy = None        # render.occupancy.OccupancyGrid of the frame (skip_empty)
        self._occ_buffer = None
        #: the benchmarks' one seam: a :class:`StepCounts` keeps the per-ray step counts of the
        #: next render (None, the default: nothing counted, the march compiles without it)
        self.step_counts: StepCounts | None = None
        self.field = None
        self.volumes: list = []
        self.look = None
        self.ref_length = 1.0

    # ------------------------------------------------------------------ data
    def set_frame(self, field, look, volumes=(), ref_length: float | None = None) -> None:
        """Attach one frame: a :class:`usdfire.render.field.BakedField` (or None), the
        :class:`usdfire.render.scene.RenderLook`, a list of EmissiveVolume and the
        reference length ℓ (stage units; default: the median flame width, else
        8 voxels)."""
        self.field = None if (field is None or field.empty) else field
        self.look = look
        self.volumes = []
        for v in volumes:
            sig = np.asarray(v.sigma_t, dtype=np.float32)
            em = np.asarray(v.emission, dtype=np.float32)
            nz = sig.transpose(2, 1, 0)[..., None]
            tex_s = mi.Texture3f(from_numpy(mi.TensorXf, nz))
            tex_e = mi.Texture3f(from_numpy(mi.TensorXf, em.transpose(2, 1, 0, 3)))
            self.volumes.append((np.asarray(v.bbox_min, float), np.asarray(v.bbox_max, float),
                                 tex_s, tex_e, bool(getattr(v, "fire", True))))
        if ref_length is None:
            ref_length = 8.0 * field.voxel if self.field is not None else 1.0
        if not ref_length > 0:
            raise ValueError(f"layered_flames: reference length must be > 0, got {ref_length}")
        self.ref_length = float(ref_length)
        self.occupancy = self._occ_buffer = None
        bounds = self._bounds()
        if self.skip_empty and bounds is not None and look is not None:
            from usdfire.render.occupancy import build_occupancy
            th_min = float(np.min(look.layer_thresholds)) if len(look.layer_thresholds) else np.inf
            og = build_occupancy(bounds, self.field, th_min, volumes, block=self.occupancy_block)
            if not og.empty:
                self.occupancy = og
                self._occ_buffer = from_numpy(mi.Float, og.flat())

    def _layer(self, vals, k):
        return vals[min(k, len(vals) - 1)]

    def _bounds(self):
        los, his = [], []
        if self.field is not None:
            los.append(self.field.bbox_min); his.append(self.field.bbox_max)
        for lo, hi, *_ in self.volumes:
            los.append(lo); his.append(hi)
        if not los:
            return None
        return np.min(los, axis=0), np.max(his, axis=0)

    # ------------------------------------------------------------------ surfaces
    def _surface(self, scene, sampler, ray, active):
        """First surface hit and its radiance: emission + ``emitter_samples``
        shadow rays through the BSDF. Returns (si, L, albedo, normal)."""
        si = scene.ray_intersect(ray, active)
        L = mi.Spectrum(0.0)
        if not self.hide_emitters:
            L += si.emitter(scene).eval(si, active)
        bsdf = si.bsdf(ray)
        ctx = mi.BSDFContext()
        on = active & si.is_valid()
        inv_n = 1.0 / self.emitter_samples
        # visibility from the smooth surface over a smooth-shaded mesh (render.terminator),
        # its origin found once per hit
        start = shadow_start(si, on)
        for _ in range(self.emitter_samples):       # unrolled shadow rays
            ds, em_w = scene.sample_emitter_direction(si, sampler.next_2d(on), False, on)
            ok = on & (ds.pdf > 0)
            c = bsdf.eval(ctx, si, si.to_local(ds.d), ok) * em_w
            # a shadow ray only where the sample adds light: the lights below the
            # surface's horizon and the dark parts of the ember mesh cost none
            lit = ok & dr.any(c > 0)
            L += dr.select(lit & ~occluded(scene, start, ds, lit), c * inv_n, 0.0)
        albedo = normal = None
        if self.aovs:
            albedo = dr.select(on, mi.Color3f(bsdf.eval_diffuse_reflectance(si, on)), 0.0)
            n = si.sh_frame.n
            n = dr.select(dr.dot(n, ray.d) > 0, -n, n)       # facing the camera
            normal = dr.select(on, mi.Vector3f(n), 0.0)
        return si, L, albedo, normal

    # ------------------------------------------------------------------ march
    def sample(self, scene, sampler, ray, medium=None, active=True):
        ray = mi.Ray3f(ray)
        active = mi.Bool(active)
        si, Ls, albedo, normal = self._surface(scene, sampler, ray, active)
        hit = active & si.is_valid()
        t_surf = dr.select(hit, si.t, dr.inf)
        bounds = self._bounds()
        if bounds is None or self.look is None:
            L, T, Lf, covered = mi.Spectrum(0.0), mi.Float(1.0), mi.Color3f(0.0), mi.Bool(False)
        elif self.skip_empty:
            L, T, Lf, covered = self._march_skip(sampler, ray, active, t_surf, bounds)
        else:
            L, T, Lf, covered = self._march(sampler, ray, active, t_surf, bounds)
        out = L + T * Ls
        if not self.aovs:
            return out, active, []
        hitf = dr.select(hit, 1.0, 0.0)
        alpha = dr.select(hit | covered, 1.0, 1.0 - T)
        aovs = [Lf[0], Lf[1], Lf[2], albedo[0], albedo[1], albedo[2],
                normal[0], normal[1], normal[2], dr.select(hit, si.t, 0.0), alpha, hitf]
        return out, active, aovs

    def _march_setup(self, sampler, ray, active, t_surf, bounds):
        """The march interval [t0, min(t1, t_surf)] of the march box, its step
        count n (≤ max_steps) and step dt, and the ray's jitter in [0, 1)."""
        bb = mi.BoundingBox3f(mi.ScalarPoint3f(bounds[0].tolist()), mi.ScalarPoint3f(bounds[1].tolist()))
        hit, t0, t1 = bb.ray_intersect(ray)
        t0 = dr.maximum(t0, 0.0)
        t1 = dr.minimum(t1, t_surf)
        march = active & hit & (t1 > t0)
        voxel = self.field.voxel if self.field is not None else float(np.min(bounds[1] - bounds[0])) / 64
        step = RenderUnits.march_step(voxel, self.step)
        n = dr.minimum(dr.ceil((t1 - t0) / step), float(self.max_steps))
        n = dr.select(march, dr.maximum(n, 1.0), 0.0)
        dt = dr.select(march, (t1 - t0) / dr.maximum(n, 1.0), 0.0)
        jitter = sampler.next_1d(active)
        if dr.hint(self.step_counts is not None, mode="scalar"):
            self.step_counts.planned = n
        return march, t0, n, dt, jitter

    def _medium_model(self):
        """Per-layer constants of the flame medium (see the class docstring)."""
        look = self.look
        th = [float(x) for x in look.layer_thresholds]
        cols = [np.asarray(c, float) for c in look.layer_colors]
        inv_l = 1.0 / self.ref_length
        A = float(look.intensity)
        emit = [mi.Color3f(*(A * self._layer(self.layer_emission, k) * cols[k] * inv_l).tolist())
                for k in range(len(th))]
        sig = [self._layer(self.layer_opacity, k) * inv_l for k in range(len(th))]
        return th, emit, sig

    def _flame_sample(self, p):
        """Flame field I and cooling colour cool(u) at world points p (I = 0
        outside the field box); the look-independent half of a flame sample."""
        fld = self.field
        f_lo = mi.ScalarPoint3f(fld.bbox_min.tolist())
        f_inv = mi.ScalarVector3f((1.0 / (fld.bbox_max - fld.bbox_min)).tolist())
        uvw = (p - f_lo) * f_inv
        inside = dr.all((uvw >= 0.0) & (uvw <= 1.0))
        val = fld.texture.eval(mi.Point3f(uvw), inside)
        I = dr.select(inside, val[0], 0.0)
        u = dr.clip(val[1] / dr.maximum(I, 1e-12), 0.0, 1.0)
        return I, dr.lerp(mi.Color3f(1.0), mi.Color3f(*self.tip_color), self.cooling * u * dr.sqrt(u))

    @staticmethod
    def _volume_sample(p, vol):
        """(σ_t, emission) at world points p of one entry of :attr:`volumes`
        (0 outside its box)."""
        lo, hi, ts, te, _ = vol
        vlo = mi.ScalarPoint3f(lo.tolist())
        vinv = mi.ScalarVector3f((1.0 / (hi - lo)).tolist())
        q = (p - vlo) * vinv
        vin = dr.all((q >= 0.0) & (q <= 1.0))
        sv = ts.eval(mi.Point3f(q), vin)
        ev = te.eval(mi.Point3f(q), vin)
        return dr.select(vin, sv[0], 0.0), dr.select(vin, mi.Color3f(ev[0], ev[1], ev[2]), 0.0)

    def _point(self, p, th, emit, sig):
        """Medium at world points p: (σ_t, ε_fire, ε_other, inside a flame layer).

        ε_fire: emission of flames and fire volumes (hot gas, particles);
        ε_other: emission of the other volumes (lit remaining material)."""
        sigma = mi.Float(0.0)
        e_fire = mi.Color3f(0.0)
        e_other = mi.Color3f(0.0)
        in_flame = mi.Bool(False)
        if self.field is not None:
            I, c = self._flame_sample(p)
            e_l = mi.Color3f(0.0)
            s_l = mi.Float(0.0)
            done = mi.Bool(False)
            for k in range(len(th)):            # unrolled: innermost first
                here = ~done & (I >= th[k])
                e_l = dr.select(here, emit[k], e_l)
                s_l = dr.select(here, sig[k], s_l)
                done |= here
            e_fire += e_l * c
            sigma += s_l
            in_flame = done
        for vol in self.volumes:                # unrolled over volumes
            sv, e = self._volume_sample(p, vol)
            sigma += sv
            if vol[4]:
                e_fire += e
            else:
                e_other += e
        return sigma, e_fire, e_other, in_flame

    @staticmethod
    def _step(medium, dt, L, Lf, T, covered):
        """One march step of length dt through ``medium`` = (σ_t, ε_fire,
        ε_other, in_flame) of :meth:`_point` (Beer–Lambert, see the class
        docstring); returns the updated (L, L_fire, T, covered)."""
        sigma, e_fire, e_other, in_flame = medium
        att = dr.exp(-sigma * dt)
        w = dr.select(sigma * dt > 1e-6, (1.0 - att) / dr.maximum(sigma, 1e-20), dt)
        return (L + T * (e_fire + e_other) * w, Lf + T * e_fire * w, T * att, covered | in_flame)

    @dr.syntax
    def _march(self, sampler, ray, active, t_surf, bounds):
        """Emission-absorption march over [t0, min(t1, t_surf)] at every step
        (no skipping; the reference path). Returns (L, T, L_fire, in_flame)."""
        march, t0, n, dt, jitter = self._march_setup(sampler, ray, active, t_surf, bounds)
        th, emit, sig = self._medium_model()
        L = mi.Spectrum(0.0)
        Lf = mi.Color3f(0.0)
        T = mi.Float(1.0)
        covered = mi.Bool(False)
        i = mi.Float(0.0)
        while dr.hint(march & (i < n), label="layered_flames_march", max_iterations=-1):
            p = ray(t0 + (i + jitter) * dt)
            L, Lf, T, covered = self._step(self._point(p, th, emit, sig), dt, L, Lf, T, covered)
            i += 1.0
            i = dr.select(T < 1e-3, n, i)
        return L, T, Lf, covered

    @dr.syntax
    def _march_skip(self, sampler, ray, active, t_surf, bounds):
        """The same samples as :meth:`_march` (t_k = t0 + (k + jitter) dt), but
        only inside the box of occupied cells, jumping over empty cells of
        :attr:`occupancy` (their samples are exactly zero)."""
        march, t0, n, dt, jitter = self._march_setup(sampler, ray, active, t_surf, bounds)
        th, emit, sig = self._medium_model()
        og = self.occupancy
        L = mi.Spectrum(0.0)
        Lf = mi.Color3f(0.0)
        T = mi.Float(1.0)
        covered = mi.Bool(False)
        i = mi.Float(0.0)
        if dr.hint(og is None, mode="scalar"):
            return L, T, Lf, covered
        ob_lo, ob_hi = og.occupied_bounds()
        ob = mi.BoundingBox3f(mi.ScalarPoint3f(ob_lo.tolist()), mi.ScalarPoint3f(ob_hi.tolist()))
        ohit, ta, tb = ob.ray_intersect(ray)
        inv_dt = 1.0 / dr.maximum(dt, 1e-30)
        i = dr.select(ohit, dr.maximum(dr.ceil((ta - t0) * inv_dt - jitter), 0.0), n)
        n = dr.minimum(n, dr.floor((tb - t0) * inv_dt - jitter) + 1.0)
        g_lo = mi.ScalarPoint3f(og.lo.tolist())
        cell = float(og.cell)
        nx, ny, nz = og.dims
        g_max = mi.ScalarVector3f(float(nx - 1), float(ny - 1), float(nz - 1))
        occ = self._occ_buffer
        inv_d = dr.rcp(ray.d)
        taken = mi.Float(0.0)            # step_counts only: samples evaluated,
        iters = mi.Float(0.0)            # and loop iterations (evaluations + jumps)
        while dr.hint(march & (i < n), label="layered_flames_march_skip", max_iterations=-1):
            p = ray(t0 + (i + jitter) * dt)
            c = dr.clip(dr.floor((p - g_lo) * (1.0 / cell)), 0.0, g_max)
            idx = mi.UInt32(c[0]) + nx * (mi.UInt32(c[1]) + ny * mi.UInt32(c[2]))
            live = dr.gather(mi.Float, occ, idx, march) > 0.5
            if dr.hint(self.step_counts is not None, mode="scalar"):
                taken += dr.select(live, 1.0, 0.0)
                iters += 1.0
            if live:
                L, Lf, T, covered = self._step(self._point(p, th, emit, sig), dt, L, Lf, T, covered)
                i += 1.0
                i = dr.select(T < 1e-3, n, i)
            else:
                c_lo = g_lo + c * cell
                far = dr.select(ray.d > 0, c_lo + cell, c_lo)
                tx = dr.select(ray.d != 0, (far - ray.o) * inv_d, dr.inf)
                t_exit = dr.minimum(dr.minimum(tx[0], tx[1]), tx[2])
                i = dr.maximum(i + 1.0, dr.ceil((t_exit - t0) * inv_dt - jitter))
        if dr.hint(self.step_counts is not None, mode="scalar"):
            self.step_counts.taken = taken
            self.step_counts.iterations = iters
        return L, T, Lf, covered

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        """Mitsuba's ``render``, with the film accumulated per pixel where
        :func:`usdfire.render.film_accumulate.applies` (LLVM, a filter wider than the
        box: no atomic splat per sample; the same image to float round-off)."""
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        if self.pixel_film and film_accumulate.applies(sensor, develop, len(self.aov_names())):
            img = film_accumulate.render_by_pixels(self, scene, sensor, int(seed), int(spp))
            if evaluate:
                dr.eval(img)
            return img
        return mi.SamplingIntegrator.render(self, scene, sensor, seed, spp, develop, evaluate)

    def aov_names(self):
        """With ``aovs``: the channels of :data:`AOV_CHANNELS` (fire RGB, albedo
        RGB, normal XYZ, depth × hit, alpha, hit), in that order."""
        return list(AOV_CHANNELS) if self.aovs else []

    def to_string(self):
        return (f"LayeredFlamesIntegrator[step={self.step}, max_steps={self.max_steps}, "
                f"cooling={self.cooling}]")


mi.register_integrator("layered_flames", lambda props: LayeredFlamesIntegrator(props))
