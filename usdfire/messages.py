"""Every finding a TD reads: the order they are listed in, and their catalogue.

Findings are listed sorted by :func:`sort_key` — prim path, then attribute,
then errors before warnings, then the text — so one stage gives byte-identical
output on every run, whatever order USD's validators or a traversal produced.

The catalogue (``docs/messages.md``) is generated from the code:
:func:`catalogue` reads every ``Problem(...)`` and ``Finding(...)`` call in the
package with ``ast`` and turns its message into a template (``{…}`` where a
value goes), with its severity, the attribute it names, the function that
finds it and the fix (:data:`FIXES`, by family). The few findings whose text
is built elsewhere (a close-match suggestion, a UsdValidation finding passed
through, the memory refusal, USD's own diagnostics) are listed by
:func:`_built`, and those of the helper functions in :data:`BUILDERS` are read from them.
``tests/test_messages.py`` checks that the committed file is the generated one,
that every message the test suite sees matches a template, and (on a full run)
that every template is produced by some test. Regenerate with
``.venv/bin/python -m usdfire.messages > docs/messages.md``.
"""
from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
#: the constructors of a finding (usdfire.stage.problems.Problem, usdfire.stage.findings.Finding)
CONSTRUCTORS = ("Problem", "Finding")
HOLE = "{…}"


def sort_key(problem) -> tuple:
    """Order of :class:`usdfire.stage.problems.Problem` s in every list the CLI prints."""
    return (problem.path, problem.attribute, problem.severity != "error", problem.message)


@dataclass(frozen=True)
class Entry:
    """One message of the catalogue."""
    template: str       #: the text with {…} where a value goes
    severity: str       #: "error", "warning" or "error or warning"
    attribute: str      #: what it names after the prim path ("" for the prim or the file)
    source: str         #: module:function that reports it
    fix: str            #: what to do about it

    @property
    def pattern(self) -> re.Pattern:
        """A regex matching every message this template produces."""
        parts = [re.escape(p) for p in self.template.split(HOLE)]
        return re.compile(".*?".join(parts), re.S)

    def matches(self, message: str) -> bool:
        return self.pattern.fullmatch(message) is not None


#: (regex on the template, the fix): the first that matches gives an entry its fix
FIXES = (
    (r"Fix:", "Do what the message's Fix says."),
    (r"did you mean|does not exist$|target \{…\}$", "Correct the path (the message names the closest "
     "existing prim when there is one), or author the prim it points at."),
    (r"payload", "Load the payload (stage.Load(path) or Usd.Stage.LoadAll) before authoring on it."),
    (r"GeomSubset", "Put FireFuelAPI on the mesh and paint primvars:fire:fuelDensity per vertex."),
    (r"^USD: ", "Nothing for the fire unless it names a fuel's file; --verbose lists every diagnostic."),
    (r"^USD \{…\} in", "USD's own diagnostic, listed by --verbose; see the summary line of its kind."),
    (r"^\[\{…\}\]|UsdValidation", "A finding of USD's validators; fix the prim it names (outside the fire "
     "setup it only blocks a run with --strict)."),
    (r"instance", "Set instanceable = false on the instance root in the fire layer, or run with --deinstance."),
    (r"not found|not a file|does not resolve|cannot be (read|opened)|cannot open|is empty|"
     r"is a directory|not in that format|no such|unreadable|corrupt|not UTF-8",
     "Point the asset path at an existing, readable file of the right format."),
    (r"grid|VDB|voxel", "Fix or re-export the VDB (grid name, type, values, voxel size), or change the "
     "voxel setting the message names."),
    (r"non-finite|NaN|inf", "Author finite numbers (no NaN/inf)."),
    (r"output|cache folder|lock", "Choose another output path, or wait for the other run to finish."),
    (r"metersPerUnit|upAxis|timeCodesPerSecond|TimeCode|frame", "Author the stage metadata or the "
     "frame range the message names on the root layer (the fire layer)."),
    (r"time sample|time-sampled|sampled", "Author one default value (no time samples) for this property."),
    (r"must|not in|not one of|at most|over|under|needs|need |exceed|is before|negative|zero|"
     r"degenerate|collapses|too |more than", "Author a value inside the range or shape the message states."),
    (r"type|cannot be read as|declared", "Author the property with the type the schema gives it "
     "(docs/schema.md)."),
    (r"no |nothing|inactive|ignored", "Author what the message says is missing, or activate the prim."),
)
FALLBACK_FIX = "Change what the message names to what it asks for."


