"""The scene's errors: what cannot be built, placed, rendered, seen or looked up."""

from __future__ import annotations

from occbench.errors import OccbenchError


class VisibilityError(OccbenchError, ValueError):
    """A target the scene cannot resolve (no such instance, part or site)."""


class RenderError(OccbenchError, RuntimeError):
    """Offscreen rendering is not set up the way occbench needs."""


class CameraError(OccbenchError, ValueError):
    """A camera spec that cannot be realised."""


class SceneError(OccbenchError, ValueError):
    """A scene that cannot be built from its problem."""


class PlacementError(OccbenchError, RuntimeError):
    """An object that cannot be placed in its region without collision."""

    def __init__(self, instance: str, region: str, tries: int) -> None:
        super().__init__(
            f"cannot place {instance!r} in region {region!r} without collision after "
            f"{tries} tries: widen the region's :ranges or move what overlaps it"
        )
        self.instance = instance
        self.region = region


class CueError(OccbenchError, ValueError):
    """A task whose critical cue cannot be located."""
