"""Derive the unoccluded twins of the occlusion tasks (issue 30): tasks/twins/<stem>.bddl.

A twin is its task's file with the occluder's region moved (``MOVES``, one row per task)
so that the agent view sees the critical cue; instruction, cue regions, objects, goal
and everything else are the task's own. The twins ship beside the suite, not in it:
``tasks/twins/suite.json`` is a companion folder (``"listed": false``) with two looks,
``twin-lite`` (built-in objects, as ``occlusion-lite``) and ``twin`` (LIBERO's, as
``occlusion``), ids ``twin-lite/<stem>`` and ``twin/<stem>``; each twin's max steps are its
task's (the same budget), and the scripted expert plays the task's plan (same stem).

Re-derive after a layout change on main, then remake the init states and re-measure:

    python tools/make_twins.py                      # rewrite tasks/twins from tasks/occlusion
    python tools/make_twins.py --check              # exit 1 when a twin is stale
    nice -n 19 occbench init-states --count 50 --tasks twin-lite/scene2_bowl,...
    nice -n 19 occbench certify twin-lite/scene2_bowl --visible --states 3 --record

A task whose row is empty has no twin (the reason is in ``NO_TWIN``). A measured
visibility record (``certify --visible --record``) is kept only while the twin's file is
unchanged (its sha256).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "tasks" / "occlusion"
TWINS = ROOT / "tasks" / "twins"
LOOKS = {  # twin look -> (the task look it doubles, its init-state folder, provider)
    "twin": ("occlusion", "init_states/libero", "libero"),
    "twin-lite": ("occlusion-lite", "init_states", "builtin"),
}


@dataclass(frozen=True)
class Move:
    """One occluder moved: its region's new ranges (x0 y0 x1 y1, table frame) and why."""

    region: str
    ranges: tuple[float, float, float, float]
    why: str


MOVES: dict[str, tuple[Move, ...]] = {
    # task stem: the occluders' regions in the twin (the task's own values in `why`)
    "scene2_bowl": (
        Move(
            "cabinet_region",
            (0.11, 0.39, 0.13, 0.41),
            "the cabinet (and the box on it) from y -0.27 to y +0.40: off the camera's line to "
            "the left plate, beyond the right plate",
        ),
    ),
    "scene4_wine": (
        Move(
            "cabinet_region",
            (0.08, -0.46, 0.10, -0.44),
            "the cabinet (and the box on it) from y +0.22 to y -0.45: off the camera's line to "
            "the rack, beyond the front bottle",
        ),
    ),
    "scene4_drawer": (
        Move(
            "cabinet_region",
            (0.01, 0.34, 0.03, 0.36),
            "the cabinet (the goal's drawer, same yaw) from y -0.20 to y +0.35",
        ),
        Move(
            "box_region",
            (0.27, 0.11, 0.29, 0.13),
            "the storage box from y -0.08 to y +0.12; both off the camera's line to the left bowl",
        ),
    ),
    "scene7_mug": (
        Move(
            "microwave_region",
            (0.06, -0.46, 0.08, -0.44),
            "the microwave from y +0.37 to y -0.45: off the camera's line to the plate",
        ),
    ),
    "scene8_moka": (
        Move(
            "microwave_region",
            (0.30, -0.45, 0.30, -0.45),
            "the microwave from (0.09, -0.27) to (0.30, -0.45): towards the camera and aside, "
            "below and off its line to the stove's knob",
        ),
    ),
    "scene1_bowl": (),
}
NO_TWIN = {
    "scene1_bowl": "the cue is the drawer front of the cabinet the agent view looks at from "
    "behind: its own body hides it, and turning the cabinet to the camera turns the drawer "
    "away from the robot; no occluder to move",
}

_REGION = r"\(\s*{name}\s+\(:target\s+[^)]+\)\s+\(:ranges\s+\(\(([^)]*)\)\)\)"


class TwinError(ValueError):
    """A twin that cannot be derived from its task's file."""


