"""Plot fire fronts over a mesh as a PNG (top view, numpy rasteriser, no plotting library).

    .venv/bin/python examples/fronts_plot.py [--out fronts.png] [--frames 8]

Runs :func:`usdfire.surface.pipeline.simulate` on a bumpy plane with two seeds
and a uniform wind along +x, then draws the mesh shaded by arrival time (dark =
early, light = late, grey = never reached) and the fronts of several frames in
alternating colours. ``plot(result, path)`` works for any SurfaceResult viewed
down the z axis.
"""
from __future__ import annotations

import argparse
import struct
import sys
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from usdfire.model import (FuelMesh, Ignition, MemorySink, Settings, SimInputs,  # noqa: E402
                           StageInfo, WindBasis)
from usdfire.solver_params import surface_params  # noqa: E402
from usdfire.surface.pipeline import SurfaceResult, simulate  # noqa: E402


def write_png(path: str, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG (zlib + struct only)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    Path(path).write_bytes(png)


def plot(res: SurfaceResult, path: str, size: int = 800, every: int = 1) -> None:
    P = res.fuel.points
    lo, hi = P[:, :2].min(0), P[:, :2].max(0)
    scale = (size - 20) / float(np.max(hi - lo))
    def to_px(x):
        return (x[:, :2] - lo) * scale + 10
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    # shade each pixel by the arrival time of the nearest vertex (sampled grid)
    from scipy.spatial import cKDTree
    yy, xx = np.mgrid[0:size, 0:size]
    pix = np.c_[xx.ravel(), yy.ravel()].astype(float)
    inside = np.all((pix >= 10) & (pix <= 10 + (hi - lo) * scale), axis=1)
    _, nn = cKDTree(to_px(P)).query(pix[inside])
    a = res.arrival_time[nn]
    fin = np.isfinite(a)
    shade = np.full((inside.sum(), 3), 200.0)
    if fin.any():
        tn = (a[fin] - a[fin].min()) / max(np.ptp(a[fin]), 1e-12)
        shade[fin] = np.c_[90 + 150 * tn, 40 + 120 * tn, 30 + 60 * tn]
    img.reshape(-1, 3)[inside] = shade.astype(np.uint8)
    colors = [(255, 255, 0), (0, 200, 255)]
    for k, fr in enumerate(res.fronts[::every]):
        if not len(fr.counts):
            continue
        col = colors[k % 2]
        start = 0
        for c in fr.counts:
            q = to_px(fr.points[start:start + c])
            start += c
            q2 = np.roll(q, -1, axis=0)
            for t in np.linspace(0, 1, 12):                 # dense samples along each segment
                s = q + t * (q2 - q)
                ix = np.clip(np.round(s).astype(int), 0, size - 1)
                for dx in (0, 1):
                    for dy in (0, 1):
                        img[np.clip(ix[:, 1] + dy, 0, size - 1), np.clip(ix[:, 0] + dx, 0, size - 1)] = col
    write_png(path, img[::-1])                              # y up


def demo_inputs(frames: int = 8) -> SimInputs:
    n = 60
    x = np.linspace(-1, 1, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    Z = 0.15 * np.sin(3 * X) * np.cos(2.5 * Y)
    P = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    dens = np.where((np.abs(X.ravel() - 0.35) < 0.05) & (Y.ravel() > -0.3), 0.0, 1.0)  # a firebreak
    fuel = FuelMesh("/World/Ground", "Ground", P, F, dens, np.ones(len(P)), 4.0)
    seeds = np.array([[-0.6, -0.3], [-0.3, 0.5]])
    vid = [int(np.argmin(np.linalg.norm(P[:, :2] - s, axis=1))) for s in seeds]
    fids = [int(np.nonzero((F == v).any(1))[0][0]) for v in vid]
    sp = np.array([P[F[f]].mean(0) for f in fids])
    ig = Ignition("/World/Ignite", "/World/Ground", sp, sp, np.array(fids), 0.0)
    fps = 0.25                                # one frame every 4 s
    st = Settings("/World/Fire", 0.0, frames - 1.0, fps, spread_speed=0.05)
    wind = WindBasis("/World/Wind", "uniform", np.zeros(3), np.array([1.0, 0, 0]),
                     np.array([0.0]), np.array([0.5]), 0.0, 1.0)
    stage = StageInfo("", "World", "Z", 1.0, fps, 0.0, frames - 1.0)
    return SimInputs(stage=stage, settings=st, fuels=[fuel], ignitions=[ig], winds=[wind])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="fronts.png")
    ap.add_argument("--frames", type=int, default=8)
    args = ap.parse_args(argv)
    inputs = demo_inputs(args.frames)
    res = simulate(inputs, surface_params(inputs.settings), MemorySink())["/World/Ground"]
    plot(res, args.out)
    print(f"wrote {args.out}: {len(res.fronts)} frames, "
          f"{int(np.isfinite(res.arrival_time).sum())}/{res.fuel.vertex_count} vertices reached")
    return 0


if __name__ == "__main__":
    sys.exit(main())
