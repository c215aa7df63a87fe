"""The renderer reads the output contract by the same names and ratios the
simulation writes it with: nothing spelled twice."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from usdfire.render.field import FlameSkeletons
from usdfire.render.frame import reference_length
from usdfire.render.scene import FrameScene
from usdfire import tokens as T
from usdfire.flames import skeleton
from usdfire.model import Look

RENDER = Path(__file__).resolve().parents[2] / "render"


def _token_values() -> set[str]:
    vals = {v for k, v in vars(T).items() if k.isupper() and isinstance(v, str)}
    return vals | {v.removeprefix("primvars:") for v in vals}


def _literals(tree: ast.AST):
    """String constants of a module, leaving out docstrings and parameter defaults
    (display names such as a volume's default label)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            skip.add(id(node.value))
        if isinstance(node, ast.arguments):
            skip.update(id(d) for d in node.defaults + [d for d in node.kw_defaults if d is not None])
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            yield node


@pytest.mark.parametrize("path", sorted(RENDER.glob("*.py")), ids=lambda p: p.name)
def test_render_spells_no_schema_or_output_name_itself(path):
    tokens = _token_values()
    hits = [f"{path.name}:{n.lineno}: {n.value!r}" for n in _literals(ast.parse(path.read_text()))
            if n.value in tokens]
    assert hits == [], "use usdfire.tokens instead of literals"


def test_reference_width_without_widths_is_the_width_the_simulation_writes():
    rng = np.random.default_rng(3)
    segments, lengths = 4, rng.uniform(0.1, 0.5, size=7)
    pts = np.concatenate([np.stack([np.zeros(segments + 1), np.zeros(segments + 1),
                                    np.linspace(0.0, L, segments + 1)], axis=1) for L in lengths])
    flames = FlameSkeletons(points=pts, counts=np.full(len(lengths), segments + 1))
    fs = FrameScene(scene_dict={}, flames=flames, look=Look(), bounds=(np.zeros(3), np.ones(3)))
    root = skeleton.taper_widths(lengths, segments)[::segments + 1]       # what the sink gets
    assert reference_length(fs, None) == pytest.approx(float(np.median(root)), rel=1e-12)
