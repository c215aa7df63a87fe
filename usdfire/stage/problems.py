"""What is wrong with a stage: :class:`Problem` (one finding) and :class:`StageError`.

Every finding names the prim path and the attribute (or relationship, or stage
metadata key, or file) so a TD can fix it in their DCC; ``severity`` is
``"error"`` (the stage is refused) or ``"warning"`` (it runs, but look).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    path: str          #: prim path ("/" for stage metadata, a file path for an unreadable file)
    attribute: str     #: attribute/relationship/metadata name, or "" for the prim itself
    message: str
    severity: str = "error"   #: "error" or "warning"

    def __str__(self) -> str:
        where = f"{self.path}.{self.attribute}" if self.attribute else self.path
        return f"{self.severity}: {where}: {self.message}"


class StageError(ValueError):
    """A stage cannot be simulated; ``problems`` lists why."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


def errors(problems: list[Problem]) -> list[Problem]:
    """The findings that refuse the stage."""
    return [p for p in problems if p.severity == "error"]
