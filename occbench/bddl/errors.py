"""Errors raised while reading BDDL: every one carries ``path:line:col`` and a one-line message."""

from __future__ import annotations

from collections.abc import Sequence

from occbench.errors import OccbenchError

__all__ = ["BDDLError", "BDDLErrors", "BDDLReferenceError", "BDDLSyntaxError"]


class BDDLError(OccbenchError):
    """Base class of all BDDL errors; ``str()`` is ``path:line:col: message`` on one line.

    ``line`` and ``col`` are 1-based; 0 means the position is not known.
    """

    def __init__(self, message: str, path: str = "<string>", line: int = 0, col: int = 0):
        super().__init__(message, path, line, col)
        self.message = message
        self.path = path
        self.line = line
        self.col = col

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.col}: {self.message}"


class BDDLSyntaxError(BDDLError):
    """The text is not well-formed BDDL (parentheses, tokens, section layout, predicates)."""


class BDDLReferenceError(BDDLError):
    """A name is used or declared inconsistently (undeclared, duplicated)."""


class BDDLErrors(BDDLError):
    """Several errors found in one file; ``errors`` holds them in file order.

    Its position is that of the first error, and ``str()`` gives one line per error.
    """

    def __init__(self, errors: Sequence[BDDLError]):
        errs = list(errors)
        if not errs:
            raise ValueError("BDDLErrors needs at least one error")
        first = errs[0]
        super().__init__(first.message, first.path, first.line, first.col)
        self.args = (errs,)
        self.errors: list[BDDLError] = errs

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)
