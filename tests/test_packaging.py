"""The package list in pyproject.toml is the tree: every folder of ``usdfire/`` with an
``__init__.py`` is listed, the renderer installs as ``usdfire.render`` from ``render/``,
and no top-level ``render`` package is installed."""
from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed_and_the_renderer_is_a_subpackage():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    tree = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "usdfire").rglob("__init__.py")}
    tree.add("usdfire.render")
    assert sorted(cfg["packages"]) == sorted(tree)
    assert cfg["package-dir"] == {"usdfire.render": "render"}
    assert (ROOT / "render" / "__init__.py").is_file()
    assert not any(p == "render" or p.startswith("render.") for p in cfg["packages"])


def test_the_installed_renderer_is_the_render_folder():
    import usdfire.render

    assert Path(usdfire.render.__file__).resolve() == (ROOT / "render" / "__init__.py").resolve()
