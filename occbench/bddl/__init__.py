"""Reader and writer for LIBERO's BDDL dialect (``(define (problem ...) ...)`` task files).

>>> from occbench.bddl import parse_string, to_bddl
>>> problem = parse_string(text)          # doctest: +SKIP
>>> parse_string(to_bddl(problem)) == problem  # doctest: +SKIP
True
"""

from occbench.bddl.errors import BDDLError, BDDLErrors, BDDLReferenceError, BDDLSyntaxError
from occbench.bddl.problem import (
    KNOWN_PREDICATES,
    CriticalCue,
    ObjectDecl,
    Predicate,
    Problem,
    Region,
    SourceSpan,
    canonical_predicate,
)
from occbench.bddl.reader import check_references, critical_cue, parse_file, parse_string
from occbench.bddl.writer import to_bddl

__all__ = [
    "KNOWN_PREDICATES",
    "BDDLError",
    "BDDLErrors",
    "BDDLReferenceError",
    "BDDLSyntaxError",
    "CriticalCue",
    "ObjectDecl",
    "Predicate",
    "Problem",
    "Region",
    "SourceSpan",
    "canonical_predicate",
    "critical_cue",
    "check_references",
    "parse_file",
    "parse_string",
    "to_bddl",
]
