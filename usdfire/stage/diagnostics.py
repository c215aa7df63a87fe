"""USD's own warnings and errors, captured and said once per kind.

pxr reports what it meets while composing and reading a stage (a reference
that does not resolve, a texture that is missing, a file format this build
lacks) through Tf diagnostics, which by default are printed raw to stderr —
one line per occurrence, often the same line many times. Inside
:func:`capture` they are collected instead:

* on the calling thread by ``Tf.DiagnosticTrap`` (usd-core's Python bindings
  have no diagnostic *delegate*, but the trap is there since 25.x and is
  thread-local);
* what other threads print (``Warning (secondary thread): in ...``) by an
  fd-level tap: :func:`stderr_tap` points file descriptor 2 at a temporary file
  around stage opening and checking (never around a solver run, whose progress
  bars must stream) and parses the Tf lines out of it; every other line is
  written back to stderr unchanged.

A Tf *error* that ends a Python call still raises ``Tf.ErrorException`` as
before: the trap sees only what USD posts without failing the call.

:func:`summaries` groups what was collected by :data:`KINDS` into one line per
kind — the count, the first :data:`LISTED` items (sorted) and what it means for
the fire — and ``--verbose`` (:func:`verbose_lines`) lists every diagnostic.
"""
from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from dataclasses import dataclass

from pxr import Tf

#: items named in a summary line before "..."
LISTED = 3

_IMAGE_EXTS = ("png", "jpg", "jpeg", "exr", "tif", "tiff", "tx", "tex", "hdr", "bmp", "tga", "psd", "ptex")
_LAYER_EXTS = ("usd", "usda", "usdc", "usdz")


@dataclass(frozen=True)
class Diagnostic:
    """One Tf diagnostic: ``severity`` "warning" or "error" (statuses are dropped),
    the C++ function that posted it and its text (pointer addresses removed)."""
    severity: str
    function: str
    text: str


@dataclass(frozen=True)
class Kind:
    """A family of diagnostics: ``pattern`` finds the item (group 1) in the text,
    ``noun`` counts them, ``meaning`` says what it does to the fire."""
    name: str
    pattern: str
    noun: str
    meaning: str
    extensions: tuple[str, ...] = ()    #: the item's extension must be one of these (empty: any)


#: the kinds, first match wins; anything else is "other"
KINDS = (
    Kind("texture", r"[Ff]ailed to resolve (?:reference|asset path) @([^@]+)@", "texture(s) not found",
         "surfaces bound to them render with primvars:displayColor", _IMAGE_EXTS),
    Kind("format", r"Could not open asset @([^@]+)@.*Cannot determine file format",
         "file(s) of a format this USD build cannot read",
         "what they hold is skipped (usd-core from PyPI has no MaterialX or Alembic plug-in)"),
    Kind("layer", r"(?:Could not open asset|[Ff]ailed to resolve reference) @([^@]+)@",
         "referenced layer(s) or file(s) not found",
         "what they hold is missing from the stage; a fuel inside one cannot burn"),
    Kind("path", r"Ill-formed SdfPath <([^>]*)>", "ill-formed path(s)",
         "USD ignores them (a file path handed over as a prim path, often for a missing file); "
         "nothing the fire reads"),
    Kind("other", r"(?s)^(.*)$", "other message(s)", "see --verbose"),
)

_ADDRESS = re.compile(r"\s*<0x[0-9a-fA-F]+>")
_INSTANTIATING = re.compile(r"\s*\((?:instantiating|while) [^()]*\)\s*$")
_FORMAT_ARGS = re.compile(r":SDF_FORMAT_ARGS:[^@]*")
_COMPUTED = re.compile(r"computed asset path @([^@]+)@")
#: a Tf line as USD prints it: "Warning: in F at line N of FILE -- TEXT"
_TF_LINE = re.compile(r"^(Warning|Error|Coding Error|Runtime Error|Failed verification)"
                      r"(?: \(secondary thread\))?: in (\S+) at line \d+ of \S+ -- (.*)$")

_collected: list[Diagnostic] = []
_traps: list = []       #: the open traps' contexts, innermost last


def _clean(text: str) -> str:
    text = _ADDRESS.sub("", str(text).strip())
    return _INSTANTIATING.sub("", text).strip()


def _short_function(name: str) -> str:
    return str(name).rsplit("::", 1)[-1]


def _add(d: Diagnostic) -> None:
    if d not in _collected:          # the same line posted again (every pass over the layers)
        _collected.append(d)