def _fix(template: str) -> str:
    return next((fix for rx, fix in FIXES if re.search(rx, template)), FALLBACK_FIX)


def _built() -> tuple[Entry, ...]:
    from usdfire.stage.diagnostics import KINDS

    src = "usdfire.stage.reference_checks:missing_target"
    out = [Entry("target {…} does not exist", "error", "{…}", src, ""),
           Entry("target {…} does not exist; did you mean {…}?", "error", "{…}", src, ""),
           Entry("target {…} is inside the payload of {…}, which is not loaded: load it first "
                 "(stage.Load({…}), or open the stage with Usd.Stage.LoadAll)", "error", "{…}", src, ""),
           Entry("[{…}] {…}", "error or warning", "", "usdfire.stage.validate:usd_validation_problems", ""),
           Entry("USD validation failed: {…}", "error", "", "usdfire.stage.validate:_scoped_validation", ""),
           Entry("estimated memory ~{…} ({…}) exceeds the {…} this machine has available; lower the "
                 "resolution (fire:fluid:resolution, fire:fuel:voxelSize, the VDB's voxel size) or the "
                 "frame range, or run with --force", "error", "", "usdfire.preflight:Estimate.refusal",
                 "Lower the resolution or the frame range, or run with --force."),
           Entry("USD {…} in {…}: {…}", "warning", "", "usdfire.stage.diagnostics:usd_diagnostic_problems", "")]
    out += [Entry(f"USD: {HOLE} {k.noun} ({HOLE}): {k.meaning}", "warning", "",
                  "usdfire.stage.diagnostics:summaries", "") for k in KINDS]
    return tuple(Entry(e.template, e.severity, e.attribute, e.source, e.fix or _fix(e.template)) for e in out)


#: the findings whose text the call does not hold (see :func:`_built`), by the expression
#: the call passes; a new one fails ``tests/test_messages.py`` until it is listed
BUILT_EXPRESSIONS = ("s.message", "est.refusal()", "message", "p.message", "msg", "bad", "*bad", "*f",
                     "missing_target(prim.GetStage(), targets[0])", "missing_target(stage, targets[0])",
                     "missing_target(stage, target)")


def _template(node: ast.AST) -> str | None:
    """The template of a message expression, or None when the call does not hold its text."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else HOLE for v in node.values)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        left, right = _template(node.left), _template(node.right)
        return (left if left is not None else HOLE) + (right if right is not None else HOLE)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "replace":
        return _template(node.func.value)
    if isinstance(node, (ast.IfExp, ast.Name, ast.Attribute, ast.Call)):
        return None
    return None


def _name(node: ast.AST | None) -> str:
    from usdfire import tokens

    if node is None:
        return ""
    if isinstance(node, ast.Constant):
        return str(node.value)
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "T":
        return str(getattr(tokens, node.attr, HOLE))
    if isinstance(node, ast.JoinedStr):
        return _template(node) or HOLE
    return HOLE


def _severity(call: ast.Call) -> str:
    node = call.args[3] if len(call.args) > 3 else next((k.value for k in call.keywords if k.arg == "severity"),
                                                        None)
    if node is None:
        return "error"
    return node.value if isinstance(node, ast.Constant) else "error or warning"


def sites() -> list[tuple[str, str, ast.Call, ast.AST]]:
    """(module, function, call, message expression) of every finding constructed in the package."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = "usdfire." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        module = module.removesuffix(".__init__")
        tree = ast.parse(path.read_text(), filename=str(path))
        for func in ast.walk(tree):
            if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(func):
                if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                        and node.func.id in CONSTRUCTORS):
                    continue
                msg = node.args[2] if len(node.args) > 2 else next(
                    (k.value for k in node.keywords if k.arg == "message"),
                    next((a for a in node.args if isinstance(a, ast.Starred)), None))
                if msg is not None:
                    out.append((module, func.name, node, msg))
    return out


