"""A small hand-written s-expression tokenizer and reader with 1-based source positions.

Atoms are maximal runs of characters other than whitespace, ``(``, ``)`` and ``;``;
``;`` starts a comment that runs to the end of the line. Nothing is ever evaluated.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from occbench.bddl.errors import BDDLSyntaxError

__all__ = ["Atom", "Node", "SList", "Token", "leading_comments", "read", "tokenize"]

_DELIMS = frozenset("();")


@dataclass(frozen=True, slots=True)
class Token:
    """One token: ``kind`` is ``"("``, ``")"``, ``"atom"`` or ``"eof"``."""

    kind: str
    text: str
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Atom:
    """A bare word, with the position of its first character."""

    text: str
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class SList:
    """A parenthesised list, with the position of its opening ``(``."""

    items: tuple[Node, ...]
    line: int
    col: int


Node = Atom | SList


def tokenize(text: str) -> Iterator[Token]:
    """Yield the tokens of ``text``, ending with one ``eof`` token."""
    i, n = 0, len(text)
    line, line_start = 1, 0
    while i < n:
        ch = text[i]
        if ch == "\n":
            i += 1
            line, line_start = line + 1, i
        elif ch.isspace():
            i += 1
        elif ch == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif ch in "()":
            yield Token(ch, ch, line, i - line_start + 1)
            i += 1
        else:
            start = i
            while i < n and not text[i].isspace() and text[i] not in _DELIMS:
                i += 1
            yield Token("atom", text[start:i], line, start - line_start + 1)
    yield Token("eof", "", line, n - line_start + 1)


def read(text: str, path: str = "<string>") -> list[Node]:
    """Read every top-level node of ``text``; raise BDDLSyntaxError on unbalanced parentheses."""
    top: list[Node] = []
    stack: list[tuple[Token, list[Node]]] = []
    for tok in tokenize(text):
        if tok.kind == "(":
            stack.append((tok, []))
        elif tok.kind == ")":
            if not stack:
                raise BDDLSyntaxError(
                    "unexpected ')' with no matching '('", path, tok.line, tok.col
                )
            opener, items = stack.pop()
            node = SList(tuple(items), opener.line, opener.col)
            (stack[-1][1] if stack else top).append(node)
        elif tok.kind == "atom":
            (stack[-1][1] if stack else top).append(Atom(tok.text, tok.line, tok.col))
        elif stack:
            opener = stack[-1][0]
            raise BDDLSyntaxError(
                f"expected ')' to close '(' opened at {opener.line}:{opener.col},"
                " found end of file",
                path,
                tok.line,
                tok.col,
            )
    return top


def leading_comments(text: str) -> str:
    """Return the ``;`` comment block before the first code in ``text``.

    Each line loses its leading ``;`` and one following space, and trailing whitespace;
    blank lines are skipped; lines are joined with ``"\\n"``.
    """
    lines: list[str] = []
    for raw in text.splitlines():
        stripped = raw.strip()
        if not stripped:
            continue
        if not stripped.startswith(";"):
            break
        body = stripped[1:]
        if body.startswith(" "):
            body = body[1:]
        lines.append(body.rstrip())
    return "\n".join(lines)
