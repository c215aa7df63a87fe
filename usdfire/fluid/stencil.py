"""Index arithmetic, boundary-aware fetches and trilinear sampling on the MAC grid.

Everything here builds Dr.Jit expressions (nothing is evaluated); the step
functions in the other modules call these and launch one kernel each.

Coordinates are *grid units*: ``X = (world - lo) / h``, so cell ``(i, j, k)``
spans ``[i, i+1] x [j, j+1] x [k, k+1]``. A "lattice" is ``None`` for
cell-centred samples (offset 0.5 on every axis) or the component ``c`` of a
face velocity (offset 0 on axis ``c``, 0.5 on the others); see
:mod:`usdfire.fluid.grid`.

Boundary rules of a fetch at integer sample coordinates (possibly one step
outside the stored range):

* periodic: wrap;
* fixed, a cell axis: clamp (zero normal gradient);
* fixed, the face axis of a velocity component: indices ``<= 0`` stay where
  they are for 0 (the stored wall face, kept at 0), index ``n`` (the upper
  wall) and ``-1`` read 0 — the normal velocity vanishes on the walls.
"""
from __future__ import annotations

from usdfire.backend import Array3f, Bool, Float, Int, UInt, dr
from usdfire.fluid.grid import FluidGrid


def offsets(lattice: int | None) -> tuple[float, float, float]:
    """Position of sample (0,0,0) of a lattice inside cell (0,0,0), grid units."""
    return tuple(0.0 if a == lattice else 0.5 for a in range(3))  # type: ignore[return-value]


