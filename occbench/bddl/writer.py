"""Write a :class:`~occbench.bddl.problem.Problem` back as canonical, indented BDDL.

The layout follows LIBERO's files; floats are written with ``repr`` so that
``parse_string(to_bddl(p)) == p``.
"""

from __future__ import annotations

from occbench.bddl.problem import ObjectDecl, Problem, Raw, Region

__all__ = ["to_bddl"]


def _nums(values: tuple[float, ...]) -> str:
    return "(" + " ".join(repr(float(v)) for v in values) + ")"


def _raw(item: Raw) -> str:
    if isinstance(item, str):
        return item
    return "(" + " ".join(_raw(i) for i in item) + ")"


def _region(region: Region) -> list[str]:
    lines = [f"    ({region.name}", f"      (:target {region.target})"]
    for key, values in ((":ranges", region.ranges), (":yaw_rotation", region.yaw_rotation)):
        if values:
            lines.append(f"      ({key} (")
            lines.extend(f"          {_nums(v)}" for v in values)
            lines.append("        )")
            lines.append("      )")
    if region.rgba is not None:
        lines.append(f"      (:rgba {_nums(region.rgba)})")
    lines.append("    )")
    return lines


def _typed(decls: tuple[ObjectDecl, ...]) -> list[str]:
    """One line per run of consecutive instances sharing a category."""
    lines: list[str] = []
    run: list[str] = []
    for i, decl in enumerate(decls):
        run.append(decl.name)
        if i + 1 == len(decls) or decls[i + 1].category != decl.category:
            lines.append(f"    {' '.join(run)} - {decl.category}")
            run = []
    return lines


def _section(key: str, body: list[str]) -> list[str]:
    return [f"  ({key}", *body, "  )"]


def to_bddl(problem: Problem) -> str:
    """Return ``problem`` as BDDL text: the sheet as ``;`` lines, then ``(define ...)``."""
    out: list[str] = []
    if problem.sheet:
        out.extend(f"; {line}".rstrip() for line in problem.sheet.split("\n"))
    out.append(f"(define (problem {problem.name})")
    out.append(f"  (:domain {problem.domain})")
    if problem.requirements:
        out.append(f"  (:requirements {' '.join(_raw(r) for r in problem.requirements)})")
    out.append(f"  (:language {problem.language})" if problem.language else "  (:language)")
    if problem.scene_properties:
        out.extend(
            _section(":scene_properties", [f"    {_raw(r)}" for r in problem.scene_properties])
        )
    if problem.regions:
        out.extend(_section(":regions", [line for r in problem.regions for line in _region(r)]))
    if problem.fixtures:
        out.extend(_section(":fixtures", _typed(problem.fixtures)))
    out.extend(_section(":objects", _typed(problem.objects)))
    if problem.obj_of_interest:
        out.extend(_section(":obj_of_interest", [f"    {n}" for n in problem.obj_of_interest]))
    out.extend(_section(":init", [f"    {p}" for p in problem.init]))
    out.extend(_section(":goal", ["    (And " + " ".join(str(p) for p in problem.goal) + ")"]))
    out.append(")")
    return "\n".join(out) + "\n"
