"""View-prefixed prompts, as the paper's appendix A: ``predict {view} view and {instruction}``.

Camera names follow occbench's ring (``ring_060`` for 60 degrees, ``overhead``); the
prompt renders them as the paper does (``60deg``, ``overhead``).
"""

from __future__ import annotations

import re

from occbench.policies.univiewvla.errors import AuxViewError

_RING = re.compile(r"ring_(\d{3})")


def view_label(camera: str) -> str:
    """The prompt word of an auxiliary camera: ``ring_060`` -> ``60deg``, ``overhead`` -> itself."""
    if camera == "overhead":
        return "overhead"
    match = _RING.fullmatch(camera)
    if match is None or int(match.group(1)) >= 360:
        raise AuxViewError(
            f"camera {camera!r} is not an auxiliary view; expected 'overhead' or a ring "
            "camera 'ring_DDD' (degrees 000-359, e.g. 'ring_060')"
        )
    return f"{int(match.group(1))}deg"


def view_prompt(camera: str, instruction: str) -> str:
    """``predict {view} view and {instruction}``, e.g. ``predict 60deg view and put the ...``."""
    return f"predict {view_label(camera)} view and {_clean(instruction)}"


def task_prompt(camera: str | None, instruction: str) -> str:
    """The view prompt for an auxiliary view, the bare instruction when there is none."""
    return _clean(instruction) if camera is None else view_prompt(camera, instruction)


def _clean(instruction: str) -> str:
    text = " ".join(instruction.split())
    if not text:
        raise AuxViewError("the instruction is empty; pass the task's language instruction")
    return text
