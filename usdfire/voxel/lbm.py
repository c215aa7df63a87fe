"""D3Q19 BGK lattice Boltzmann wind, stream + collide fused in one Dr.Jit kernel.

Scheme (lattice units: spacing 1, time step 1, c_s² = 1/3):

* **pull** streaming with two lattices: the new population at x in direction q
  is the post-collision value that left x − e_q one step earlier; the kernel
  then collides at x and writes the post-collision populations to the second
  lattice. Stored values are post-collision.
* BGK collision with relaxation time ``tau`` (ν = (τ − ½)/3, τ > ½) and Guo's
  forcing: the source term (1 − 1/2τ) w_q [3(e_q − u) + 9 (e_q·u) e_q]·F. Keep
  |u| ≲ 0.1. Two equilibria (``LatticeConfig.equilibrium``):

  - ``"incompressible"`` (default; He & Luo 1997, J. Stat. Phys. 88):
    f_eq = w (ρ + 3 e·u + 4.5 (e·u)² − 1.5 u²) with u = Σ f e + F/2 (ρ₀ = 1).
    The low-Mach wind this solver is for is incompressible; this model drops
    the O(Ma²) compressibility error of the standard one and needs no 1/ρ
    (in bench_voxel its speed is within the run-to-run noise of the other);
  - ``"compressible"``: the standard
    f_eq = w ρ (1 + 3 e·u + 4.5 (e·u)² − 1.5 u²) with u = (Σ f e + F/2)/ρ.
* **half-way bounce-back** for solid cells and wall faces: if x − e_q is a wall,
  f_q(x) = f*_{q̄}(x) + 6 w_q ρ₀ (e_q·u_w) (ρ₀ = 1; u_w = 0 for solids). The wall
  sits half a cell beyond the last fluid cell.
* domain faces (``"-x", "+x", "-y", ...``), one mode each: ``periodic``,
  ``wall`` (bounce-back, optionally moving with ``wall_velocity``), ``inlet``
  (populations entering from the face are the equilibrium at ρ = 1, u = inlet
  velocity) and ``outflow`` (zero gradient: the pull source is clamped into the
  domain).

Cells are flattened in numpy C order, ``flat = (i·ny + j)·nz + k``, so numpy
``(nx, ny, nz)`` arrays map one to one. The lattice stores 19 float32 arrays of
N cells; one step reads 19 and writes 19 populations (152 B per cell update)
plus a 4-byte link mask and, with forcing, a 4-byte force scale. Populations
are stored shifted by their weights (g_q = f_q − w_q), which keeps float32
round-off of the near-equilibrium deviations small (Skordos' trick).

Solid cells hold the rest equilibrium (f_q = w_q), so a cell that burns away and
becomes fluid starts as still air.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfire.backend import Float, UInt32, dr, from_numpy

#: D3Q19 velocities: rest, 6 faces, 12 edges; opposite pairs are adjacent.
E = np.array([
    [0, 0, 0],
    [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1],
    [1, 1, 0], [-1, -1, 0], [1, -1, 0], [-1, 1, 0],
    [1, 0, 1], [-1, 0, -1], [1, 0, -1], [-1, 0, 1],
    [0, 1, 1], [0, -1, -1], [0, 1, -1], [0, -1, 1],
], dtype=np.int64)
W = np.array([1 / 3] + [1 / 18] * 6 + [1 / 36] * 12)
OPP = np.array([0] + [q + 1 if q % 2 == 1 else q - 1 for q in range(1, 19)])
Q = 19
FACES = ("-x", "+x", "-y", "+y", "-z", "+z")
MODES = ("periodic", "wall", "inlet", "outflow")
SOLID_BIT = 1 << 19


EQUILIBRIA = ("incompressible", "compressible")


def equilibrium(rho: np.ndarray, u: np.ndarray, model: str = "incompressible") -> np.ndarray:
    """Second-order equilibrium, numpy: rho (...,), u (..., 3) -> (19, ...).

    ``model`` is one of :data:`EQUILIBRIA`: ``"compressible"`` is
    w ρ (1 + 3 e·u + 4.5 (e·u)² − 1.5 u²), ``"incompressible"`` (He & Luo) is
    w (ρ + 3 e·u + 4.5 (e·u)² − 1.5 u²). Both have Σ f = ρ; the first has
    Σ f e = ρu, the second Σ f e = u.
    """
    if model not in EQUILIBRIA:
        raise ValueError(f"LBM equilibrium {model!r}: expected one of {EQUILIBRIA}")
    eu = np.einsum("qa,...a->q...", E.astype(float), u)
    uu = np.sum(u * u, axis=-1)
    w = W.reshape((Q,) + (1,) * np.ndim(rho))
    if model == "incompressible":
        return w * (rho + 3 * eu + 4.5 * eu ** 2 - 1.5 * uu)
    return w * rho * (1 + 3 * eu + 4.5 * eu ** 2 - 1.5 * uu)


def _tree_sum(terms: list):
    """Pairwise sum (depth log2 n instead of n): the collision waits on this chain."""
    while len(terms) > 1:
        terms = [terms[i] + terms[i + 1] if i + 1 < len(terms) else terms[i]
                 for i in range(0, len(terms), 2)]
    return terms[0]


def _face_of(axis: int, sign: int) -> str:
    return ("-" if sign < 0 else "+") + "xyz"[axis]


def link_mask(solid: np.ndarray, faces: dict[str, str]) -> np.ndarray:
    """Per-cell uint32: bit q set when the pull source x − e_q is a wall; bit 19: x solid.

    A source is a wall when it is a solid cell or lies beyond a ``wall`` face.
    Sources beyond ``periodic`` faces wrap; beyond ``inlet``/``outflow`` faces
    they are handled in the kernel (not walls). (nx, ny, nz) bool -> uint32.
    """
    solid = np.asarray(solid, dtype=bool)
    shape = solid.shape
    mask = np.zeros(shape, dtype=np.uint32)
    idx = np.indices(shape)
    for q in range(1, Q):
        src = [idx[a] - E[q, a] for a in range(3)]
        wall = np.zeros(shape, dtype=bool)
        for a in range(3):
            lo, hi = src[a] < 0, src[a] >= shape[a]
            mode_lo, mode_hi = faces[_face_of(a, -1)], faces[_face_of(a, +1)]
            if mode_lo == "wall":
                wall |= lo
            if mode_hi == "wall":
                wall |= hi
            if mode_lo == "periodic":
                src[a] = np.where(lo, src[a] + shape[a], src[a])
            if mode_hi == "periodic":
                src[a] = np.where(hi, src[a] - shape[a], src[a])
            src[a] = np.clip(src[a], 0, shape[a] - 1)
        wall |= solid[src[0], src[1], src[2]]
        mask |= (wall.astype(np.uint32) << np.uint32(q))
    mask |= solid.astype(np.uint32) * np.uint32(SOLID_BIT)
    return mask


@dataclass
class LatticeConfig:
    """Static lattice set-up (changing any of it re-traces the kernel).

    ``faces`` maps each of ``FACES`` to one of ``MODES`` (default all periodic).
    ``wall_velocity`` maps wall faces to a lattice velocity (moving lid).
    ``forcing``: apply a body force F(x) = force_scale(x) · force_vector.
    ``equilibrium``: one of :data:`EQUILIBRIA` (see the module docstring).
    """

    shape: tuple[int, int, int]
    tau: float = 0.6
    faces: dict[str, str] = field(default_factory=lambda: {f: "periodic" for f in FACES})
    wall_velocity: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    forcing: bool = False
    equilibrium: str = "incompressible"

    def __post_init__(self) -> None:
        self.shape = tuple(int(s) for s in self.shape)
        self.tau = float(self.tau)
        if len(self.shape) != 3 or min(self.shape) < 1:
            raise ValueError(f"LBM shape must be three positive sizes, got {self.shape}")
        if not self.tau > 0.5:
            raise ValueError(f"LBM tau must be > 0.5 (nu = (tau - 1/2)/3 > 0), got {self.tau}")
        if self.equilibrium not in EQUILIBRIA:
            raise ValueError(f"LBM equilibrium {self.equilibrium!r}: expected one of {EQUILIBRIA}")
        for f in FACES:
            self.faces.setdefault(f, "periodic")
        for f, m in self.faces.items():
            if f not in FACES or m not in MODES:
                raise ValueError(f"LBM face {f!r} = {m!r}: faces are {FACES}, modes {MODES}")
        for a in range(3):
            lo, hi = self.faces[_face_of(a, -1)], self.faces[_face_of(a, 1)]
            if (lo == "periodic") != (hi == "periodic"):
                raise ValueError(f"LBM faces -{'xyz'[a]}/+{'xyz'[a]}: periodic must be on both "
                                 f"sides, got {lo!r}/{hi!r}")

    @property
    def nu(self) -> float:
        """Kinematic viscosity in lattice units, (τ − ½)/3."""
        return (self.tau - 0.5) / 3.0


def _make_step(cfg: LatticeConfig):
    """Build the fused stream-collide function for one static configuration."""
    nx, ny, nz = cfg.shape
    n = nx * ny * nz
    inv_tau = 1.0 / cfg.tau
    src_coef = 1.0 - 0.5 / cfg.tau
    faces = cfg.faces
    incompressible = cfg.equilibrium == "incompressible"
    wallv = {f: np.asarray(v, float) for f, v in cfg.wall_velocity.items()}
    dims = (nx, ny, nz)
    w = [float(x) for x in W]      # Python floats: a numpy scalar times a Dr.Jit array
    opp = [int(x) for x in OPP]    # would pull the array back to the host

    def step(f, links, feq_in, fscale, fvec):
        idx = dr.arange(UInt32, n)
        k = idx % nz
        j = (idx // nz) % ny
        i = idx // (ny * nz)
        coord = (i, j, k)
        strides = (ny * nz, nz, 1)
        pulled = []
        movings = [None]
        for q in range(Q):
            if q == 0:
                pulled.append(Float(f[0]))
                continue
            e = E[q]
            # flat pull source x − e_q, corrected per axis where x sits on the face
            # the source lies beyond: + e·dims·stride wraps (periodic), + e·stride
            # clamps back into the domain (outflow copies; wall/inlet override below)
            sidx = idx - UInt32(int(e @ np.array(strides)) % (1 << 32))
            inlet = None
            moving = None
            for a in range(3):
                if e[a] == 0:
                    continue
                side = -1 if e[a] > 0 else 1          # the face the source lies beyond
                at_edge = (coord[a] == 0) if e[a] > 0 else (coord[a] == dims[a] - 1)
                mode = faces[_face_of(a, side)]
                corr = int(e[a]) * strides[a] * (dims[a] if mode == "periodic" else 1)
                sidx = sidx + dr.select(at_edge, UInt32(corr % (1 << 32)), UInt32(0))
                if mode == "inlet":
                    inlet = at_edge if inlet is None else (inlet | at_edge)
                elif mode == "wall" and _face_of(a, side) in wallv:
                    corr = 6.0 * w[q] * float(E[q] @ wallv[_face_of(a, side)])
                    if corr != 0.0:
                        term = dr.select(at_edge, Float(corr), Float(0.0))
                        moving = term if moving is None else moving + term
            val = dr.gather(Float, f[q], sidx)
            if inlet is not None:
                val = dr.select(inlet, feq_in[q], val)   # f_eq(1, u_in) − w, from the host
            movings.append(moving)
            pulled.append(val)

        def bounce_back(links, fs, *vals):
            solid = (links & UInt32(SOLID_BIT)) != UInt32(0)
            res = [dr.select(solid, zero, vals[0])]
            for q in range(1, Q):
                bb = (links & UInt32(1 << q)) != UInt32(0)
                back = f[opp[q]]
                if movings[q] is not None:
                    back = back + movings[q]
                res.append(dr.select(solid, zero, dr.select(bb, back, vals[q])))
            if cfg.forcing:
                fs = dr.select(solid, zero, fs)
            return (links, fs, *res)

        # Most cells have no wall link and are not solid: a symbolic if lets
        # packets of such cells skip the 18 loads of f*_q̄(x) and the selects
        # (bit-identical to selecting everywhere). Solid cells leave it with all
        # populations and the force 0, so the collision below writes exactly 0
        # (the rest equilibrium) for them without a select per population.
        zero = Float(0.0)
        fs = fscale if cfg.forcing else zero
        links, fs, *pulled = dr.if_stmt(args=(links, fs, *pulled), cond=links != UInt32(0),
                                        true_fn=bounce_back, false_fn=lambda *args: args)

        # moments from opposite pairs (q, q+1): sums give rho, differences momentum
        psum = {q: pulled[q] + pulled[q + 1] for q in range(1, Q, 2)}
        pdif = {q: pulled[q] - pulled[q + 1] for q in range(1, Q, 2)}
        # Every output waits on all 19 gathers, and while a 16-cell packet's
        # collision waits, the core issues few gathers of the next one: the
        # kernel is bound by that chain's latency more than by its arithmetic.
        # Pairwise sums shorten the chain from 10 adds to 4 (kernel time −6 to
        # −9 % against sequential sums, same data, alternating launches).
        drho = _tree_sum([pulled[0]] + [psum[q] for q in range(1, Q, 2)])
        mom = []
        for a in range(3):
            pos = _tree_sum([pdif[q] for q in range(1, Q, 2) if E[q, a] > 0])
            neg = [pdif[q] for q in range(1, Q, 2) if E[q, a] < 0]
            mom.append(pos - _tree_sum(neg) if neg else pos)
        mx, my, mz = mom
        rho = 1.0 + drho
        if cfg.forcing:
            fx, fy, fz = fs * fvec[0], fs * fvec[1], fs * fvec[2]
            mx, my, mz = dr.fma(fx, 0.5, mx), dr.fma(fy, 0.5, my), dr.fma(fz, 0.5, mz)
        if incompressible:
            ux, uy, uz = mx, my, mz          # ρ₀ = 1
        else:
            inv_rho = dr.rcp(rho)
            ux, uy, uz = mx * inv_rho, my * inv_rho, mz * inv_rho
        uvec = (ux, uy, uz)
        uu = dr.fma(ux, ux, dr.fma(uy, uy, uz * uz))
        # f*_q − w_q = (1 − 1/τ) g_q + w_q [ (drho + ρ' (3 eu + 4.5 eu² − 1.5 uu))/τ
        #              + (1 − 1/2τ)(3 (e − u)·F + 9 eu eF) ], ρ' = ρ (compressible) or
        # 1 (incompressible); q and q̄ share all but the sign of eu and eF, so each
        # pair takes one symmetric and one odd part, with w_q and 1/τ folded into
        # per-direction constants. The part without eu is the same for every
        # direction of one weight class.
        base = dr.fma(uu if incompressible else rho * uu, -1.5, drho)
        keep = 1.0 - inv_tau
        if cfg.forcing:
            uF = dr.fma(ux, fx, dr.fma(uy, fy, uz * fz))
            fv = (fx, fy, fz)
            base_f = dr.fma(uF, -3.0 * src_coef * cfg.tau, base)     # (base − 3τ src uF)
        else:
            base_f = base
        class_part = {wq: base_f * (wq * inv_tau) for wq in sorted(set(w))}
        out = [None] * Q
        out[0] = dr.fma(pulled[0], keep, class_part[w[0]])
        for q in range(1, Q, 2):
            e = E[q]
            eu = None
            eF = None
            for a in range(3):
                if e[a]:
                    eu = (uvec[a] if e[a] > 0 else -uvec[a]) if eu is None else \
                        (eu + uvec[a] if e[a] > 0 else eu - uvec[a])
                    if cfg.forcing:
                        eF = (fv[a] if e[a] > 0 else -fv[a]) if eF is None else \
                            (eF + fv[a] if e[a] > 0 else eF - fv[a])
            rho_eu = eu if incompressible else rho * eu
            sym = dr.fma(rho_eu * eu, 4.5 * w[q] * inv_tau, class_part[w[q]])   # even in e
            odd = rho_eu * (3.0 * w[q] * inv_tau)                               # odd in e
            if cfg.forcing:
                sym = dr.fma(eu * eF, 9.0 * src_coef * w[q], sym)
                odd = dr.fma(eF, 3.0 * src_coef * w[q], odd)
            out[q] = dr.fma(pulled[q], keep, sym + odd)
            out[q + 1] = dr.fma(pulled[q + 1], keep, sym - odd)
        return out

    return step


def _moments_fn(cfg: LatticeConfig):
    """ρ and u = (Σ f* e − F/2)/ρ (incompressible: no /ρ) from stored populations.

    0 velocity in solid cells; one kernel.
    """

    def moments(f, links, fscale, fvec):
        rho = 1.0 + f[0]
        for q in range(1, Q):
            rho = rho + f[q]
        m = [Float(0.0), Float(0.0), Float(0.0)]
        for q in range(1, Q):
            for a in range(3):
                if E[q, a]:
                    m[a] = m[a] + f[q] if E[q, a] > 0 else m[a] - f[q]
        if cfg.forcing:
            m = [m[a] - 0.5 * fscale * fvec[a] for a in range(3)]
        solid = (links & UInt32(SOLID_BIT)) != UInt32(0)
        if cfg.equilibrium == "incompressible":
            u = [dr.select(solid, Float(0.0), m[a]) for a in range(3)]
        else:
            inv = dr.rcp(rho)
            u = [dr.select(solid, Float(0.0), m[a] * inv) for a in range(3)]
        out = [rho] + u
        dr.eval(out)
        return out

    return moments


class Lattice:
    """A D3Q19 lattice with two population buffers and a frozen fused kernel.

    >>> lat = Lattice(LatticeConfig((32, 32, 1), tau=0.6))
    >>> lat.step(100); rho, u = lat.macroscopic()

    Velocities and forces are in lattice units (cells per step, cells/step²).
    """

    def __init__(self, cfg: LatticeConfig, solid: np.ndarray | None = None,
                 rho0: np.ndarray | None = None, u0: np.ndarray | None = None) -> None:
        self.cfg = cfg
        self.n = int(np.prod(cfg.shape))
        self.inlet_velocity = np.zeros(3)
        self.force_vector = np.zeros(3)
        self._fscale = dr.opaque(Float, 1.0, self.n) if cfg.forcing else dr.opaque(Float, 0.0)
        self.solid = np.zeros(cfg.shape, bool) if solid is None else np.asarray(solid, bool).copy()
        self._links = from_numpy(UInt32, link_mask(self.solid, cfg.faces))
        rho0 = np.ones(cfg.shape) if rho0 is None else rho0
        u0 = np.zeros(cfg.shape + (3,)) if u0 is None else u0
        feq = equilibrium(np.asarray(rho0, float), np.asarray(u0, float), cfg.equilibrium)
        feq[:, self.solid] = W[:, None]
        # stored shifted, g_q = f_q − w_q: float32 then resolves small deviations
        self.f = [from_numpy(Float, feq[q] - W[q]) for q in range(Q)]
        dr.eval(self.f)
        self._step = dr.freeze(_make_step(cfg))
        self._moments = None
        self.steps_done = 0

    # -- state changes ----------------------------------------------------
    def set_solid(self, solid: np.ndarray) -> None:
        """Replace the solid mask; cells turning fluid start at rest (ρ = 1, u = 0)."""
        solid = np.asarray(solid, bool)
        if solid.shape != self.cfg.shape:
            raise ValueError(f"solid mask shape {solid.shape} != lattice {self.cfg.shape}")
        if np.array_equal(solid, self.solid):
            return
        self.solid = solid.copy()
        self._links = from_numpy(UInt32, link_mask(self.solid, self.cfg.faces))

    def set_force_scale(self, scale: np.ndarray) -> None:
        """Per-cell force multiplier s(x): F(x) = s(x) · force_vector (needs ``forcing``)."""
        if not self.cfg.forcing:
            raise ValueError("LatticeConfig.forcing is False: no body force to scale")
        self._fscale = from_numpy(Float, scale)

    # -- stepping -----------------------------------------------------------
    def step(self, count: int = 1) -> None:
        """Advance ``count`` lattice time steps (one fused kernel launch each)."""
        # inlet equilibrium f_eq(ρ = 1, u_in) − w per direction, once on the host
        u = np.asarray(self.inlet_velocity, float)
        eu = E.astype(float) @ u
        feq = W * (3.0 * eu + 4.5 * eu * eu - 1.5 * float(u @ u))
        feq_in = [dr.opaque(Float, float(np.float32(v))) for v in feq]
        fvec = [dr.opaque(Float, float(c)) for c in self.force_vector]
        for _ in range(int(count)):
            self.f = self._step(self.f, self._links, feq_in, self._fscale, fvec)
            dr.eval(self.f)
        self.steps_done += int(count)

    # -- read-back ----------------------------------------------------------
    def macroscopic(self) -> tuple[np.ndarray, np.ndarray]:
        """Density (nx,ny,nz) and velocity (nx,ny,nz,3) from the stored populations.

        The stored populations are post-collision: collision keeps ρ and, with
        Guo's source, turns the momentum into Σ f* e = ρu + F/2, so the velocity
        used in the last step is u = (Σ f* e − F/2)/ρ (with ρ → 1 for the
        incompressible equilibrium, whose momentum is u + F/2).
        """
        if self._moments is None:
            self._moments = dr.freeze(_moments_fn(self.cfg))
        fvec = [dr.opaque(Float, float(c)) for c in self.force_vector]
        rho, ux, uy, uz = self._moments(self.f, self._links, self._fscale, fvec)
        rho = np.asarray(rho, dtype=np.float64).reshape(self.cfg.shape)
        u = np.stack([np.asarray(c, dtype=np.float64) for c in (ux, uy, uz)], axis=-1)
        u = u.reshape(self.cfg.shape + (3,))
        return rho, u
