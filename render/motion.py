"""Motion blur: the times a frame's shutter samples, and flames between time samples.

``--motion-blur S`` opens the shutter for S frames centred on the frame
(S in (0, 4]; 0.5 is a 180° film shutter). The frame is rendered as
``N`` time slices t_j = t + S ((j + ½)/N − ½), each with spp/N samples, and
their films are averaged (an accumulation-buffer shutter with stratified
time; :func:`shutter_times`). At each slice the scene is read at the
fractional time code, so USD interpolates animated transforms and points
linearly between their time samples, and the char of burning meshes (a
function of the front's arrival time) advances continuously.

Flames are born and die every frame, so their ``BasisCurves`` change
topology between time samples and USD would hold the earlier sample instead
of interpolating. :func:`blend_flames` matches the flames of the two
bracketing samples by ``primvars:fire:id`` and interpolates each one's
points and width; a flame present on one side only is kept on the side
nearer in time (it is born or dies in between). Which two samples bracket a
time is the stage's business (:func:`usdfire.render_stage.flames_between`).
"""
from __future__ import annotations

import numpy as np

from usdfire.render.field import FlameSkeletons

MAX_SHUTTER = 4.0      #: longest shutter, frames
MAX_SLICES = 8         #: most time slices per frame


def shutter_times(time: float, shutter: float, spp: int) -> list[tuple[float, int]]:
    """(time code, spp) of each slice for a shutter of ``shutter`` frames
    (0 = one slice at ``time``); the spp add up to ``spp``."""
    if not (0.0 <= shutter <= MAX_SHUTTER) or not np.isfinite(shutter):
        raise ValueError(f"--motion-blur must be a shutter in [0, {MAX_SHUTTER}] frames, got {shutter}")
    if shutter == 0.0 or spp < 2:
        return [(float(time), int(spp))]
    n = int(min(MAX_SLICES, spp))
    base, extra = divmod(int(spp), n)
    return [(float(time) + shutter * ((j + 0.5) / n - 0.5), base + (1 if j < extra else 0))
            for j in range(n)]


def _curves(fl: FlameSkeletons):
    off = fl.offsets
    return [(off[i], fl.counts[i]) for i in range(len(fl))]


def blend_flames(a: FlameSkeletons, b: FlameSkeletons, w: float) -> FlameSkeletons:
    """Flames at weight ``w`` in [0, 1] between frame ``a`` (w = 0) and ``b`` (w = 1).

    Matched by ``ids`` when both frames have unique, non-negative ids, else by
    index when the vertex counts agree curve for curve; a matched pair with
    the same vertex count is interpolated linearly (points, width), anything
    else is taken from the nearer frame."""
    near, far = (a, b) if w < 0.5 else (b, a)

    def ok_ids(f):
        return f.ids is not None and len(f) and np.all(f.ids >= 0) and len(np.unique(f.ids)) == len(f)

    if ok_ids(a) and ok_ids(b):
        ib = {int(k): i for i, k in enumerate(b.ids)}
        pairs = [(i, ib.get(int(k))) for i, k in enumerate(a.ids)]
        seen = set(int(x) for x in a.ids)
        born = [i for i, k in enumerate(b.ids) if int(k) not in seen]
    elif len(a) == len(b) and np.array_equal(a.counts, b.counts):
        pairs = [(i, i) for i in range(len(a))]
        born = []
    else:
        return near
    ca, cb = _curves(a), _curves(b)
    pts, cnt, wid, ids = [], [], [], []
    wa = a.widths if a.widths is not None else np.zeros(len(a))
    wb = b.widths if b.widths is not None else np.zeros(len(b))
    for i, j in pairs:
        oa, na = ca[i]
        if j is not None and cb[j][1] == na:
            ob = cb[j][0]
            pts.append((1 - w) * a.points[oa:oa + na] + w * b.points[ob:ob + na])
            wid.append((1 - w) * wa[i] + w * wb[j])
        elif j is None and w < 0.5:           # dies before the next sample
            pts.append(a.points[oa:oa + na]); wid.append(wa[i])
        elif j is not None:                    # topology changed: nearer sample
            src, k = (a, i) if w < 0.5 else (b, j)
            o, m = (ca if src is a else cb)[k]
            pts.append(src.points[o:o + m]); wid.append((wa if src is a else wb)[k]); na = m
        else:
            continue
        cnt.append(na)
        ids.append(-1 if a.ids is None else int(a.ids[i]))
    if w >= 0.5:                               # born after the previous sample
        for j in born:
            ob, nb = cb[j]
            pts.append(b.points[ob:ob + nb]); wid.append(wb[j]); cnt.append(nb); ids.append(int(b.ids[j]))
    if not pts:
        return FlameSkeletons(np.zeros((0, 3)), np.zeros(0, np.int64))
    return FlameSkeletons(np.concatenate(pts), np.array(cnt, np.int64), widths=np.array(wid, float),
                          ids=np.array(ids, np.int64))