def coords(g: FluidGrid) -> tuple[Int, Int, Int]:
    """Integer (i, j, k) of every sample, in storage order."""
    nx, ny, nz = g.shape
    idx = dr.arange(UInt, g.n)
    k = idx % nz
    t = idx // nz
    return Int(t // ny), Int(t % ny), Int(k)


def linear(g: FluidGrid, i: Int, j: Int, k: Int) -> UInt:
    """Storage index of in-range integer coordinates."""
    _, ny, nz = g.shape
    return UInt((i * ny + j) * nz + k)


def lattice_positions(g: FluidGrid, lattice: int | None) -> Array3f:
    """Grid-unit positions of every sample of a lattice."""
    i, j, k = coords(g)
    o = offsets(lattice)
    return Array3f(Float(i) + o[0], Float(j) + o[1], Float(k) + o[2])


def _fix_index(g: FluidGrid, a: int, i: Int, lattice: int | None) -> tuple[Int, Bool | None]:
    """Apply the boundary rule of axis ``a`` to integer coordinate ``i``."""
    n = g.shape[a]
    if g.periodic:
        return dr.select(i < 0, i + n, dr.select(i >= n, i - n, i)), None
    if a == lattice:
        valid = (i >= 0) & (i < n)
        return dr.clip(i, 0, n - 1), valid
    return dr.clip(i, 0, n - 1), None


def fetch(g: FluidGrid, field: Float, lattice: int | None, i: Int, j: Int, k: Int) -> Float:
    """``field[i, j, k]`` with the boundary rules above (one step out of range allowed)."""
    ii, vi = _fix_index(g, 0, i, lattice)
    jj, vj = _fix_index(g, 1, j, lattice)
    kk, vk = _fix_index(g, 2, k, lattice)
    valid = None
    for v in (vi, vj, vk):
        if v is not None:
            valid = v if valid is None else (valid & v)
    idx = linear(g, ii, jj, kk)
    if valid is None:
        return dr.gather(Float, field, idx)
    return dr.gather(Float, field, idx, valid)


def _clampf(x: Float, lo: float, hi: float) -> Float:
    """``dr.clip`` for floats as two compare/selects (NaN passes through, as with clip);
    cheaper than the IEEE minimum/maximum that ``dr.clip`` lowers to on the CPU."""
    return dr.select(x < lo, lo, dr.select(x > hi, hi, x))


def _axis_weights(g: FluidGrid, a: int, s: Float, lattice: int | None, exact_corners: bool = False):
    """Lower/upper integer coordinate, the fraction, and validity of the upper one.

    ``s`` is the lattice-local coordinate (grid units minus the lattice offset).
    With fixed walls and ``n >= 2`` the upper coordinate is always ``i0 + 1``
    (returned as the int ``1``: a constant offset from the lower one): the
    position is clamped to the sample range first (a NaN position lands on 0),
    so truncation is the floor and ``i0 <= n - 2`` (cell axis; the fraction
    reaches 1 at the last sample) or ``i0 <= n - 1`` (face axis, where
    ``i0 + 1 = n`` is the upper wall and reads 0 through the validity mask).
    ``exact_corners``: keep the upper coordinate clamped to the last sample
    instead (both corners are the sample actually interpolated, so the min/max
    that clamped MacCormack takes covers only values with weight).
    """
    n = g.shape[a]
    if g.periodic:
        s = s - n * dr.floor(s / n)
        i0 = dr.clip(Int(dr.floor(s)), 0, n - 1)   # clip: a NaN/Inf position never indexes out of range
        f = _clampf(s - Float(i0), 0.0, 1.0)
        i1 = dr.select(i0 + 1 >= n, 0, i0 + 1)
        return i0, i1, f, None
    face = a == lattice
    top = float(n) if face else float(n - 1)
    if n < 2 or exact_corners:
        s = _clampf(s, 0.0, top)
        i0 = dr.clip(Int(dr.floor(s)), 0, n - 1)   # clip: a NaN position never indexes out of range
        f = s - Float(i0)
        i1 = i0 + 1
        return i0, dr.minimum(i1, n - 1), f, (i1 < n) if face else None
    s = dr.select(s > 0.0, dr.select(s < top, s, top), 0.0)   # NaN fails both tests: 0
    i0 = dr.minimum(Int(s), n - 1 if face else n - 2)
    f = s - Float(i0)
    return i0, 1, f, (i0 < n - 1) if face else None


def _lerp(a: Float, b: Float, f: Float) -> Float:
    """(1 - f) a + f b as two fmas: exact at f = 0 and f = 1."""
    return dr.fma(f, b, dr.fma(-f, a, a))


def sample(g: FluidGrid, field: Float, lattice: int | None, X: Array3f,
           bounds: bool = False, local: bool = False):
    """Trilinear interpolation of a lattice field at grid-unit positions ``X``.

    Outside the box (fixed walls) the position is clamped onto the sample
    range, i.e. values are extended with zero gradient; the normal velocity on
    the wall faces is 0. With ``bounds=True`` also returns the min and max of
    the 8 corner values (for clamped MacCormack). ``local=True``: ``X`` is
    already lattice-local (the lattice offsets subtracted).

    The storage index of each corner is the sum of per-axis strided offsets
    computed once (with fixed walls: one base index plus a constant per
    corner); the interpolation is 7 fma lerps (k, then j, then i).
    """
    o = offsets(lattice)
    S = [X[a] if (local or o[a] == 0.0) else X[a] - o[a] for a in range(3)]
    ax = [_axis_weights(g, a, S[a], lattice, exact_corners=bounds) for a in range(3)]
    _, ny, nz = g.shape
    strides = (ny * nz, nz, 1)
    const = all(isinstance(ax[a][1], int) for a in range(3))
    if const:
        # upper corners at constant offsets: one base index, then one add per corner
        base = ax[0][0] * strides[0] + ax[1][0] * strides[1] + ax[2][0]
        offs = [(0, strides[a]) for a in range(3)]
    else:
        offs = []
        for a in range(3):
            i0, i1, _, _ = ax[a]
            i1 = i0 + i1 if isinstance(i1, int) else i1
            offs.append((i0, i1) if strides[a] == 1 else (i0 * strides[a], i1 * strides[a]))
    lo = hi = None
    vi = []
    for ci in range(2):
        vj = []
        for cj in range(2):
            oij = offs[0][ci] + offs[1][cj]
            vk = []
            for ck in range(2):
                idx = UInt(base + (oij + offs[2][ck]) if const else oij + offs[2][ck])
                masks = [ax[a][3] for a, c in ((0, ci), (1, cj), (2, ck)) if c and ax[a][3] is not None]
                if masks:
                    m = masks[0]
                    for mm in masks[1:]:
                        m = m & mm
                    v = dr.gather(Float, field, idx, m)
                else:
                    v = dr.gather(Float, field, idx)
                vk.append(v)
                if bounds:
                    lo = v if lo is None else dr.minimum(lo, v)
                    hi = v if hi is None else dr.maximum(hi, v)
            vj.append(_lerp(vk[0], vk[1], ax[2][2]))
        vi.append(_lerp(vj[0], vj[1], ax[1][2]))
    val = _lerp(vi[0], vi[1], ax[0][2])
    if bounds:
        return val, lo, hi
    return val


def velocity_at(g: FluidGrid, vel: tuple[Float, Float, Float], X: Array3f) -> Array3f:
    """Velocity (stage units / s) at arbitrary grid-unit positions (3 trilinear samples)."""
    return Array3f(*(sample(g, vel[c], c, X) for c in range(3)))


def velocity_on_lattice(g: FluidGrid, vel: tuple[Float, Float, Float],
                        lattice: int | None) -> Array3f:
    """Velocity at every sample of a lattice by the MAC averages (6 or 9 fetches).

    Cell centres: mean of the two faces on each axis. Faces of component c:
    the stored value for c, the mean of the 4 surrounding faces for the others.
    """
    i, j, k = coords(g)
    ijk = [i, j, k]
    out = []
    for d in range(3):
        if lattice == d:
            out.append(Float(vel[d]))
            continue
        if lattice is None:
            up = list(ijk)
            up[d] = ijk[d] + 1
            out.append(0.5 * (fetch(g, vel[d], d, *ijk) + fetch(g, vel[d], d, *up)))
            continue
        c = lattice
        acc = Float(0.0)
        for oc in (-1, 0):
            for od in (0, 1):
                q = list(ijk)
                q[c] = ijk[c] + oc
                q[d] = ijk[d] + od
                acc += fetch(g, vel[d], d, *q)
        out.append(0.25 * acc)
    return Array3f(*out)


def face_velocities(g: FluidGrid, vel: tuple[Float, Float, Float]):
    """A function ``c -> velocity_on_lattice(g, vel, c)`` for the face lattices of one kernel.

    Call it for c = 0, 1, 2 in the order the samples are built (that keeps
    the live ranges of the fetched values short inside the fused kernel);
    ``raw=True`` gives ``(sum, weight)`` per axis so a caller can fold the
    weight into its own fma.
    Same values and summation order, but the three lattices share their
    fetches: the stored value at the sample itself is a direct load, and each
    face of component d is gathered once although it enters the 4-face means
    of both other lattices (5 gathers per component instead of 8); the
    per-axis index terms (clamped / wrapped coordinate times stride, and the
    validity of the upper wall face) are computed once.
    """
    ijk = coords(g)
    _, ny, nz = g.shape
    strides = (ny * nz, nz, 1)
    terms: dict = {}

    def term(a: int, o: int, d: int):
        face = a == d and not g.periodic
        key = (a, o, face)
        if key not in terms:
            if o == 0:
                ii, v = ijk[a], None
            else:
                ii, v = _fix_index(g, a, ijk[a] + o, d)
            terms[key] = (ii * strides[a] if strides[a] != 1 else ii, v)
        return terms[key]

    cache: dict = {}

    def get(d: int, off: tuple[int, int, int]) -> Float:
        key = (d, off)
        if key not in cache:
            if not any(off):
                cache[key] = Float(vel[d])
            else:
                t = [term(a, off[a], d) for a in range(3)]
                idx = UInt(t[0][0] + t[1][0] + t[2][0])
                masks = [v for _, v in t if v is not None]
                if masks:
                    m = masks[0]
                    for mm in masks[1:]:
                        m = m & mm
                    cache[key] = dr.gather(Float, vel[d], idx, m)
                else:
                    cache[key] = dr.gather(Float, vel[d], idx)
        return cache[key]

    def lattice(c: int, raw: bool = False):
        comps = []
        for d in range(3):
            if d == c:
                comps.append((get(d, (0, 0, 0)), 1.0))
                continue
            vals = []
            for oc in (-1, 0):
                for od in (0, 1):
                    q = [0, 0, 0]
                    q[c] = oc
                    q[d] = od
                    vals.append(get(d, tuple(q)))
            comps.append((((vals[0] + vals[1]) + vals[2]) + vals[3], 0.25))
        if raw:
            return comps
        return Array3f(*(v if w == 1.0 else w * v for v, w in comps))

    return lattice


def wall_mask(g: FluidGrid, c: int) -> Bool | None:
    """True on the stored wall faces of component ``c`` (fixed boundary), else None."""
    if g.periodic:
        return None
    return coords(g)[c] == 0


def zero_walls(g: FluidGrid, u: Float, c: int) -> Float:
    """Normal velocity 0 on the walls (expression)."""
    m = wall_mask(g, c)
    return u if m is None else dr.select(m, 0.0, u)
