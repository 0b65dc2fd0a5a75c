"""Frozen, typed records for one parsed BDDL problem (LIBERO's dialect).

Every container is a tuple, so a :class:`Problem` is immutable and hashable. Source
positions, the path and the file hash are kept out of equality, so a problem read back
from :func:`occbench.bddl.to_bddl` output compares equal to the original.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from occbench.bddl.errors import BDDLError, BDDLReferenceError

__all__ = [
    "KNOWN_PREDICATES",
    "ObjectDecl",
    "Predicate",
    "Problem",
    "Raw",
    "Region",
    "SourceSpan",
    "canonical_predicate",
    "check_references",
    "predicate_arity",
]

# Canonical predicate names with their number of arguments (LIBERO's predicate table:
# libero/envs/predicates; its bddl files use On, In, Open, Close, Turnon, Turnoff).
_ARITY: tuple[tuple[str, int], ...] = (
    ("On", 2),
    ("In", 2),
    ("Open", 1),
    ("Close", 1),
    ("TurnOn", 1),
    ("TurnOff", 1),
    ("Up", 1),
)
KNOWN_PREDICATES: tuple[str, ...] = tuple(name for name, _ in _ARITY)
_CANONICAL = {name.lower(): name for name in KNOWN_PREDICATES}

Raw = str | tuple["Raw", ...]
"""Uninterpreted section content: an atom, or a tuple of nested raw items."""


def canonical_predicate(name: str) -> str | None:
    """Return the canonical spelling of predicate ``name`` (any case), or None if unknown."""
    return _CANONICAL.get(name.lower())


def predicate_arity(name: str) -> int:
    """Return the number of arguments of canonical predicate ``name``."""
    return dict(_ARITY)[name]


@dataclass(frozen=True, slots=True)
class SourceSpan:
    """A 1-based (line, column) position in the source text."""

    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.line}:{self.col}"


@dataclass(frozen=True, slots=True)
class Region:
    """One entry of ``:regions``: rectangles on ``target``, or a named site of it.

    ``ranges`` are ``(xmin, ymin, xmax, ymax)`` rectangles, ``yaw_rotation`` are
    ``(lo, hi)`` intervals in radians and ``rgba`` is an optional colour.
    """

    name: str
    target: str
    ranges: tuple[tuple[float, float, float, float], ...] = ()
    yaw_rotation: tuple[tuple[float, float], ...] = ()
    rgba: tuple[float, float, float, float] | None = None
    span: SourceSpan | None = field(default=None, compare=False, repr=False)

    @property
    def key(self) -> str:
        """The name other sections use for this region: ``<target>_<name>``."""
        return f"{self.target}_{self.name}"

    @property
    def is_site(self) -> bool:
        """True when the region has no ranges, so it names a site inside its target."""
        return not self.ranges


@dataclass(frozen=True, slots=True)
class ObjectDecl:
    """One declared instance of ``:fixtures`` (``fixture=True``) or ``:objects``."""

    name: str
    category: str
    fixture: bool
    span: SourceSpan | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Predicate:
    """One atom of ``:init`` or ``:goal``, e.g. ``Predicate("On", ("bowl_1", "plate_1"))``."""

    name: str
    args: tuple[str, ...]
    span: SourceSpan | None = field(default=None, compare=False, repr=False)

    def __str__(self) -> str:
        return "(" + " ".join((self.name, *self.args)) + ")"


@dataclass(frozen=True, slots=True)
class CriticalCue:
    """The object (or named part of one) a task hides from the deployed cameras.

    Read from the sheet's ``Critical cue: [part <part> of] <instance>`` line.
    """

    instance: str
    part: str | None = None

    def __str__(self) -> str:
        return f"{self.instance}.{self.part}" if self.part else self.instance


@dataclass(frozen=True, slots=True)
class Problem:
    """A whole BDDL problem; ``name`` keeps its original case, all other names are lower-case."""

    name: str
    domain: str = "robosuite"
    language: str = ""
    regions: tuple[Region, ...] = ()
    fixtures: tuple[ObjectDecl, ...] = ()
    objects: tuple[ObjectDecl, ...] = ()
    obj_of_interest: tuple[str, ...] = ()
    init: tuple[Predicate, ...] = ()
    goal: tuple[Predicate, ...] = ()
    scene_properties: tuple[Raw, ...] = ()
    requirements: tuple[Raw, ...] = ()
    sheet: str = ""
    critical_cue: CriticalCue | None = None
    sha256: str = field(default="", compare=False)
    path: str | None = field(default=None, compare=False)
    span: SourceSpan | None = field(default=None, compare=False, repr=False)
    interest_spans: tuple[SourceSpan, ...] = field(default=(), compare=False, repr=False)

    @property
    def problem_class(self) -> str:
        """The problem name as written, e.g. ``LIBERO_Kitchen_Tabletop_Manipulation``."""
        return self.name

    @property
    def name_key(self) -> str:
        """The problem name lower-cased, for comparisons."""
        return self.name.lower()

    @property
    def declarations(self) -> tuple[ObjectDecl, ...]:
        """All declared instances: fixtures first, then objects."""
        return self.fixtures + self.objects

    @property
    def region_keys(self) -> tuple[str, ...]:
        """The keys of all regions, in file order."""
        return tuple(r.key for r in self.regions)

    def _error(self, message: str) -> BDDLReferenceError:
        line, col = (self.span.line, self.span.col) if self.span else (0, 0)
        return BDDLReferenceError(message, self.path or "<string>", line, col)

    def region(self, key: str) -> Region:
        """Return the region called ``key`` (``<target>_<name>``); raise BDDLReferenceError."""
        for r in self.regions:
            if r.key == key:
                return r
        raise self._error(f"no region {key!r} in problem {self.name}")

    def declaration(self, name: str) -> ObjectDecl:
        """Return the fixture or object called ``name``; raise BDDLReferenceError."""
        for d in self.declarations:
            if d.name == name:
                return d
        raise self._error(f"no fixture or object {name!r} in problem {self.name}")

    def category_of(self, name: str) -> str:
        """Return the category of instance ``name``; raise BDDLReferenceError if undeclared."""
        return self.declaration(name).category

    def instances_of(self, category: str) -> tuple[str, ...]:
        """Return the names of all instances of ``category``, in file order."""
        return tuple(d.name for d in self.declarations if d.category == category)

    def is_known_name(self, name: str) -> bool:
        """True if ``name`` is an instance, a region key, or ``<instance>_<site>``."""
        instances = {d.name for d in self.declarations}
        if name in instances or name in self.region_keys:
            return True
        return any(name.startswith(inst + "_") and len(name) > len(inst) + 1 for inst in instances)


def check_references(problem: Problem) -> list[BDDLError]:
    """Return every name error in ``problem``, in file order (empty when all is well).

    Reports duplicated instance names and region keys, and names in :init, :goal and
    :obj_of_interest that are neither an instance, a region key nor ``<instance>_<site>``.
    Regions whose :target is undeclared are allowed (LIBERO's files have some).
    """
    path = problem.path or "<string>"
    errors: list[tuple[tuple[int, int], BDDLError]] = []

    def report(span: SourceSpan | None, message: str) -> None:
        line, col = (span.line, span.col) if span else (0, 0)
        errors.append(((line, col), BDDLReferenceError(message, path, line, col)))

    seen: dict[str, ObjectDecl] = {}
    for decl in problem.declarations:
        if decl.name in seen:
            report(
                decl.span,
                f"instance {decl.name!r} is declared twice (first at {seen[decl.name].span})",
            )
        seen.setdefault(decl.name, decl)
    keys: dict[str, Region] = {}
    for region in problem.regions:
        if region.key in keys:
            report(
                region.span,
                f"region {region.key!r} is defined twice (first at {keys[region.key].span})",
            )
        keys.setdefault(region.key, region)
    spans = problem.interest_spans or (None,) * len(problem.obj_of_interest)
    for name, span in zip(problem.obj_of_interest, spans, strict=False):
        if not problem.is_known_name(name):
            report(span, f"undeclared name {name!r} in :obj_of_interest")
    for where, preds in ((":init", problem.init), (":goal", problem.goal)):
        for pred in preds:
            for arg in pred.args:
                if not problem.is_known_name(arg):
                    report(pred.span, f"undeclared name {arg!r} in {pred} in {where}")
    errors.sort(key=lambda item: item[0])
    return [e for _, e in errors]
