"""Dr.Jit kernel for the hot loop: n wind evaluations building every skeleton.

:func:`skeletons_dr` computes exactly what
:func:`usdfire.flames.skeleton.build_skeletons` computes with
:func:`usdfire.fields.wind.flame_wind` (same formulas, same order), fused into
one Dr.Jit kernel over all flames: a symbolic loop over the n segments
(``@dr.syntax``), every wind basis inlined, the turbulence modes a nested
symbolic loop gathering from small mode arrays, and time and b_i(t) opaque
scalars, so the compiled kernel is reused from frame to frame. Lanes are **float64**, so the result agrees with the numpy
reference to round-off (~1e-14 relative) and tests written against closed
forms hold for both. With a collider (:mod:`usdfire.flames.collide`) each
segment is slid out of the fuel by the same trilinear φ and ∇φ, gathered
from the grid (8 corners per pass).

Backend from :mod:`usdfire.backend` (LLVM on CPU, CUDA where present).
"""
from __future__ import annotations

import numpy as np

from usdfire.backend import Float64, Int, dr, from_numpy
from usdfire.fields import wind as windmod
from usdfire.flames.collide import SLIDE_PASSES

V3 = tuple  # (Float64, Float64, Float64)


def _dot(a: V3, b) -> Float64:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _falloff(basis, x: V3):
    if basis.radius <= 0.0:
        return None
    o = [float(c) for c in basis.origin]
    d2 = ((x[0] - o[0]) ** 2 + (x[1] - o[1]) ** 2 + (x[2] - o[2]) ** 2) / basis.radius ** 2
    f = dr.clip(1.0 - d2, 0.0, 1.0)
    return f * f


def _uniform(basis, x, t):
    d = [float(c) for c in basis.direction]
    z = dr.zeros(Float64, dr.width(x[0]))
    return (z + d[0], z + d[1], z + d[2])


def _vortex(basis, x, t):
    a = [float(c) for c in basis.direction]
    o = [float(c) for c in basis.origin]
    rel = (x[0] - o[0], x[1] - o[1], x[2] - o[2])
    ra = _dot(rel, a)
    rad = (rel[0] - ra * a[0], rel[1] - ra * a[1], rel[2] - ra * a[2])
    r2 = _dot(rad, rad)
    r = dr.sqrt(r2)
    core = basis.radius if basis.radius > 0 else 1.0
    tan = (a[1] * rad[2] - a[2] * rad[1], a[2] * rad[0] - a[0] * rad[2], a[0] * rad[1] - a[1] * rad[0])
    scale = dr.select(r < core, 1.0 / core, dr.select(r > 0, core / dr.maximum(r2, 1e-60), 0.0))
    return (tan[0] * scale, tan[1] * scale, tan[2] * scale)


def _radial(basis, x, t):
    o = [float(c) for c in basis.origin]
    rel = (x[0] - o[0], x[1] - o[1], x[2] - o[2])
    n = dr.sqrt(_dot(rel, rel))
    inv = dr.select(n > 0, 1.0 / dr.maximum(n, 1e-300), 0.0)
    return (rel[0] * inv, rel[1] * inv, rel[2] * inv)


class _Modes:
    """Turbulence modes of one basis as Float64 arrays, gathered inside the kernel."""

    def __init__(self, basis):
        k, e, omega, phase = windmod.turbulence_modes(basis)
        self.count = int(k.shape[0])
        self.k = [from_numpy(Float64, k[:, a]) for a in range(3)]
        self.e = [from_numpy(Float64, e[:, a]) for a in range(3)]
        self.omega = from_numpy(Float64, omega)
        self.phase = from_numpy(Float64, phase)


_MODE_CACHE: dict[tuple, _Modes] = {}


def _modes(basis) -> _Modes:
    key = (basis.path, int(basis.seed), float(basis.frequency),
           float(np.max(np.abs(basis.speed_values))) if basis.speed_values.size else 0.0)
    if key not in _MODE_CACHE:
        _MODE_CACHE[key] = _Modes(basis)
    return _MODE_CACHE[key]


@dr.syntax
def _turbulence_sum(md: _Modes, rx: Float64, ry: Float64, rz: Float64, t):
    vx = dr.zeros(Float64, dr.width(rx))
    vy = dr.zeros(Float64, dr.width(rx))
    vz = dr.zeros(Float64, dr.width(rx))
    m = dr.zeros(Int, dr.width(rx))
    while dr.hint(m < md.count, label="turbulence_modes"):
        c = dr.cos(rx * dr.gather(Float64, md.k[0], m) + ry * dr.gather(Float64, md.k[1], m)
                   + rz * dr.gather(Float64, md.k[2], m)
                   + dr.gather(Float64, md.phase, m) - dr.gather(Float64, md.omega, m) * t)
        vx = dr.fma(c, dr.gather(Float64, md.e[0], m), vx)
        vy = dr.fma(c, dr.gather(Float64, md.e[1], m), vy)
        vz = dr.fma(c, dr.gather(Float64, md.e[2], m), vz)
        m += 1
    return vx, vy, vz


