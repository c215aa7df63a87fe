"""Front points on a voxelized sphere: they stay on the isosurface and spread at s·t."""
import numpy as np

from usdfire.voxel import front as fr
from usdfire.fields.distance import compute_distance


def _sphere(n=40, r=0.3):
    h = 1.0 / n
    idx = np.indices((n, n, n)).astype(float)
    c = (n - 1) / 2
    R = np.sqrt(((idx - c) ** 2).sum(0)) * h
    dens = np.clip(0.5 + (r - R) / (3 * h), 0, 1)
    return dens, h, c, r


class _StillAirSphere:
    """Front points on the voxelized sphere of :func:`_sphere`, constant speed, no wind."""

    def __init__(self, seeds_of_centre_radius, s0: float):
        self.dens, self.h, self.c, self.r = _sphere()
        self.F = compute_distance(self.dens, 0.5, self.h, band=4 * self.h)
        shape = self.dens.shape
        self.t_ign = np.full(shape, np.inf)
        self.owner = np.full(shape, -1, np.int64)
        self.fuel = self.dens > 0
        self.surface = self.F.cls == 1
        self.front = fr.FrontPoints.empty()
        self.s0 = s0
        seeds = seeds_of_centre_radius(self.c, self.r / self.h)
        fr.ignite(self.front, self.F.D, self.h, seeds, 0.0, self.t_ign, self.owner, self.fuel)

    def step(self, dt: float, t: float) -> None:
        """One front step ending at time t (s): advance, fill holes, respawn, thin."""
        away = fr.away_from_burnt(np.isfinite(self.t_ign))
        fr.advance(self.front, self.F.D, self.h, dt, t, lambda p: np.zeros_like(p),
                   lambda p, d: np.full(p.shape[0], self.s0), self.t_ign, self.owner, self.fuel,
                   away, 1.0, 1.0)
        fr.fill_holes(self.t_ign, self.surface, self.fuel, t)
        fr.respawn(self.front, self.F.D, self.h, self.t_ign, self.surface, self.fuel, away)
        fr.thin(self.front)


def test_front_points_stay_on_isosurface_and_spread_geodesically():
    sim = _StillAirSphere(lambda c, rv: np.array([[c, c, c + rv + 0.3]]), s0=0.25)
    h, c, r, s0 = sim.h, sim.c, sim.r, sim.s0
    front, t_ign, surface = sim.front, sim.t_ign, sim.surface
    dt, t = 0.02, 0.0
    worst = 0.0
    for _ in range(40):
        t += dt
        sim.step(dt, t)
        rad = np.linalg.norm(front.pos - c, axis=1) * h
        worst = max(worst, np.abs(rad - r).max())
    # exact sphere |x| = r: every point within half a voxel of it (the brief's bound)
    assert worst < 0.5 * h
    # geodesic radius of the burnt cap ~ s t (docs/validation.md sphere case):
    # the angle from the seed of the farthest burnt surface voxel
    burnt = np.argwhere(np.isfinite(t_ign) & surface).astype(float) - c
    ang = np.arccos(np.clip(burnt[:, 2] / np.linalg.norm(burnt, axis=1), -1, 1))
    geo = ang.max() * r
    # tolerance: the seed starts as a ring of radius h and stamps a voxel
    # around it (measured s t + 1.9 h); the spacing/merge rules cost some speed
    assert 0.9 * s0 * t < geo < s0 * t + 2.5 * h
    # most front points sit at the rim of the burnt cap (a ring around the seed
    # axis); the rest are gap fillers respawned inside the cap
    ang_p = np.arccos(np.clip((front.pos[:, 2] - c) / np.linalg.norm(front.pos - c, axis=1), -1, 1))
    assert len(front) > 20
    assert np.mean(np.abs(ang_p * r - s0 * t) < 0.15 * s0 * t + 2 * h) > 0.75


def test_two_seeds_merge_and_points_die_where_fronts_meet():
    sim = _StillAirSphere(lambda c, rv: np.array([[c, c, c + rv], [c, c, c - rv]]), s0=0.25)
    c, r, s0 = sim.c, sim.r, sim.s0
    t_ign, surface = sim.t_ign, sim.surface
    t, dt = 0.0, 0.02
    counts = []
    for _ in range(160):                      # the caps meet at 1.9 s; run to 3.2 s
        t += dt
        sim.step(dt, t)
        counts.append(len(sim.front))
    # the two caps meet at the equator at t = (pi r / 2) / s0 = 1.9 s: the
    # surface is burnt (measured 99.2%: a few SNB voxels 0.6 h off the surface
    # are never nearest to a point nor surrounded enough to be filled, hence
    # 99%) and the merged fronts have died out (<20% left)
    assert np.mean(np.isfinite(t_ign[surface])) > 0.99
    assert max(counts) > 20 and counts[-1] < 0.2 * max(counts)
    # arrival time ~ geodesic distance to the nearer seed / s0
    vox = np.argwhere(surface).astype(float) - c
    ang = np.arccos(np.clip(np.abs(vox[:, 2]) / np.linalg.norm(vox, axis=1), -1, 1))
    expect = ang * r / s0
    got = t_ign[surface]
    fin = np.isfinite(got)
    expect, got = expect[fin], got[fin]
    assert np.median(np.abs(got - expect)) < 0.15 * expect.max()
