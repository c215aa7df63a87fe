"""Denoiser quality against samples per pixel: RMSE of the raw and the
denoised beauty against a 1024 spp render of the same frame (box filter, no
denoiser), burning sphere with 40 flames.

    .venv/bin/python -m bench.denoise_quality [--resolution 96x72]

Prints one row per spp: raw and denoised RMSE on linear values and on values
clipped to [0, 1] (what a display shows), and their ratio.
"""
from __future__ import annotations

import sys

import numpy as np


def run(res=(96, 72), spps=(1, 4, 16, 64), ref_spp=1024):
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "render"))
    import demo_stages as ds      # the render tests' synthetic stages
    from usdfire.render.frame import FrameOptions
    from usdfire.render_stage import render_layers

    st = ds.burning_sphere_stage(n_flames=40)
    ref = render_layers(st, 1.0, res, spp=ref_spp, seed=1000,
                        options=FrameOptions(aovs=True, rfilter="box")).rgb
    rows = []
    for spp in spps:
        lay = render_layers(st, 1.0, res, spp=spp, seed=spp,
                            options=FrameOptions(denoise=True, keep_raw=True))
        e = {}
        for name, img in (("raw", lay.raw), ("denoised", lay.rgb)):
            e[name] = float(np.sqrt(np.mean((img - ref) ** 2)))
            e[name + "_clip"] = float(np.sqrt(np.mean((np.clip(img, 0, 1) - np.clip(ref, 0, 1)) ** 2)))
        rows.append({"spp": spp, **e, "ratio": e["denoised"] / e["raw"],
                     "ratio_clip": e["denoised_clip"] / e["raw_clip"]})
    return rows


if __name__ == "__main__":
    res = (96, 72)
    if "--resolution" in sys.argv:
        res = tuple(int(v) for v in sys.argv[sys.argv.index("--resolution") + 1].split("x"))
    print(f"| spp | raw RMSE | denoised RMSE | ratio | raw RMSE [0,1] | denoised RMSE [0,1] | ratio |")
    print("|---|---|---|---|---|---|---|")
    for r in run(res):
        print(f"| {r['spp']} | {r['raw']:.4f} | {r['denoised']:.4f} | {r['ratio']:.2f} | "
              f"{r['raw_clip']:.4f} | {r['denoised_clip']:.4f} | {r['ratio_clip']:.2f} |", flush=True)