def twin_text(stem: str, text: str, moves: tuple[Move, ...]) -> str:
    """The twin's file: ``text`` with each move's region moved and a note in its sheet."""
    from occbench.bddl import parse_string

    out = text
    for move in moves:
        out = _moved(stem, out, move)
    said = (
        f"Twin (tools/make_twins.py, issue 30): the unoccluded twin of "
        f"tasks/occlusion/{stem}.bddl, identical but for "
        + "; ".join(f"{m.region}: {m.why}" for m in moves)
        + ". Beside the suite, not in it: the reference of the occlusion gap."
    )
    lines = textwrap.wrap(said, 84)
    note = "".join(f"; {lines[0]}\n" if i == 0 else f";   {line}\n" for i, line in enumerate(lines))
    first, rest = out.split("\n", 1)
    out = f"{first}\n{note}{rest}"
    source, twin = parse_string(text), parse_string(out)
    for move in moves:
        moved = [r for r in twin.regions if r.name == move.region]
        if not moved or tuple(moved[0].ranges[0]) != move.ranges:
            raise TwinError(f"{stem}: the twin's {move.region} did not take {move.ranges}")
    if source.language != twin.language or source.goal != twin.goal:
        raise TwinError(f"{stem}: the twin's instruction or goal differs from the task's")
    return out


def _moved(stem: str, text: str, move: Move) -> str:
    """``text`` with ``move.region``'s ranges replaced."""
    pattern = re.compile(_REGION.format(name=re.escape(move.region)))
    found = pattern.findall(text)
    if len(found) != 1:
        raise TwinError(f"tasks/occlusion/{stem}.bddl: no single region {move.region!r} to move")
    ranges = " ".join(f"{v:g}" for v in move.ranges)
    return pattern.sub(lambda m: m.group(0).replace(f"(({m.group(1)}))", f"(({ranges}))"), text)


def suite_doc(texts: dict[str, str], old: dict) -> dict:
    """The twins' ``suite.json``: per look each twin's max steps (its task's) and provenance."""
    source = json.loads((SOURCE / "suite.json").read_text())
    looks = {}
    for look, (of, states, provider) in LOOKS.items():
        tasks = {}
        for stem, text in texts.items():
            task = source["looks"][of]["tasks"][stem]
            sha = hashlib.sha256(text.encode()).hexdigest()
            entry = {"max_steps": task["max_steps"], "twin_of": _id(of, stem), "sha256": sha}
            kept = old.get("looks", {}).get(look, {}).get("tasks", {}).get(stem, {})
            if kept.get("visible", {}).get("sha256") == sha:
                entry["visible"] = kept["visible"]
            tasks[stem] = entry
        looks[look] = {
            "about": f"unoccluded twins of {of}'s tasks (ids {look}/<stem>)",
            "bare_ids": False, "init_states": states, "provider": provider,
            "twin_of": of, "tasks": tasks,
        }  # fmt: skip
    return {
        "suite": "twins",
        "listed": False,
        "about": "made by tools/make_twins.py from tasks/occlusion; not part of the benchmark",
        "max_steps_rule": "the twinned task's max steps",
        "no_twin": {k: NO_TWIN[k] for k in sorted(NO_TWIN)},
        "looks": looks,
    }


def _id(look: str, stem: str) -> str:
    return stem if look == "occlusion-lite" else f"{look}/{stem}"


def derive() -> tuple[dict[str, str], dict]:
    """Every twin's text and the twins' ``suite.json``, from today's task files."""
    texts = {
        stem: twin_text(stem, (SOURCE / f"{stem}.bddl").read_text(), moves)
        for stem, moves in sorted(MOVES.items())
        if moves
    }
    path = TWINS / "suite.json"
    old = json.loads(path.read_text()) if path.is_file() else {}
    return texts, suite_doc(texts, old)


def main(argv: list[str] | None = None) -> int:
    """Write (or ``--check``) tasks/twins from tasks/occlusion."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 when tasks/twins is stale")
    args = p.parse_args(argv)
    try:
        texts, doc = derive()
    except TwinError as exc:
        print(f"make_twins: {exc}", file=sys.stderr)
        return 2
    files = {TWINS / f"{s}.bddl": t for s, t in texts.items()}
    files[TWINS / "suite.json"] = json.dumps(doc, indent=2, sort_keys=True) + "\n"
    stale = [p for p, t in files.items() if not p.is_file() or p.read_text() != t]
    if args.check:
        for p in stale:
            print(f"stale: {p.relative_to(ROOT)}")
        return 1 if stale else 0
    from occbench.atomic import write_atomic

    TWINS.mkdir(parents=True, exist_ok=True)
    for p, t in files.items():
        write_atomic(p, t)
    for p in stale:
        print(f"wrote {p.relative_to(ROOT)}")
    if any(p.suffix == ".bddl" for p in stale):
        ids = ",".join(f"{look}/{s}" for look in LOOKS for s in texts)
        print(f"now remake their init states: occbench init-states --count 50 --tasks {ids}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
