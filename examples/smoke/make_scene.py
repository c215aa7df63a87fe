"""Builds the smoke example: the burning sphere with the stable-fluids solver on.

    python examples/smoke/make_scene.py      # writes scene.usda here

``scene.usda`` sublayers the burning-sphere scene and only switches the fluid
solver on over a 40×56×40 grid (fitted to the sphere with headroom above), for
the first 72 frames: heat and smoke from the flames rise as a plume.
"""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from examples.common import fire_layer_over  # noqa: E402
from pxr import Gf  # noqa: E402


def main() -> None:
    scene = HERE / "scene.usda"
    layer, stage = fire_layer_over(scene, HERE.parent / "sphere" / "scene.usda")
    layer.endTimeCode = 72
    sim = stage.OverridePrim("/World/Fire")
    sim.GetAttribute("fire:endTime").Set(72.0)
    sim.GetAttribute("fire:fluid:enabled").Set(True)
    sim.GetAttribute("fire:fluid:resolution").Set(Gf.Vec3i(40, 56, 40))
    layer.Save()
    print(f"wrote {scene}")


if __name__ == "__main__":
    main()