def _harvest(trap) -> None:
    """Move what ``trap`` holds into the collection (and clear it: a cleared trap
    re-posts nothing to stderr when it closes)."""
    try:
        for severity, found in (("error", trap.GetErrors()), ("warning", trap.GetWarnings())):
            for d in found:
                _add(Diagnostic(severity, _text(lambda: d.sourceFunction, _short_function),
                                _text(lambda: d.commentary, _clean)))
    finally:
        trap.Clear()


def _text(get, tidy) -> str:
    """A diagnostic's field, tidied; USD may hand over bytes that are not UTF-8 (a corrupt file)."""
    try:
        return tidy(get())
    except UnicodeDecodeError:
        return "(a message holding bytes that are not UTF-8: a corrupt or non-text file)"


@contextlib.contextmanager
def capture():
    """Collect Tf diagnostics posted on this thread while inside (nests; see :func:`drain`)."""
    with Tf.DiagnosticTrap() as trap:
        _traps.append(trap)
        try:
            yield
        finally:
            _traps.remove(trap)
            _harvest(trap)


def active() -> bool:
    """Whether a :func:`capture` is open (the CLI opens one around each command)."""
    return bool(_traps)


@contextlib.contextmanager
def stderr_tap():
    """While inside (and a :func:`capture` is open), Tf lines printed on fd 2 by other
    threads are collected; the rest of what reached fd 2 is written back afterwards."""
    if not active():
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            with contextlib.suppress(Exception):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            rest = []
            for line in tmp.read().decode("utf-8", "replace").splitlines():
                m = _TF_LINE.match(line)
                if m:
                    sev = "warning" if m.group(1) == "Warning" else "error"
                    _add(Diagnostic(sev, _short_function(m.group(2)), _clean(m.group(3))))
                else:
                    rest.append(line)
            if rest:           # Python's own stderr lines and anything not from Tf, in order
                sys.stderr.write("\n".join(rest) + "\n")


def drain() -> list[Diagnostic]:
    """What was collected so far (and forget it)."""
    for trap in _traps:
        _harvest(trap)
    out = list(_collected)
    _collected.clear()
    return out


def classify(d: Diagnostic) -> tuple[Kind, str]:
    """(kind, item) of one diagnostic."""
    for kind in KINDS:
        m = re.search(kind.pattern, d.text)
        if not m:
            continue
        computed = _COMPUTED.search(d.text)       # the anchored path, as other messages name it
        item = _FORMAT_ARGS.sub("", computed.group(1) if computed and kind.name != "other" else m.group(1))
        ext = item.rsplit(".", 1)[-1].lower() if "." in item.rsplit("/", 1)[-1] else ""
        if kind.extensions and ext not in kind.extensions:
            continue
        return kind, (item.strip().splitlines() or [""])[0]
    raise AssertionError("the last kind matches everything")


@dataclass(frozen=True)
class Summary:
    kind: Kind
    severity: str
    items: tuple[str, ...]      #: sorted, distinct

    @property
    def message(self) -> str:
        shown = ", ".join(self.items[:LISTED]) + (", ..." if len(self.items) > LISTED else "")
        return f"USD: {len(self.items)} {self.kind.noun} ({shown}): {self.kind.meaning}"

    def __str__(self) -> str:
        return f"{self.severity}: {self.message}"


def summaries(found: list[Diagnostic]) -> list[Summary]:
    """One :class:`Summary` per kind (in :data:`KINDS` order), items sorted; an error
    anywhere in a kind makes its line an error line."""
    groups: dict[str, tuple[Kind, set, set]] = {}
    for d in found:
        kind, item = classify(d)
        _k, items, sevs = groups.setdefault(kind.name, (kind, set(), set()))
        items.add(item)
        sevs.add(d.severity)
    return [Summary(kind, "error" if "error" in sevs else "warning", tuple(sorted(items)))
            for kind, items, sevs in (groups[k.name] for k in KINDS if k.name in groups)]


def verbose_lines(found: list[Diagnostic]) -> list[str]:
    """Every diagnostic, one line each, sorted: ``USD warning in _Function: text``."""
    return sorted(f"USD {d.severity} in {d.function}: {d.text}" for d in found)


def report_lines(found: list[Diagnostic], verbose: bool = False) -> list[str]:
    """The lines a command prints to stderr for what it collected."""
    return (verbose_lines(found) if verbose else []) + [str(s) for s in summaries(found)]


def usd_diagnostic_problems(verbose: bool = False):
    """What was collected, drained, as findings for ``check``'s list: one warning (or
    error) per kind on "/", or with ``verbose`` one per diagnostic."""
    from usdfire.stage.problems import Problem

    found = drain()
    if verbose:
        return [Problem("/", "", f"USD {d.severity} in {d.function}: {d.text}", "warning") for d in found]
    return [Problem("/", "", s.message, "warning") for s in summaries(found)]   # fire checks decide errors
