"""Reader and writer for LIBERO's BDDL dialect (``(define (problem ...) ...)`` task files).

>>> from occbench.bddl import parse_string, to_bddl
>>> problem = parse_string(text)          # doctest: +SKIP
>>> parse_string(to_bddl(problem)) == problem  # doctest: +SKIP
True
"""

from occbench.bddl.errors import BDDLError, BDDLErrors, BDDLReferenceError, BDDLSyntaxError
from occbench.bddl.problem import (
    KNOWN_PREDICATES,
    ObjectDecl,
    Predicate,
    Problem,
    Region,
    SourceSpan,
    canonical_predicate,
)
from occbench.bddl.reader import check_references, parse_file, parse_string
from occbench.bddl.writer import to_bddl

__all__ = [
    "KNOWN_PREDICATES",
    "BDDLError",
    "BDDLErrors",
    "BDDLReferenceError",
    "BDDLSyntaxError",
    "ObjectDecl",
    "Predicate",
    "Problem",
    "Region",
    "SourceSpan",
    "canonical_predicate",
    "check_references",
    "parse_file",
    "parse_string",
    "to_bddl",
]
