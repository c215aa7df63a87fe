"""The project documents itself: the generated schema reference is current, it
covers every prim and property of the schema, and every cited document exists
inside the repository (a clone has nothing outside it)."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from pxr import Sdf

ROOT = Path(__file__).resolve().parent.parent
#: the text files a citation can hide in
SCANNED = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "Makefile", ROOT / "pyproject.toml",
           *[p for d in ("usdfire", "render", "bench", "tests", "examples", "docs", "scripts", "schema")
             for p in sorted((ROOT / d).rglob("*")) if p.suffix in (".py", ".md", ".usda", ".sh")]]


def _schema_docs():
    spec = importlib.util.spec_from_file_location("schema_docs", ROOT / "scripts" / "schema_docs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_schema_reference_is_regenerated_identically():
    text = _schema_docs().render()
    committed = (ROOT / "docs" / "schema.md").read_text()
    assert committed == text, "docs/schema.md is stale: run `make schema`"


def test_schema_reference_lists_every_prim_and_property():
    text = (ROOT / "docs" / "schema.md").read_text()
    layer = Sdf.Layer.FindOrOpen(str(ROOT / "schema" / "schema.usda"))
    classes = [p for p in layer.rootPrims if p.name != "GLOBAL"]
    assert len(classes) >= 4
    for prim in classes:
        assert f"## `{prim.name}`" in text
        for prop in prim.properties:
            assert f"| `{prop.name}` |" in text, f"{prim.name}.{prop.name} missing from docs/schema.md"


def test_no_citation_points_outside_the_repository():
    # spelled in pieces so that this file does not cite them itself
    outside = ["../" + "shared", "shared" + "/design"] + [n + ".md" for n in
                                                        ("SCHEMA", "FRONTS", "VALIDATION", "ARCHITECTURE")]
    hits = [f"{p.relative_to(ROOT)}: {word}" for p in SCANNED if p.is_file()
            for word in outside if word in p.read_text(errors="replace")]
    assert hits == []


def test_every_cited_doc_exists():
    cited = {(p.relative_to(ROOT), m) for p in SCANNED if p.is_file()
             for m in re.findall(r"\bdocs/[\w-]+\.md\b", p.read_text(errors="replace"))}
    assert cited, "no file cites docs/ (the scan is broken)"
    missing = sorted(f"{src}: {m}" for src, m in cited if not (ROOT / m).is_file())
    assert missing == []
