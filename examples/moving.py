"""Fire on moving fuels: the carried torch and the bending skinned arm, simulated and rendered.

    python -m examples.moving [--out out] [--spp 16]

Composes the two scenes of ``tests/moving_scenes.py`` (plain pxr: a torch on an
animated carrier along a quarter arc, and a UsdSkel two-joint arm bending 90
degrees) into ``out/moving/<name>/scene.usda``, then checks, simulates and
renders frames 6, 12, 18 and 24 of each with :mod:`examples.run`, which writes
``out/moving/<name>/contact_sheet.png`` (the images in ``examples/images/``
``torch_contact_sheet.png`` and ``arm_contact_sheet.png``). Run from the
repository root.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from examples import run

SCENES = ("torch", "arm")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import moving_scenes

    root = Path(args.out) / "moving"
    for name in SCENES:
        folder = root / "scenes" / name
        getattr(moving_scenes, name)(folder / "scene.usda")
        if run.main([str(folder), "--out", str(root), "--frames", "6:24:6",
                     "--resolution", "480x320", "--spp", str(args.spp)]) != 0:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
