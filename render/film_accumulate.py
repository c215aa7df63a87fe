"""Film accumulation per pixel instead of per sample (LLVM backend).

Mitsuba's ``ImageBlock.put`` splats every sample through the reconstruction
filter into each pixel of its footprint: with the default Gaussian (σ = 0.5
px, radius 2 px) that is 5 × 5 pixels × (RGB, weight, AOVs) packet
reductions and atomic adds per sample. On the CPU that splat cost about a
sixth of the bench frame (960×540, 64 spp), as much as all the camera rays'
intersections.

The samples of one pixel are neighbours in the wavefront (sample index
``p · spp + k``), so the same sums can be formed without any atomic add:

1. the integrator's samples are traced and their values (RGB, alpha, AOVs)
   and film positions stored, one pass of at most :data:`PASS_FLOATS`
   floats at a time (with the sums of steps 2-3, :data:`BAND_FLOATS`, about
   1.3 GiB of working memory at most besides the film);
2. one lane per *source* pixel q loops over its samples s and accumulates,
   for each footprint offset (i, j) ∈ [0, 2n]², Σ_s w(x_s) w(y_s) v_s in
   registers, w(x) = the film filter evaluated at the target pixel's centre
   minus the sample's position, exactly the weights ``ImageBlock.put``
   gives (n = ⌈radius − ½⌉, every non-zero weight of a sample in q lands on
   q − n … q + n);
3. one lane per *target* pixel t gathers the sums of the sources
   t + n − (i, j) inside the film. Steps 2-3 go by bands of rows (each band's
   sources: its rows and n more on each side), so the sums of a 4K frame
   with AOVs never sit in memory at once.

The result is the film's weighted sums of every channel (the weight channel
included), which Mitsuba's own ``Film.develop`` divides and formats; the
image equals ``ImageBlock.put``'s to float round-off (sums in another
order). Samples outside the film are not drawn and targets outside it are
dropped, as Mitsuba's film does without ``sample_border``.

:func:`applies` says when this path is taken (LLVM JIT variant, RGB film,
a filter other than the box, no ``sample_border``); the box filter, whose
splat is one pixel, and the CUDA backend, whose atomics are cheap, keep
Mitsuba's own ``render``.
"""
from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

#: floats one pass may store per sample set (values + film positions): 2^28 = 1 GiB
PASS_FLOATS = 1 << 28

#: floats the per-source-pixel sums of one band of rows may take: 2^26 = 256 MiB (the
#: Gaussian's 25 offsets × 4 channels fit 960×540 in one band; 1080p with AOVs takes ~14)
BAND_FLOATS = 1 << 26

#: most running sums a source-pixel lane keeps ((2n+1)² footprint offsets × channels):
#: the Gaussian's 25 offsets × (RGBA, weight, 12 AOVs) = 425 fit; a wider filter with
#: many AOVs keeps Mitsuba's splat rather than compile a loop of a thousand variables
LANE_SUMS = 512


def reach(rfilter) -> int:
    """n = ⌈radius − ½⌉: a sample in pixel q weighs on pixels q − n … q + n (per axis)."""
    return max(int(math.ceil(rfilter.radius() - 0.5)), 0)


def lane_sums(rfilter, n_channels: int) -> int:
    """Running sums per source pixel for ``rfilter`` and ``n_channels`` film channels."""
    return (2 * reach(rfilter) + 1) ** 2 * n_channels


def film_channels(film, n_aovs: int) -> int:
    """Channels of ``film``'s storage: R, G, B, [A], W, then ``n_aovs`` AOVs."""
    return 3 + int(mi.has_flag(film.flags(), mi.FilmFlags.Alpha)) + 1 + int(n_aovs)


def applies(sensor, develop: bool, n_aovs: int = 0) -> bool:
    """True where :func:`render_by_pixels` replaces Mitsuba's ``render`` for ``sensor``
    and an integrator with ``n_aovs`` AOV channels."""
    film = sensor.film()
    variant = mi.variant() or ""
    n_channels = film_channels(film, n_aovs)
    return (bool(develop) and variant.startswith("llvm_") and variant.endswith("_rgb")
            and not film.rfilter().is_box_filter() and not film.sample_border()
            and not mi.has_flag(film.flags(), mi.FilmFlags.Special)
            and lane_sums(film.rfilter(), n_channels) <= LANE_SUMS)