def _turbulence(basis, x, t):
    o = [float(c) for c in basis.origin]
    return _turbulence_sum(_modes(basis), x[0] - o[0], x[1] - o[1], x[2] - o[2], t)


class _FieldData:
    """A vec3 grid flattened into a Float64 array for gathers (cached per basis)."""

    def __init__(self, basis):
        g = np.asarray(basis.grid, dtype=np.float64)
        self.n = np.array(g.shape[:3])
        self.flat = from_numpy(Float64, g)
        self.inv = np.linalg.inv(np.asarray(basis.grid_index_to_world, dtype=np.float64))


_FIELD_CACHE: dict[int, tuple[object, _FieldData]] = {}


def _field(basis, x, t):
    windmod.field(basis, np.zeros((0, 3)), 0.0)        # same validation as the numpy path
    key = id(basis)
    if key not in _FIELD_CACHE or _FIELD_CACHE[key][0] is not basis.grid:
        _FIELD_CACHE[key] = (basis.grid, _FieldData(basis))
    fd = _FIELD_CACHE[key][1]
    inv, n = fd.inv, fd.n
    ijk = [x[0] * float(inv[a, 0]) + x[1] * float(inv[a, 1]) + x[2] * float(inv[a, 2]) + float(inv[a, 3])
           for a in range(3)]
    inside = None
    i0, i1, f = [], [], []
    for a in range(3):
        ok = (ijk[a] >= -0.5) & (ijk[a] <= float(n[a]) - 0.5)
        inside = ok if inside is None else inside & ok
        c = dr.clip(ijk[a], 0.0, float(n[a] - 1))
        lo = dr.minimum(dr.floor(c), float(max(n[a] - 2, 0)))
        f.append(c - lo)
        li = Int(lo)
        i0.append(li)
        i1.append(dr.minimum(li + 1, int(n[a] - 1)))
    sy, sx = int(n[2]), int(n[1] * n[2])
    out = [dr.zeros(Float64, dr.width(x[0])) for _ in range(3)]
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = ((f[0] if dx else 1.0 - f[0]) * (f[1] if dy else 1.0 - f[1])
                     * (f[2] if dz else 1.0 - f[2]))
                idx = ((i1[0] if dx else i0[0]) * sx + (i1[1] if dy else i0[1]) * sy
                       + (i1[2] if dz else i0[2])) * 3
                for a in range(3):
                    out[a] = dr.fma(w, dr.gather(Float64, fd.flat, idx + a), out[a])
    return tuple(dr.select(inside, o, 0.0) for o in out)


_TYPES = {"uniform": _uniform, "vortex": _vortex, "radial": _radial,
          "turbulence": _turbulence, "field": _field}


def flame_wind_dr(inputs, x: V3, t, strengths: list, buoyancy: float) -> V3:
    """Dr.Jit V(x, t) = Σ b_i falloff_i V_i + buoyancy·up (cf. wind.flame_wind)."""
    v = [dr.zeros(Float64, dr.width(x[0])) for _ in range(3)]
    for basis, b in zip(inputs.winds, strengths):
        vi = windmod.basis_function(basis, _TYPES)(basis, x, t)
        s = b
        fo = _falloff(basis, x)
        if fo is not None:
            s = fo * b
        for a in range(3):
            v[a] = dr.fma(vi[a], s, v[a])
    if buoyancy:
        up = windmod.up_direction(inputs.gravity) * float(buoyancy)
        v = [v[a] + float(up[a]) for a in range(3)]
    return tuple(v)


class _ColliderData:
    """A :class:`usdfire.flames.collide.Collider` as Dr.Jit arrays and constants."""

    def __init__(self, col) -> None:
        self.phi = from_numpy(Float64, col.phi)
        self.shape = tuple(int(n) for n in col.phi.shape)
        self.origin = [float(c) for c in col.origin]
        self.h = float(col.h)
        self.margin = float(col.margin)


