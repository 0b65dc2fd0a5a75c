"""The instruction LIBERO gives a policy for one of its tasks: built from the file name.

LIBERO's benchmark and LeRobot's LIBERO env do not read a file's ``(:language ...)``:
they take the task's file name, drop the scene prefix of LIBERO-90 and LIBERO-10 names
(``KITCHEN_SCENE3_``, ``LIVING_ROOM_SCENE10_``, ...: upper-case words up to and
including ``SCENE<n>_``), and turn underscores into spaces. 29 of LIBERO's 130 files say
something else in their ``:language`` (other words, case, spacing), so a policy trained
on LIBERO's data is shown LIBERO's text, not the file's.
"""

from __future__ import annotations

import re
from pathlib import Path

SOURCE = "file name"
"""How a LIBERO suite's instructions are made (recorded in a run's manifest)."""

_SCENE_PREFIX = re.compile(r"^[A-Z0-9_]*?SCENE\d+_")
"""The upper-case scene prefix of a LIBERO-90 / LIBERO-10 file name."""


def libero_instruction(stem: str | Path) -> str:
    """LIBERO's instruction for the task file ``stem`` (a stem, a name or a path).

    >>> libero_instruction("KITCHEN_SCENE3_turn_on_the_stove.bddl")
    'turn on the stove'
    >>> libero_instruction("put_the_bowl_on_the_plate")
    'put the bowl on the plate'
    """
    name = Path(stem).name
    if name.endswith(".bddl"):
        name = name[: -len(".bddl")]
    return _SCENE_PREFIX.sub("", name, count=1).replace("_", " ")