def pass_spp(spp: int, n_pixels: int, n_floats: int) -> int:
    """The largest divisor of ``spp`` whose pass stores at most :data:`PASS_FLOATS`
    floats (``n_floats`` per sample); at least 1."""
    for k in range(1, spp + 1):
        if spp % k == 0 and (spp // k) * n_pixels * n_floats <= PASS_FLOATS:
            return spp // k
    return 1


def _trace_pass(integrator, scene, sensor, sampler, spp_pass: int, spp_total: int, has_alpha: bool):
    """One pass of camera samples as Mitsuba's ``SamplingIntegrator.render_sample``
    draws them → (per-sample values of the film's channels R, G, B, [A], W, AOVs, with
    None for the weight W = 1; film x; film y)."""
    film = sensor.film()
    size = film.crop_size()
    offset = film.crop_offset()
    idx = dr.arange(mi.UInt32, int(size[0]) * int(size[1]) * spp_pass)
    log_spp = dr.log2i(spp_pass)
    if (1 << log_spp) == spp_pass:
        idx >>= dr.opaque(mi.UInt32, log_spp)
    else:
        idx //= dr.opaque(mi.UInt32, spp_pass)
    py = idx // int(size[0])
    px = idx - py * int(size[0])
    pos = mi.Vector2f(mi.Float(px) + int(offset[0]), mi.Float(py) + int(offset[1]))
    sample_pos = pos + sampler.next_2d()
    scale = 1.0 / mi.ScalarVector2f(size)
    adjusted = dr.fma(sample_pos, scale, -mi.ScalarVector2f(offset) * scale)
    aperture = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    time = mi.Float(sensor.shutter_open())
    if sensor.shutter_open_time() > 0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    ray, ray_weight = sensor.sample_ray_differential(time, 0.0, adjusted, aperture)
    if ray.has_differentials:
        ray.scale_differential(dr.rsqrt(float(spp_total)))
    L, valid, aovs = integrator.sample(scene, sampler, ray, None, mi.Bool(True))
    rgb = ray_weight * L
    values = [rgb[0], rgb[1], rgb[2]]
    if has_alpha:
        values.append(dr.select(valid, 1.0, 0.0))
    values.append(None)                  # the weight channel: 1 for every sample
    values += list(aovs)
    return values, sample_pos[0], sample_pos[1]


def band_rows(width: int, height: int, n: int, n_channels: int) -> int:
    """Target rows per band: its source rows (2n more) keep at most :data:`BAND_FLOATS` sums."""
    per_row = width * (2 * n + 1) ** 2 * n_channels
    return int(min(height, max(1, BAND_FLOATS // per_row - 2 * n)))


def _source_sums(values, x, y, width: int, rows: tuple[int, int], spp_pass: int, rfilter, n: int, offset):
    """Step 2: per source pixel q of film rows [r0, r1), Σ_s w_i(x_s) w_j(y_s) v_s for the
    (2n+1)² offsets and each channel (v = 1 where ``values`` holds None): a list of arrays
    over those pixels, entry (j·K + i)·C + c for offset (i, j) and channel c."""
    K = 2 * n + 1
    C = len(values)
    q = rows[0] * width + dr.arange(mi.UInt32, (rows[1] - rows[0]) * width)
    qy = q // width
    qx = q - qy * width
    # centre of footprint column i of a sample in q: q − n + i + ½ (film coordinates)
    cx0 = mi.Float(qx) + (int(offset[0]) - n + 0.5)
    cy0 = mi.Float(qy) + (int(offset[1]) - n + 0.5)
    base = q * spp_pass

    def body(k, *acc):
        s = base + k
        sx = dr.gather(mi.Float, x, s)
        sy = dr.gather(mi.Float, y, s)
        wx = [rfilter.eval(cx0 + i - sx) for i in range(K)]
        wy = [rfilter.eval(cy0 + j - sy) for j in range(K)]
        v = [mi.Float(1.0) if a is None else dr.gather(mi.Float, a, s) for a in values]
        out = list(acc)
        for j in range(K):
            for i in range(K):
                w = wy[j] * wx[i]
                for c in range(C):
                    m = (j * K + i) * C + c
                    out[m] = dr.fma(w, v[c], out[m])
        return (k + 1, *out)

    state = (mi.UInt32(0),) + tuple(mi.Float(0.0) for _ in range(K * K * C))
    state = dr.while_loop(state, lambda k, *acc: k < spp_pass, body, label="film_accumulate_sources")
    return list(state[1:])


def _target_sums(sums, width: int, height: int, n: int, C: int, rows: tuple[int, int],
                 source_row0: int, total):
    """Step 3: per target pixel t of film rows [r0, r1), Σ_{i,j} sums[i, j][t + n − (i, j)]
    over sources inside the film (``sums`` from :func:`_source_sums` starting at row
    ``source_row0``), added to ``total`` in the film's (H, W, C) layout."""
    K = 2 * n + 1
    t = rows[0] * width + dr.arange(mi.UInt32, (rows[1] - rows[0]) * width)
    ty = mi.Int32(t // width)
    tx = mi.Int32(t) - ty * width
    out = [mi.Float(0.0) for _ in range(C)]
    for j in range(K):
        sy = ty + (n - j)
        for i in range(K):
            sx = tx + (n - i)
            inside = (sx >= 0) & (sx < width) & (sy >= 0) & (sy < height)
            src = mi.UInt32(dr.select(inside, (sy - source_row0) * width + sx, 0))
            for c in range(C):
                out[c] += dr.gather(mi.Float, sums[(j * K + i) * C + c], src, inside)
    for c in range(C):      # each (pixel, channel) once per call: no conflicts
        dr.scatter_add(total, out[c], t * C + c, mode=dr.ReduceMode.NoConflicts)


def render_by_pixels(integrator, scene, sensor, seed: int = 0, spp: int = 0):
    """``integrator.render`` for a film where :func:`applies` holds: the developed
    image tensor (H, W, channels) of ``Film.develop``, as Mitsuba's ``render`` gives it."""
    film = sensor.film()
    sampler = sensor.sampler().clone()
    if spp:
        sampler.set_sample_count(int(spp))
    spp = int(sampler.sample_count())
    size = film.crop_size()
    width, height = int(size[0]), int(size[1])
    n_pixels = width * height
    aov_names = list(integrator.aov_names())
    film.prepare(aov_names)
    has_alpha = mi.has_flag(film.flags(), mi.FilmFlags.Alpha)
    C = film_channels(film, len(aov_names))
    rfilter = film.rfilter()
    n = reach(rfilter)
    per_pass = pass_spp(spp, n_pixels, C - 1 + 2)     # stored: all but W, and x, y
    if n_pixels * per_pass >= 2 ** 32:
        raise ValueError(f"{width}x{height} pixels x {per_pass} samples exceed 2^32 samples per pass")
    sampler.set_samples_per_wavefront(per_pass)
    sampler.seed(int(seed), n_pixels * per_pass)
    band = band_rows(width, height, n, C)
    total = dr.zeros(mi.Float, n_pixels * C)
    for p in range(spp // per_pass):
        values, x, y = _trace_pass(integrator, scene, sensor, sampler, per_pass, spp, has_alpha)
        dr.eval([a for a in values if a is not None], x, y)
        for r0 in range(0, height, band):
            r1 = min(height, r0 + band)
            src = (max(0, r0 - n), min(height, r1 + n))
            sums = _source_sums(values, x, y, width, src, per_pass, rfilter, n, film.crop_offset())
            dr.eval(sums)
            _target_sums(sums, width, height, n, C, (r0, r1), src[0], total)
            dr.eval(total)
            del sums
        del values, x, y
        if p + 1 < spp // per_pass:
            sampler.advance()
            sampler.schedule_state()
    block = mi.ImageBlock(mi.TensorXf(total, (height, width, C)), film.crop_offset())
    film.put_block(block)
    return film.develop()
