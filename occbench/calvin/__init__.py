"""CALVIN: re-render CALVIN-format demonstrations from a camera ring with PyBullet.

``replay_calvin`` is the library form of ``occbench replay SPLIT --format calvin``: it
reads a CALVIN split (``episode_XXXXXXX.npz`` frames), restores each frame in the
user's ``calvin_env`` scene (its URDFs and YAML configs are read from the checkout; none
of its code is imported) and writes a LeRobot dataset with the recorded and the ring
views. Needs the ``calvin`` extra (pybullet).
"""

from __future__ import annotations

from typing import Any

from occbench.calvin.errors import CalvinError

__all__ = ["CalvinError", "CalvinReplayConfig", "replay_calvin"]

SCENES = ("A", "B", "C", "D")
"""CALVIN's four scenes (``occbench.calvin.scene`` builds them)."""
RENDERERS = ("auto", "egl", "tiny")
"""PyBullet renderers: EGL where its plugin loads (auto), egl, or tiny (CPU)."""


def __getattr__(name: str) -> Any:
    # the replay pulls in LeRobot; ``occbench.calvin.reference`` children must stay light
    if name in ("CalvinReplayConfig", "replay_calvin"):
        from occbench.calvin import run

        return getattr(run, name)
    raise AttributeError(name)
