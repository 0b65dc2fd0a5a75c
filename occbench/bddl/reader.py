"""Read LIBERO-dialect BDDL text into a :class:`~occbench.bddl.problem.Problem`.

The text is tokenized and read by :mod:`occbench.bddl.sexpr`; nothing is evaluated.
Structural problems raise :class:`BDDLSyntaxError` (the first one found); name problems
are collected by :func:`check_references` and raised together.
"""

from __future__ import annotations

import hashlib
import os
import re
from typing import Any

from occbench.bddl.errors import BDDLErrors, BDDLSyntaxError
from occbench.bddl.problem import (
    KNOWN_PREDICATES,
    CriticalCue,
    ObjectDecl,
    Predicate,
    Problem,
    Raw,
    Region,
    SourceSpan,
    canonical_predicate,
    check_references,
    predicate_arity,
)
from occbench.bddl.sexpr import Atom, Node, SList, leading_comments, read

__all__ = ["check_references", "parse_file", "parse_string"]

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_SECTIONS = (
    ":domain", ":requirements", ":language", ":scene_properties", ":regions",
    ":fixtures", ":objects", ":obj_of_interest", ":init", ":goal",
)  # fmt: skip
_REQUIRED = (":domain", ":objects", ":goal")
_REGION_ATTRS = (":target", ":ranges", ":yaw_rotation", ":rgba")
_CONNECTIVES = frozenset({"or", "not", "imply", "exists", "forall", "when"})


def _found(node: Node) -> str:
    return f"{node.text!r}" if isinstance(node, Atom) else "a list"


def _head(node: Node) -> str | None:
    """The lower-cased first atom of a list node, or None."""
    if isinstance(node, SList) and node.items and isinstance(node.items[0], Atom):
        return node.items[0].text.lower()
    return None


