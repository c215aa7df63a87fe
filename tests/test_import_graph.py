"""The rules between the project's rooms, checked on the import graph (``ast``,
no new dependency). Every ``import`` counts, also those inside functions.

1. No cycles between modules.
2. The solver packages (surface, flames, fluid, voxel) never import one another;
   what two of them share lives in ``usdfire/fields/``, which imports no solver.
3. ``pxr`` only in ``usdfire/stage/`` and the schema registration in
   ``usdfire/__init__.py`` (:data:`PXR_ALLOWED` is empty and stays so).
4. ``mitsuba`` only in the renderer (the folder ``render/``, installed as
   ``usdfire.render``), and the renderer imports none of ``usdfire.stage``,
   ``usdfire.farm``, ``usdfire.cli``, ``usdfire.sim`` and the two bridges
   ``usdfire.render_job`` / ``usdfire.render_stage``: it takes plain records.
5. ``usdfire/model.py`` is plain data: it imports no other module of the project.
6. No room circles: a room is a subpackage of ``usdfire`` (``stage``, ``farm``,
   ``surface``, ..., the renderer) or a top-level module; no room imports another
   that imports it back, even when the modules themselves form no cycle.
7. No module over :data:`MAX_LINES` lines.
8. The command line returns named exit codes (:mod:`usdfire.exitcodes`), never a
   bare integer, in :data:`CLI_MODULES`.

The checker itself is tested on a small made-up tree, so a rule that silently
stops seeing imports fails too.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("usdfire", "render")
#: the folder ``render/`` installs as this package (pyproject's package-dir)
RENDERER = "usdfire.render"
#: what the renderer never imports: it takes records, it does not read or schedule
RENDERER_NEVER = ("usdfire.stage", "usdfire.farm", "usdfire.cli", "usdfire.sim",
                  "usdfire.render_job", "usdfire.render_stage")
#: the modules whose functions return a command's exit code
CLI_MODULES = ("usdfire.cli", "usdfire.render_job", "usdfire.fit.command")
#: the longest a module may be (small modules with one job each)
MAX_LINES = 600
SOLVERS = ("usdfire.surface", "usdfire.flames", "usdfire.fluid", "usdfire.voxel")
FLOOR = "usdfire.fields"

#: Render modules allowed to import pxr: none. ``usdfire/stage/render_read.py``
#: reads what the renderer needs into the plain records of
#: ``usdfire/render_model.py``; render/ only turns them into Mitsuba objects.
#: Never add an entry: put the reading in usdfire/stage/ instead.
PXR_ALLOWED: set[str] = set()


def module_files(root: Path) -> dict[str, Path]:
    """{dotted module name: file} for every .py under the packages of ``root``."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            if parts[0] == "render":
                parts = RENDERER.split(".") + parts[1:]
            out[".".join(parts)] = path
    return out


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> tuple[set[str], set[str]]:
    """(project modules imported, top-level external names imported) by one module."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    targets: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets.add(mod)
            targets.update(f"{mod}.{a.name}" for a in node.names)   # "from pkg import module"
    internal, external = set(), set()
    for t in targets:
        if t.split(".")[0] == "usdfire":
            parts = t.split(".")
            while parts and ".".join(parts) not in modules:    # longest existing module
                parts.pop()
            if parts and ".".join(parts) != name:
                internal.add(".".join(parts))
        elif t:
            external.add(t.split(".")[0])
    return internal, external


def graph(root: Path) -> tuple[dict[str, set[str]], dict[str, set[str]], dict[str, Path]]:
    modules = module_files(root)
    internal, external = {}, {}
    for name, path in modules.items():
        internal[name], external[name] = imports_of(name, path, modules)
    return internal, external, modules


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], [0]
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges.get(start, ()))))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _in(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def room_of(name: str, modules: dict[str, Path]) -> str:
    """``usdfire.<sub>`` for a module inside a subpackage (the renderer: ``usdfire.render``),
    else the module itself."""
    parts = name.split(".")
    room = ".".join(parts[:2])
    return room if len(parts) > 2 or (room in modules and modules[room].name == "__init__.py") else name


def room_cycles(internal: dict[str, set[str]], modules: dict[str, Path]) -> list[list[str]]:
    """Cycles between rooms (:func:`room_of`)."""
    edges: dict[str, set[str]] = {}
    for name, deps in internal.items():
        a = room_of(name, modules)
        edges.setdefault(a, set()).update(b for b in (room_of(d, modules) for d in deps) if b != a)
    return cycles(edges)


def bare_exit_codes(path: Path) -> list[int]:
    """Lines of ``return <int>``, ``sys.exit(<int>)`` and ``SystemExit(<int>)`` in a module."""
    def literal(node) -> bool:
        return isinstance(node, ast.Constant) and type(node.value) is int

    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Return) and node.value is not None:
            vals = [node.value.body, node.value.orelse] if isinstance(node.value, ast.IfExp) else [node.value]
            if any(literal(v) for v in vals):
                out.append(node.lineno)
        elif isinstance(node, ast.Call) and node.args and literal(node.args[0]):
            fn = node.func
            called = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
            if called in ("exit", "SystemExit"):
                out.append(node.lineno)
    return out


def violations(root: Path, pxr_allowed=frozenset(PXR_ALLOWED)) -> list[str]:
    """Every broken rule in the tree at ``root``, one line each."""
    internal, external, modules = graph(root)
    out = [f"import cycle: {' -> '.join(c)}" for c in cycles(internal)]
    out += [f"room circle: {' -> '.join(c)}" for c in room_cycles(internal, modules)]
    for name, path in sorted(modules.items()):
        n = len(path.read_text().splitlines())
        if n > MAX_LINES:
            out.append(f"module over {MAX_LINES} lines: {path.relative_to(root).as_posix()} ({n})")
        if name in CLI_MODULES:
            out += [f"bare exit code in the CLI: {path.relative_to(root).as_posix()}:{line}"
                    for line in bare_exit_codes(path)]
    for name, deps in sorted(internal.items()):
        rel = modules[name].relative_to(root).as_posix()
        own = next((s for s in SOLVERS if _in(name, s)), None)
        for dep in sorted(deps):
            other = next((s for s in SOLVERS if _in(dep, s)), None)
            if own and other and other != own:
                out.append(f"solver imports another solver: {name} -> {dep}")
            if _in(name, FLOOR) and (other or _in(dep, "usdfire.stage") or _in(dep, RENDERER)):
                out.append(f"the shared floor imports upwards: {name} -> {dep}")
            if (own or _in(name, FLOOR)) and (_in(dep, "usdfire.stage") or _in(dep, RENDERER)):
                out.append(f"solver imports I/O or the renderer: {name} -> {dep}")
            if _in(name, RENDERER) and any(_in(dep, n) for n in RENDERER_NEVER):
                out.append(f"the renderer reaches above its records: {name} -> {dep}")
        if name == "usdfire.model" and deps:
            out.append(f"usdfire/model.py is plain data but imports {sorted(deps)}")
        if "pxr" in external[name] and not (_in(name, "usdfire.stage") or name == "usdfire"
                                            or rel in pxr_allowed):
            out.append(f"pxr imported outside usdfire/stage/: {rel}")
        if "mitsuba" in external[name] and not _in(name, RENDERER):
            out.append(f"mitsuba imported outside render/: {rel}")
    return out


def test_the_project_keeps_its_import_rules():
    assert violations(ROOT) == []


def test_pxr_allowlist_is_exact():
    _, external, modules = graph(ROOT)
    importing = {modules[n].relative_to(ROOT).as_posix() for n, ext in external.items() if "pxr" in ext}
    stale = PXR_ALLOWED - importing
    assert not stale, f"no longer import pxr, remove from PXR_ALLOWED: {sorted(stale)}"
    assert all(p.startswith("render/") for p in PXR_ALLOWED)


def test_graph_sees_the_known_edges():
    internal, external, _ = graph(ROOT)
    assert "usdfire.fields.wind" in internal["usdfire.flames.kernels"]    # from pkg import module as x
    assert "usdfire.fields.distance" in internal["usdfire.flames.collide"]  # import inside a function
    assert "usdfire.stage.validate" in internal["usdfire.stage.read"]
    assert "pxr" in external["usdfire.stage.read"] and "mitsuba" in external["usdfire.render.frame"]


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for pkg in ("usdfire", "render"):
        (tmp_path / pkg).mkdir(exist_ok=True)
        (tmp_path / pkg / "__init__.py").touch()
    return tmp_path


@pytest.mark.parametrize("files, expect", [
    ({"usdfire/a.py": "from usdfire import b\n", "usdfire/b.py": "def f():\n    import usdfire.a\n"},
     "import cycle: usdfire.a -> usdfire.b"),
    ({"usdfire/voxel/__init__.py": "", "usdfire/voxel/p.py": "from usdfire.flames.wind import x\n",
      "usdfire/flames/__init__.py": "", "usdfire/flames/wind.py": "x = 1\n"},
     "solver imports another solver: usdfire.voxel.p -> usdfire.flames.wind"),
    ({"usdfire/fields/__init__.py": "", "usdfire/fields/w.py": "from ..surface import topo\n",
      "usdfire/surface/__init__.py": "", "usdfire/surface/topo.py": ""},
     "the shared floor imports upwards: usdfire.fields.w -> usdfire.surface.topo"),
    ({"usdfire/sim.py": "from pxr import Usd\n"}, "pxr imported outside usdfire/stage/: usdfire/sim.py"),
    ({"render/new.py": "import pxr.UsdGeom\n"}, "pxr imported outside usdfire/stage/: render/new.py"),
    ({"usdfire/fluid/__init__.py": "", "usdfire/fluid/k.py": "def f():\n    import mitsuba as mi\n"},
     "mitsuba imported outside render/: usdfire/fluid/k.py"),
    ({"usdfire/model.py": "def f():\n    from usdfire.flames import wind\n",
      "usdfire/flames/__init__.py": "", "usdfire/flames/wind.py": ""},
     "usdfire/model.py is plain data"),
    ({"render/f.py": "from usdfire.stage.render_read import read_frame\n",
      "usdfire/stage/__init__.py": "", "usdfire/stage/render_read.py": ""},
     "the renderer reaches above its records: usdfire.render.f -> usdfire.stage.render_read"),
    ({"render/g.py": "def f():\n    from usdfire.farm import cluster\n",
      "usdfire/farm/__init__.py": "", "usdfire/farm/cluster.py": ""},
     "the renderer reaches above its records: usdfire.render.g -> usdfire.farm.cluster"),
    ({"usdfire/stage/__init__.py": "", "usdfire/stage/w.py": "from usdfire.farm.vary import split\n",
      "usdfire/farm/__init__.py": "", "usdfire/farm/vary.py": "split = 1\n",
      "usdfire/farm/wedge.py": "def f():\n    from usdfire.stage import w\n"},
     "room circle: usdfire.farm -> usdfire.stage"),
    ({"usdfire/big.py": "x = 1\n" * 601}, "module over 600 lines: usdfire/big.py (601)"),
    ({"usdfire/cli.py": "def main():\n    return 2\n"}, "bare exit code in the CLI: usdfire/cli.py:2"),
    ({"usdfire/cli.py": "def main(bad):\n    return 1 if bad else X.OK\n"},
     "bare exit code in the CLI: usdfire/cli.py:2"),
    ({"usdfire/render_job.py": "import sys\ndef main():\n    sys.exit(3)\n"},
     "bare exit code in the CLI: usdfire/render_job.py:3"),
])
def test_checker_catches_each_broken_rule(tmp_path, files, expect):
    found = violations(_tree(tmp_path, files))
    assert any(v.startswith(expect) for v in found), found


def test_checker_accepts_a_clean_tree(tmp_path):
    root = _tree(tmp_path, {"usdfire/fields/__init__.py": "", "usdfire/fields/w.py": "import numpy\n",
                            "usdfire/voxel/__init__.py": "", "usdfire/voxel/p.py": "from usdfire.fields import w\n",
                            "usdfire/stage/__init__.py": "", "usdfire/stage/r.py": "from pxr import Usd\n",
                            "render/f.py": "import mitsuba\nfrom usdfire.voxel import p\n",
                            "usdfire/cli.py": "from usdfire import exitcodes as X\ndef main():\n"
                                              "    return X.OK\n",
                            "usdfire/exitcodes.py": "OK = 0\n", "usdfire/short.py": "x = 1\n" * 600})
    assert violations(root) == []
