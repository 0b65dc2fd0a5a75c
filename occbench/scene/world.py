"""Worlds: which object provider and which arena a problem is built with.

A world is an object provider plus the arenas that go with it, one per BDDL problem
name (``LIBERO_Kitchen_Tabletop_Manipulation`` ...). Arenas register through the
entry-point group ``occbench.arenas``: each entry point, named after its world (its
provider's name), loads a mapping from lower-cased problem name to an
:class:`ArenaSpec`. The built-in world has one arena, occbench's flat kitchen table,
for every problem name.

Which world a problem gets (``choose_world``), first match wins:

1. the provider asked for;
2. the provider of the task suite whose file it is: a suite registered under
   ``occbench.task_suites`` that has a ``provider`` attribute (LIBERO's suites:
   ``libero``) claims its own files, so LIBERO's 130 files build in LIBERO's world even
   when they use only categories the built-in library also has;
3. the first provider, in entry-point order, that knows every category the problem
   declares (``builtin`` first, so occbench's own tasks keep their models and init
   states).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from importlib.metadata import entry_points
from pathlib import Path
from typing import Literal

from robosuite.models.arenas import Arena

from occbench.bddl import Problem
from occbench.objects import registry
from occbench.objects.base import ObjectLibraryError
from occbench.scene.cameras import AGENTVIEW, CameraSpec
from occbench.scene.index import TABLE_TOP_Z, SceneError

SUITES_GROUP = "occbench.task_suites"
"""Task suites; one with a ``provider`` attribute claims its task files for that world."""
GROUP = "occbench.arenas"
"""The entry-point group arenas register under (name: the world; value: a mapping)."""
BUILTIN = "builtin"


@dataclass(frozen=True)
class ArenaSpec:
    """How one problem's workspace is built and where things go on it.

    Attributes:
        name: a short name for messages (``libero_kitchen_table``).
        make: builds the robosuite arena (a fresh one per model).
        workspace: the body of the surface things stand on (``kitchen_table``, ``table``,
            ``floor``): the instance a table region's ``On`` must touch.
        workspace_names: the BDDL names that mean this workspace (instances and region
            targets such as ``main_table``); they are the arena, not objects.
        origin: the point region ranges are relative to: (x, y) of the workspace centre
            and z of its top surface.
        robot_base: the robot's base position.
        agentview: the agent-view camera of this arena.
        placement: ``"occbench"`` (footprint rectangles, fixtures drawn from the layout
            seed) or ``"libero"`` (LIBERO's samplers: fixtures at their region's centre,
            objects by horizontal radius, LIBERO's rotations and z offsets).
        fixture_z: added to ``origin`` z for a fixture's bottom (LIBERO: 0.01 - table
            thickness).
        object_z: added to ``origin`` z for a movable object's bottom on a table region.
        keep_inside: objects' horizontal radius kept inside a table region's ranges
            (LIBERO's ``TableRegionSampler``), not only their centre.
        robot_mount: robosuite base type of the robot (``NullMount``: the arm on the
            floor, as LIBERO's ``OnTheGroundPanda``); None: the robot's default mount.
        robot_init_qpos: the arm's joint positions at reset; None: robosuite's.
        robot_look: how the robot is drawn unless the env is told (``simple``: its
            collision meshes, ``mesh``: its visual meshes, as LIBERO draws it).
        finish: edits the whole model's XML (``<mujoco>``) once it is assembled: how
            the world is drawn (LIBERO's: ``occbench.libero.look.apply``); None: nothing.
    """

    name: str
    make: Callable[[], Arena]
    workspace: str
    workspace_names: frozenset[str]
    origin: tuple[float, float, float] = (0.0, 0.0, TABLE_TOP_Z)
    robot_base: tuple[float, float, float] = (-0.66, 0.0, 0.0)
    agentview: CameraSpec = AGENTVIEW
    placement: Literal["occbench", "libero"] = "occbench"
    fixture_z: float = 0.0
    object_z: float = 0.0
    keep_inside: bool = False
    robot_mount: str | None = None
    robot_init_qpos: tuple[float, ...] | None = None
    robot_look: str = "simple"
    finish: Callable[[ET.Element], None] | None = None


@dataclass(frozen=True)
class World:
    """The provider and arena one problem is built with."""

    provider: str
    arena: ArenaSpec


class KitchenTableArena(Arena):
    """occbench's kitchen tabletop arena (assets/kitchen_table.xml)."""

    def __init__(self) -> None:
        path = resources.files("occbench.scene") / "assets" / "kitchen_table.xml"
        super().__init__(str(path))


def _builtin_arena() -> Arena:
    return KitchenTableArena()


BUILTIN_WORKSPACES = frozenset(
    {"kitchen_table", "main_table", "living_room_table", "study_table", "coffee_table", "table"}
)
BUILTIN_ARENA = ArenaSpec(
    name="occbench_kitchen_table",
    make=_builtin_arena,
    workspace="kitchen_table",
    workspace_names=BUILTIN_WORKSPACES,
)
"""occbench's flat kitchen table: every problem of the built-in world."""


@lru_cache(maxsize=1)
def _registered() -> Mapping[str, Mapping[str, ArenaSpec]]:
    found: dict[str, Mapping[str, ArenaSpec]] = {}
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        try:
            found.setdefault(ep.name, ep.load())
        except Exception as exc:  # a broken plugin names itself
            raise SceneError(f"arena entry point {ep.value!r}: {exc}") from exc
    return found


@lru_cache(maxsize=1)
def _suite_providers() -> Mapping[str, str]:
    """``{resolved task file: provider}`` for every suite that names its provider."""
    found: dict[str, str] = {}
    for ep in entry_points(group=SUITES_GROUP):
        try:
            suite = ep.load()()
            wanted = getattr(suite, "provider", None)
            if wanted is None:
                continue
            files = suite.task_files()
        except Exception:  # a suite whose data is not on this machine claims nothing
            continue
        for path in files.values():
            found.setdefault(str(Path(path).resolve()), wanted)
    return found


def arena_for(world: str, problem_name: str) -> ArenaSpec:
    """The arena of ``world`` for a problem name; the built-in table for the built-in world."""
    arenas = _registered().get(world)
    if arenas is None:
        if world == BUILTIN or world not in _registered():
            return BUILTIN_ARENA
    spec = arenas.get(problem_name.lower()) if arenas else None
    if spec is None:
        known = ", ".join(sorted(arenas or ()))
        raise SceneError(
            f"world {world!r} has no arena for problem {problem_name!r}; known: {known}"
        )
    return spec


def is_workspace_name(name: str, arena: ArenaSpec) -> bool:
    """True for a name that means the arena's workspace (it is not an object)."""
    return name in arena.workspace_names


def choose_world(problem: Problem, provider: str | None = None) -> World:
    """The world a problem is built in: ``provider``'s, or the first that knows all its objects."""
    if provider is None and problem.path:
        provider = _suite_providers().get(str(Path(problem.path).resolve()))
    if provider is not None:
        if all(p.name != provider for p in registry.providers()):
            registry.find("", provider)  # raises the unknown-provider message
        return World(provider, arena_for(provider, problem.name))
    for candidate in registry.providers():
        try:
            arena = arena_for(candidate.name, problem.name)
        except SceneError:
            continue  # this world has no arena for the problem
        names = arena.workspace_names
        wanted = {
            d.category
            for d in problem.declarations
            if d.name not in names and d.category not in names
        }
        if wanted <= set(candidate.categories()):
            return World(candidate.name, arena)
    # no single provider knows everything: each category from the first that knows it
    for d in problem.declarations:
        if d.name not in BUILTIN_WORKSPACES and d.category not in BUILTIN_WORKSPACES:
            try:
                registry.find(d.category)
            except ObjectLibraryError as exc:
                raise SceneError(f"{exc} (instance {d.name})") from None
    return World("", BUILTIN_ARENA)