class _Reader:
    """Turns the nodes of one file into Problem fields, raising at the first error."""

    def __init__(self, path: str):
        self.path = path

    def error(self, node: Node | SourceSpan, message: str) -> BDDLSyntaxError:
        return BDDLSyntaxError(message, self.path, node.line, node.col)

    def atom(self, node: Node, what: str) -> str:
        if not isinstance(node, Atom):
            raise self.error(node, f"expected {what}, found a list")
        return node.text.lower()

    def slist(self, node: Node, what: str) -> SList:
        if not isinstance(node, SList):
            raise self.error(node, f"expected {what}, found {_found(node)}")
        return node

    def numbers(self, node: Node, count: int, where: str, shape: str) -> tuple[float, ...]:
        items = self.slist(node, f"a list {shape} in {where}").items
        if len(items) != count:
            raise self.error(
                node, f"expected {count} numbers {shape} in {where}, found {len(items)}"
            )
        for item in items:
            if not (isinstance(item, Atom) and _NUMBER.fullmatch(item.text)):
                raise self.error(item, f"expected a number in {where}, found {_found(item)}")
        return tuple(float(item.text) for item in items)  # type: ignore[union-attr]

    def check_interval(self, node: Node, key: str, values: tuple[float, ...]) -> None:
        """A range ``(xmin ymin xmax ymax)`` or a yaw ``(lo hi)`` that can be drawn from."""
        shown = "(" + " ".join(f"{v:g}" for v in values) + ")"
        if key == ":ranges":
            xmin, ymin, xmax, ymax = values
            if xmin > xmax or ymin > ymax:
                raise self.error(node, f"inverted range {shown}: needs xmin <= xmax, ymin <= ymax")
            if max(abs(v) for v in values) > MAX_RANGE_M:
                raise self.error(node, f"range {shown} reaches beyond {MAX_RANGE_M:g} m")
        else:
            lo, hi = values
            if lo > hi:
                raise self.error(node, f"inverted yaw range {shown}: needs lo <= hi")
            if max(abs(lo), abs(hi)) > MAX_YAW_RAD:
                raise self.error(node, f"yaw {shown} is beyond +-2 pi radians")

    def region(self, node: Node) -> Region:
        entry = self.slist(node, "a region like (NAME (:target T) ...)")
        if not entry.items:
            raise self.error(entry, "expected a region name, found an empty list")
        name = self.atom(entry.items[0], "a region name")
        fields: dict[str, Any] = {}
        for attr in entry.items[1:]:
            key = _head(attr)
            if key not in _REGION_ATTRS:
                found, known = repr(key) if key else _found(attr), " ".join(_REGION_ATTRS)
                raise self.error(attr, f"expected a region attribute ({known}), found {found}")
            if key in fields:
                raise self.error(attr, f"region {name!r} has {key} twice")
            items = attr.items  # type: ignore[union-attr]
            if len(items) != 2:
                raise self.error(attr, f"expected one value after {key}, found {len(items) - 1}")
            if key == ":target":
                fields[key] = self.atom(items[1], "a target name after :target")
            elif key == ":rgba":
                fields[key] = self.numbers(items[1], 4, key, "(r g b a)")
            else:
                count, shape = (4, "(xmin ymin xmax ymax)") if key == ":ranges" else (2, "(lo hi)")
                outer = self.slist(items[1], f"a list of {shape} lists after {key}")
                fields[key] = tuple(self.numbers(n, count, key, shape) for n in outer.items)
                for n, values in zip(outer.items, fields[key], strict=True):
                    self.check_interval(n, key, values)
        if ":target" not in fields:
            raise self.error(entry, f"region {name!r} has no :target")
        span = SourceSpan(entry.line, entry.col)
        return Region(
            name, fields[":target"], fields.get(":ranges", ()),
            fields.get(":yaw_rotation", ()), fields.get(":rgba"), span,
        )  # fmt: skip

    def typed_list(self, items: tuple[Node, ...], fixture: bool) -> tuple[ObjectDecl, ...]:
        out: list[ObjectDecl] = []
        pending: list[Atom] = []
        i = 0
        while i < len(items):
            item = items[i]
            text = self.atom(item, "an instance name")
            if text != "-":
                pending.append(item)  # type: ignore[arg-type]
                i += 1
                continue
            if not pending:
                raise self.error(item, "expected instance names before '-'")
            if i + 1 >= len(items):
                raise self.error(item, "expected a category after '-', found end of section")
            category = self.atom(items[i + 1], "a category after '-'")
            if category == "-":
                raise self.error(items[i + 1], "expected a category after '-', found '-'")
            out.extend(
                ObjectDecl(a.text.lower(), category, fixture, SourceSpan(a.line, a.col))
                for a in pending
            )
            pending = []
            i += 2
        if pending:
            raise self.error(pending[0], f"expected '- category' after {pending[-1].text!r}")
        return tuple(out)

    def predicate(self, node: Node, where: str) -> Predicate:
        pred = self.slist(node, f"a predicate like (On a b) in {where}")
        raw = _head(pred)
        if raw is None:
            raise self.error(pred, f"expected a predicate name in {where}")
        if raw in _CONNECTIVES:
            raise self.error(pred, f"only conjunctions (And ...) are supported, found {raw!r}")
        name = canonical_predicate(raw)
        if name is None:
            known = " ".join(KNOWN_PREDICATES)
            raise self.error(
                pred.items[0],
                f"unknown predicate {pred.items[0].text!r} in {where}; known predicates: {known}",  # type: ignore[union-attr]
            )
        args = tuple(self.atom(a, f"an argument of {name}") for a in pred.items[1:])
        if len(args) != predicate_arity(name):
            raise self.error(
                pred, f"{name} takes {predicate_arity(name)} argument(s), found {len(args)}"
            )
        return Predicate(name, args, SourceSpan(pred.line, pred.col))

    def conjunction(self, nodes: tuple[Node, ...], where: str, depth: int = 0) -> list[Predicate]:
        out: list[Predicate] = []
        for node in nodes:
            if _head(node) != "and":
                out.append(self.predicate(node, where))
            elif depth >= 2:
                raise self.error(node, f"'And' nested too deeply in {where}")
            else:
                out.extend(self.conjunction(node.items[1:], where, depth + 1))  # type: ignore[union-attr]
        return out

    def raw(self, node: Node) -> Raw:
        if isinstance(node, Atom):
            return node.text.lower()
        return tuple(self.raw(n) for n in node.items)

    def sections(self, define: SList) -> dict[str, SList]:
        sections: dict[str, SList] = {}
        for node in define.items[2:]:
            key = _head(node)
            if key not in _SECTIONS:
                found = repr(key) if key else _found(node)
                known = " ".join(_SECTIONS)
                raise self.error(node, f"unknown section {found}; expected one of {known}")
            if key in sections:
                prev = sections[key]
                raise self.error(
                    node, f"section {key} appears twice (first at {prev.line}:{prev.col})"
                )
            sections[key] = node  # type: ignore[assignment]
        missing = [k for k in _REQUIRED if k not in sections]
        if missing:
            noun = "section" if len(missing) == 1 else "sections"
            raise self.error(define, f"missing required {noun} {', '.join(missing)}")
        return sections

    def problem(self, nodes: list[Node], text: str, sha: str) -> Problem:
        if not nodes:
            raise BDDLSyntaxError(
                "expected '(define (problem NAME) ...)', found end of file", self.path, 1, 1
            )
        define = nodes[0]
        if _head(define) != "define":
            raise self.error(
                define, f"expected '(define (problem NAME) ...)', found {_found(define)}"
            )
        if len(nodes) > 1:
            raise self.error(nodes[1], "unexpected text after the end of (define ...)")
        assert isinstance(define, SList)
        head = define.items[1] if len(define.items) > 1 else define
        if _head(head) != "problem" or len(head.items) != 2:  # type: ignore[union-attr]
            raise self.error(head, "expected '(problem NAME)' after 'define'")
        name = head.items[1]  # type: ignore[union-attr]
        if not isinstance(name, Atom):
            raise self.error(name, "expected a problem name, found a list")
        sections = self.sections(define)
        domain = sections[":domain"].items
        if len(domain) != 2:
            raise self.error(sections[":domain"], "expected one domain name after :domain")
        domain_name = self.atom(domain[1], "a domain name")
        if domain_name != "robosuite":
            raise self.error(domain[1], f"unsupported domain {domain_name!r}; expected 'robosuite'")

        def items(key: str) -> tuple[Node, ...]:
            return sections[key].items[1:] if key in sections else ()

        goal_nodes = items(":goal")
        if len(goal_nodes) != 1:
            raise self.error(
                sections[":goal"],
                f"expected one formula like (And ...) in :goal, found {len(goal_nodes)}",
            )
        goal = self.conjunction(goal_nodes, ":goal")
        if not goal:
            raise self.error(sections[":goal"], "empty :goal")
        interest = items(":obj_of_interest")
        return Problem(
            name=name.text,
            domain=domain_name,
            language=" ".join(self.atom(n, "a word in :language") for n in items(":language")),
            regions=tuple(self.region(n) for n in items(":regions")),
            fixtures=self.typed_list(items(":fixtures"), True),
            objects=self.typed_list(items(":objects"), False),
            obj_of_interest=tuple(self.atom(n, "a name in :obj_of_interest") for n in interest),
            init=tuple(self.conjunction(items(":init"), ":init")),
            goal=tuple(goal),
            scene_properties=tuple(self.raw(n) for n in items(":scene_properties")),
            requirements=tuple(self.raw(n) for n in items(":requirements")),
            sheet=(sheet := leading_comments(text)),
            critical_cue=critical_cue(sheet),
            sha256=sha,
            path=self.path,
            span=SourceSpan(define.line, define.col),
            interest_spans=tuple(SourceSpan(n.line, n.col) for n in interest),
        )