def _push_out(cd: _ColliderData, s: V3) -> V3:
    """:meth:`usdfire.flames.collide.Collider.push_out` on Dr.Jit lanes (same formulas)."""
    nx, ny, nz = cd.shape
    dims = (nx, ny, nz)
    u = [(s[a] - cd.origin[a]) / cd.h for a in range(3)]
    on = (u[0] >= 0) & (u[0] <= nx - 1) & (u[1] >= 0) & (u[1] <= ny - 1) & \
        (u[2] >= 0) & (u[2] <= nz - 1)
    i0 = [Int(dr.clip(dr.floor(u[a]), 0, dims[a] - 2)) for a in range(3)]
    f = [dr.clip(u[a] - Float64(i0[a]), 0.0, 1.0) for a in range(3)]
    val = Float64(0.0)
    grad = [Float64(0.0), Float64(0.0), Float64(0.0)]
    for c in range(8):
        o = ((c >> 2) & 1, (c >> 1) & 1, c & 1)
        wa = [f[a] if o[a] else 1.0 - f[a] for a in range(3)]
        da = [1.0 if o[a] else -1.0 for a in range(3)]
        idx = ((i0[0] + o[0]) * ny + (i0[1] + o[1])) * nz + (i0[2] + o[2])
        v = dr.gather(Float64, cd.phi, idx)
        val += wa[0] * wa[1] * wa[2] * v
        grad[0] += da[0] * wa[1] * wa[2] * v
        grad[1] += wa[0] * da[1] * wa[2] * v
        grad[2] += wa[0] * wa[1] * da[2] * v
    grad = [g / cd.h for g in grad]
    gn = dr.sqrt(grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2])
    hit = on & (val < 0.0) & (gn > 1e-12)
    k = dr.select(hit, (cd.margin - val) / dr.select(hit, gn, 1.0), 0.0)
    return tuple(s[a] + k * grad[a] for a in range(3))


def _slide(cd: _ColliderData, prev: V3, new: V3, step) -> V3:
    """:meth:`usdfire.flames.collide.Collider.slide` on Dr.Jit lanes."""
    for _ in range(SLIDE_PASSES):
        p = _push_out(cd, new)
        d = [p[a] - prev[a] for a in range(3)]
        dn = dr.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        ok = dn > 1e-12
        k = step / dr.select(ok, dn, 1.0)
        new = tuple(dr.select(ok, prev[a] + k * d[a], p[a]) for a in range(3))
    return new


@dr.syntax
def _chain(inputs, rx, ry, rz, step, segments: int, t, strengths, buoyancy: float, fb, cd):
    """Symbolic loop over the n segments; writes particle i of flame j at j·(n+1)+i."""
    n_f = dr.width(rx)
    stride = segments + 1
    px = dr.zeros(Float64, n_f * stride)
    py = dr.zeros(Float64, n_f * stride)
    pz = dr.zeros(Float64, n_f * stride)
    base = dr.arange(Int, n_f) * stride
    dr.scatter(px, rx, base)
    dr.scatter(py, ry, base)
    dr.scatter(pz, rz, base)
    sx, sy, sz = Float64(rx), Float64(ry), Float64(rz)
    i = dr.ones(Int, n_f)
    while dr.hint(i <= segments, label="flame_segments"):
        vx, vy, vz = flame_wind_dr(inputs, (sx, sy, sz), t, strengths, buoyancy)
        speed = dr.sqrt(vx * vx + vy * vy + vz * vz)
        ok = speed > 1e-12
        inv = step / dr.select(ok, speed, 1.0)
        nx_ = sx + dr.select(ok, vx * inv, step * fb[0])
        ny_ = sy + dr.select(ok, vy * inv, step * fb[1])
        nz_ = sz + dr.select(ok, vz * inv, step * fb[2])
        if cd is not None:                       # static: traced once per collider
            nx_, ny_, nz_ = _slide(cd, (sx, sy, sz), (nx_, ny_, nz_), step)
        sx, sy, sz = nx_, ny_, nz_
        dr.scatter(px, sx, base + i)
        dr.scatter(py, sy, base + i)
        dr.scatter(pz, sz, base + i)
        i += 1
    return px, py, pz


def skeletons_dr(inputs, roots: np.ndarray, lengths: np.ndarray, segments: int, t: float,
                 buoyancy: float, fallback: np.ndarray, collider=None) -> np.ndarray:
    """(N, n+1, 3) skeletons s_i = s_{i−1} + (l/n)·V̂(s_{i−1}, t), root first (stage units).

    Same contract as :func:`usdfire.flames.skeleton.build_skeletons` with the
    flame wind of ``inputs`` (user winds + ``buoyancy`` stage units/s along −g),
    and the same ``collider`` (or None).
    """
    roots = np.asarray(roots, dtype=np.float64).reshape(-1, 3)
    n_f = roots.shape[0]
    if n_f == 0:
        return np.zeros((0, segments + 1, 3))
    tt = dr.opaque(Float64, float(t))
    strengths = [dr.opaque(Float64, float(w.strength(t))) for w in inputs.winds]
    step = from_numpy(Float64, np.asarray(lengths, dtype=np.float64) / segments)
    fb = [float(c) for c in fallback]
    r = [from_numpy(Float64, roots[:, a]) for a in range(3)]
    cd = None
    if collider is not None:                      # its arrays, once per collider
        if collider.dr_data is None:
            collider.dr_data = _ColliderData(collider)
        cd = collider.dr_data
    px, py, pz = _chain(inputs, r[0], r[1], r[2], step, int(segments), tt, strengths,
                        float(buoyancy), fb, cd)
    dr.eval(px, py, pz)
    return np.stack([np.asarray(px), np.asarray(py), np.asarray(pz)], axis=1).reshape(n_f, segments + 1, 3)
