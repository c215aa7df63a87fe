"""The burning table (Zhao et al. 2003, Fig. 1): a wooden top and legs around a metal frame.

    .venv/bin/python -m examples.table.table [--frames 48] [--out examples/table/out]

Builds dense density grids (wood, metal; 2 cm voxels, Z up, metres), runs
usdfire.voxel.pipeline.simulate with a 1 m/s wind along +x into a MemorySink,
and writes a quick preview of a few frames: remaining material
(render.splat.material_volume, shaded with a headlight from its density
gradient) plus the flame particles splatted in coloured layers
(render.splat.splat_particles), by a plain emission-absorption march along the
view axis in numpy. The full render of the stage version goes through the
Mitsuba integrator: ``python -m examples.run examples/table``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.ndimage import rotate

from usdfire.model import (FuelVolume, Ignition, MemorySink, Settings, SimInputs, StageInfo,
                           WindBasis)
from usdfire.solver_params import voxel_params
from usdfire.voxel.pipeline import simulate

H = 0.02                      # voxel size, m
SIZE = (0.8, 0.5, 0.56)       # table extent x, y, z (m)


def _box(idx, lo, hi, ramp=2.0):
    d = np.full(idx.shape[1:], np.inf)
    for a in range(3):
        d = np.minimum(d, np.minimum(idx[a] - lo[a], hi[a] - idx[a]))
    return np.clip(0.5 + d / (ramp * H), 0, 1)


def table_grids():
    """(wood, metal) float32 densities in [0, 1] (surface at 0.5) and index_to_world."""
    n = tuple(int(round(s / H)) + 5 for s in SIZE)
    idx = np.indices(n).astype(float) * H - 2 * H       # world coords of voxel centres
    X, Y, Z = SIZE
    top = _box(idx, (0, 0, Z - 0.08), (X, Y, Z))
    legs = [_box(idx, (x0, y0, 0), (x0 + 0.08, y0 + 0.08, Z)) for x0 in (0.02, X - 0.1)
            for y0 in (0.02, Y - 0.1)]
    wood = np.maximum.reduce([top] + legs)
    # metal: rods 2 cm thick inside the legs and a rectangular frame inside the top
    zc = Z - 0.05
    rods = [_box(idx, (x0 + 0.03, y0 + 0.03, 0.0), (x0 + 0.05, y0 + 0.05, zc + 0.01), 1.0)
            for x0 in (0.02, X - 0.1) for y0 in (0.02, Y - 0.1)]
    frame = [_box(idx, (0.05, 0.05, zc - 0.01), (X - 0.05, 0.07, zc + 0.01), 1.0),
             _box(idx, (0.05, Y - 0.07, zc - 0.01), (X - 0.05, Y - 0.05, zc + 0.01), 1.0),
             _box(idx, (0.05, 0.05, zc - 0.01), (0.07, Y - 0.05, zc + 0.01), 1.0),
             _box(idx, (X - 0.07, 0.05, zc - 0.01), (X - 0.05, Y - 0.05, zc + 0.01), 1.0)]
    metal = np.maximum.reduce(rods + frame)
    wood = np.where(metal > 0.05, 0.0, wood)
    m = np.eye(4)
    m[:3, :3] *= H
    m[:3, 3] = -2 * H
    return wood.astype(np.float32), metal.astype(np.float32), m


def table_inputs(frames: int = 48, fps: float = 24.0) -> SimInputs:
    wood, metal, m = table_grids()
    vols = [FuelVolume("/World/Table/Wood", "Wood", wood, m, 0.5, burn_duration=1.2,
                       fuel_density=1.0, oxygen=1.0),
            FuelVolume("/World/Table/Metal", "Metal", metal, m, 0.5, burn_duration=4.0,
                       fuel_density=1.0, oxygen=1.0, combustible=False)]
    seeds = np.array([[0.1, 0.1, SIZE[2] + 0.05], [0.06, 0.06, 0.3]])
    ign = Ignition("/World/Ignite", "/World/Table/Wood", seeds, seeds, np.full(2, -1), 1 / fps)
    wind = WindBasis("/World/Wind", "uniform", np.zeros(3), np.array([1.0, 0, 0]),
                     np.array([0.0]), np.array([1.0]), 0.0, 1.0)
    st = StageInfo("", "World", "Z", 1.0, fps, 1, frames)
    se = Settings("/World/Fire", 1, frames, fps, seed=7, spread_speed=0.25,
                  flames_lifetime=0.5)
    return SimInputs(stage=st, settings=se, volumes=vols, ignitions=[ign], winds=[wind])


def render(sink: MemorySink, inputs: SimInputs, code: float, tilt: float = 25.0) -> np.ndarray:
    """(H, W, 3) linear RGB: view along +y, tilted ``tilt`` degrees down."""
    from usdfire.render.splat import material_volume, splat_particles
    from usdfire.output_names import burn_path

    wood = sink.get("volume", burn_path("/World/Table/Wood"))[code]["grids"]["density"]
    metal = sink.get("volume", burn_path("/World/Table/Metal"))[code]["grids"]["density"]
    part = sink.get("points", "Particles")[code]
    h, org = wood.voxel_size, wood.origin
    fl = splat_particles(part["points"], 3 * part["widths"], part["primvars"]["fire:temperature"],
                         org, h, wood.data.shape, intensity=2.0, extinction=0.5)
    layers = []
    for g, alb in ((wood.data, (0.55, 0.35, 0.18)), (metal.data, (0.55, 0.58, 0.62))):
        v = material_volume(g, org, h, albedo=alb, density_scale=60.0)
        n = -np.stack(np.gradient(g), -1)
        n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-6)
        light = np.array([0.3, -0.8, 0.6]) / np.linalg.norm([0.3, -0.8, 0.6])
        shade = 0.25 + 0.75 * np.clip(n @ light, 0, 1)
        layers.append((v.sigma_t, v.sigma_t[..., None] * shade[..., None] * v.albedo))
    sigma = fl.sigma_t + layers[0][0] + layers[1][0]
    emis = fl.emission + layers[0][1] + layers[1][1]

    def rot(a):
        return rotate(a, tilt, axes=(1, 2), reshape=True, order=1, mode="constant")

    sigma = np.clip(rot(sigma), 0, None)
    emis = np.stack([np.clip(rot(emis[..., c]), 0, None) for c in range(3)], -1)
    tau = np.cumsum(sigma * h, axis=1)                  # march along +y (into the screen)
    T = np.exp(-(tau - sigma * h))
    img = np.sum(T[..., None] * emis * h, axis=1)       # (x, z, 3)
    img = np.transpose(img, (1, 0, 2))[::-1]            # rows = z (up), cols = x
    return img


def save_png(path: Path, img: np.ndarray) -> None:
    import mitsuba as mi

    from usdfire.backend import MITSUBA_VARIANT

    mi.set_variant(MITSUBA_VARIANT)
    up = np.repeat(np.repeat(img, 4, axis=0), 4, axis=1)
    srgb = np.clip(up / (1 + up), 0, 1) ** (1 / 2.2)     # Reinhard + gamma
    mi.util.write_bitmap(str(path), (srgb * 255).astype(np.uint8), write_async=False)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--out", default="examples/table/out")
    ap.add_argument("--headless", action="store_true", help="simulate only")
    a = ap.parse_args()
    inp = table_inputs(a.frames)
    sink = MemorySink()
    res = simulate(inp, voxel_params(inp.settings, padding=4), sink)
    print("front points per frame", res.front_counts)
    print("particles per frame", res.particle_counts)
    if not a.headless:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        codes = list(inp.clock.codes)
        for c in codes[:: max(1, len(codes) // 4)] + [codes[-1]]:
            save_png(out / f"table_{int(c):03d}.png", render(sink, inp, c))
            print("wrote", out / f"table_{int(c):03d}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