MAX_FILE_BYTES = 1 << 20
"""The largest task file read (LIBERO's largest is about 4 KiB)."""
MAX_RANGE_M = 5.0
"""How far from its target's centre a region may reach (metres)."""
MAX_YAW_RAD = 2 * 3.141592653589793 + 1e-9


CUE = re.compile(r"critical cue:\s*(?:part\s+(?P<part>\w+)\s+of\s+)?(?P<instance>\w+)", re.I)
"""The sheet's ``Critical cue: [part <part> of] <instance>`` line."""


def critical_cue(sheet: str) -> CriticalCue | None:
    """The critical cue a sheet names, or None when it names none."""
    m = CUE.search(sheet)
    if not m:
        return None
    return CriticalCue(m.group("instance").lower(), m.group("part") or None)


def parse_string(text: str, path: str = "<string>", *, check: bool = True) -> Problem:
    """Parse BDDL ``text``; ``sha256`` is that of the UTF-8 encoded text.

    Raises BDDLSyntaxError at the first structural error, then (if ``check``) the single
    reference error or a BDDLErrors holding all of them.
    """
    return _parse(text, path, hashlib.sha256(text.encode("utf-8")).hexdigest(), check)


def parse_file(path: str | os.PathLike[str], *, check: bool = True) -> Problem:
    """Parse the BDDL file at ``path``; ``sha256`` is that of the file's bytes."""
    name = os.fspath(path)
    with open(name, "rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise BDDLSyntaxError(
            f"file is larger than {MAX_FILE_BYTES // 1024} KiB: not a task file", name, 1, 1
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BDDLSyntaxError(
            f"file is not UTF-8 text ({exc.reason} at byte {exc.start})", name, 1, 1
        ) from None
    return _parse(text, name, hashlib.sha256(data).hexdigest(), check)


def _parse(text: str, path: str, sha: str, check: bool) -> Problem:
    text = text.removeprefix("\ufeff").replace("\r\n", "\n").replace("\r", "\n")
    reader = _Reader(path)
    problem = reader.problem(read(text, path), text, sha)
    if check:
        errors = check_references(problem)
        if len(errors) == 1:
            raise errors[0]
        if errors:
            raise BDDLErrors(errors)
    return problem
