"""Regenerate the codeless usdFire schema plug-in from ``schema/schema.usda``.

    python -m usdfire.plugin.generate          # rewrite usdfire/plugin/*
    python -m usdfire.plugin.generate --check  # exit 1 if the committed files are stale

Runs ``pxr.Usd.usdGenSchema`` (needs jinja2) into a temporary folder, then
replaces the ``@PLUG_INFO_*@`` placeholders of the generated plugInfo.json —
left as they are, USD silently ignores the plug-in and the schema is missing.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

PLUGIN_DIR = Path(__file__).resolve().parent
SCHEMA_SOURCE = PLUGIN_DIR.parent.parent / "schema" / "schema.usda"
GENERATED = ("generatedSchema.usda", "plugInfo.json")

_PLACEHOLDERS = {
    "@PLUG_INFO_LIBRARY_PATH@": "",
    "@PLUG_INFO_RESOURCE_PATH@": ".",
    "@PLUG_INFO_ROOT@": ".",
}


def generate(source: Path = SCHEMA_SOURCE) -> dict[str, str]:
    """Run usdGenSchema on ``source``; return {file name: text} with placeholders fixed."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(
            [sys.executable, "-m", "pxr.Usd.usdGenSchema", "-q", str(source), tmp],
            capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0:
            raise RuntimeError(f"usdGenSchema failed on {source}:\n{proc.stdout}\n{proc.stderr}")
        out = {}
        for name in GENERATED:
            text = (Path(tmp) / name).read_text()
            for key, value in _PLACEHOLDERS.items():
                text = text.replace(key, value)
            out[name] = text
    if "@PLUG_INFO" in out["plugInfo.json"]:
        raise RuntimeError("plugInfo.json still has @PLUG_INFO_*@ placeholders")
    return out


def stale_files(generated: dict[str, str]) -> list[str]:
    """Names of committed plug-in files that differ from ``generated``."""
    stale = []
    for name, text in generated.items():
        path = PLUGIN_DIR / name
        if not path.exists() or path.read_text() != text:
            stale.append(name)
    return stale


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 when stale")
    args = ap.parse_args(argv)
    generated = generate()
    stale = stale_files(generated)
    if args.check:
        if stale:
            print(f"stale schema plug-in files: {', '.join(stale)} (run `make schema`)", file=sys.stderr)
            return 1
        print("schema plug-in is up to date")
        return 0
    for name, text in generated.items():
        (PLUGIN_DIR / name).write_text(text)
        print(f"wrote {PLUGIN_DIR / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
