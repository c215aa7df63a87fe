"""Every finding a TD reads: the order they are listed in, and their catalogue.

Findings are listed sorted by :func:`sort_key` — prim path, then attribute,
then errors before warnings, then the text — so one stage gives byte-identical
output on every run, whatever order USD's validators or a traversal produced.
"""
from __future__ import annotations


def sort_key(problem) -> tuple:
    """Order of :class:`usdfire.stage.problems.Problem` s in every list the CLI prints."""
    return (problem.path, problem.attribute, problem.severity != "error", problem.message)