def catalogue() -> list[Entry]:
    """Every message, sorted by source then template (duplicates, e.g. a nested function's, once)."""
    found: dict[tuple, Entry] = {}
    for module, function, call, msg in sites():
        template = _template(msg)
        if template is None:
            continue
        e = Entry(template, _severity(call), _name(call.args[1] if len(call.args) > 1 else None),
                  f"{module}:{function}", _fix(template))
        found.setdefault((e.template, e.severity, e.attribute), e)
    for e in [*_built(), *_built_by_functions()]:
        found.setdefault((e.template, e.severity, e.attribute), e)
    return sorted(found.values(), key=lambda e: (e.source, e.template, e.attribute, e.severity))


#: functions that build a finding's text for the caller: the strings they return, and the
#: second item of the (attribute, message) pairs they append, are templates too
BUILDERS = (("usdfire.stage.validate_geometry", "first_out_of_range"), ("usdfire.stage.look", "look_problems"),
            ("usdfire.stage.posed", "topology_problem"))


def _built_by_functions() -> list[Entry]:
    out = []
    for module, function in BUILDERS:
        path = PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")
        for func in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(func, ast.FunctionDef) and func.name == function):
                continue
            for node in ast.walk(func):
                texts = []
                if isinstance(node, ast.Return) and isinstance(node.value, ast.Tuple) \
                        and len(node.value.elts) == 2:            # (attribute, message)
                    texts.append((_name(node.value.elts[0]), node.value.elts[1]))
                elif isinstance(node, ast.Return) and node.value is not None:
                    texts.append((HOLE, node.value))
                elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                      and node.func.attr == "append" and node.args and isinstance(node.args[0], ast.Tuple)
                      and len(node.args[0].elts) == 2):
                    texts.append((_name(node.args[0].elts[0]), node.args[0].elts[1]))
                for attribute, expr in texts:
                    template = _template(expr)
                    if template:
                        out.append(Entry(template, "error", attribute, f"{module}:{function}", _fix(template)))
    return out


def built_expressions() -> list[str]:
    """The message expressions of the package's findings that :func:`_template` cannot read."""
    return sorted({ast.unparse(msg) for _m, _f, _c, msg in sites() if _template(msg) is None})


def match(message: str, entries: list[Entry] | None = None) -> Entry | None:
    """The most specific entry (most literal text, then fewest holes) matching ``message``."""
    hits = [e for e in (entries or catalogue()) if e.matches(message)]
    return min(hits, key=lambda e: (-len(e.template.replace(HOLE, "")), e.template.count(HOLE))) \
        if hits else None


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """docs/messages.md."""
    lines = ["# Messages", "",
             "<!-- generated by `.venv/bin/python -m usdfire.messages > docs/messages.md`; "
             "tests/test_messages.py fails when it is stale -->", "",
             "Every error and warning `usdfire check`, `info`, `simulate` and `render` can print about a "
             "stage, as the code writes it. Each line of output reads "
             "`<severity>: <prim path>[.<attribute>]: <message>`; `{…}` stands for a value (a number, a "
             "path, a file name). **Errors** stop `info` and `simulate` (exit 1); **warnings** do not. "
             "Lists are sorted by prim path, then attribute, so the same stage prints the same bytes every "
             "time.", "",
             "USD's own diagnostics (missing textures, references that do not resolve, file formats this "
             "build lacks) are collected and printed once per kind — the count, the first few items and "
             "what it means for the fire; `--verbose` lists each of them. Python warnings print as one "
             "line each.", ""]
    by_module: dict[str, list[Entry]] = {}
    for e in catalogue():
        by_module.setdefault(e.source.split(":")[0], []).append(e)
    for module, entries in by_module.items():
        lines += [f"## `{module}`", "", "| severity | attribute | message | fix | found by |",
                  "|---|---|---|---|---|"]
        lines += [f"| {e.severity} | {_cell(e.attribute) or '—'} | {_cell(e.template)} | {_cell(e.fix)} | "
                  f"`{e.source.split(':')[1]}` |" for e in entries]
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(render(), end="")
