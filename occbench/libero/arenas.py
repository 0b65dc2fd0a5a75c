"""LIBERO's scene arenas, one per BDDL problem name, with their floor and wall styles.

Each arena is LIBERO's scene file (``assets/scenes/libero_*_style.xml``) with the floor
and wall textures its problem class picks, and the table sized and placed as LIBERO's
``KitchenTableArena``/``TableArena`` do (the study and living-room tables stay where
their files put them, as in LIBERO). The numbers are LIBERO's problem classes'
(``libero/libero/envs/problems/*.py``): workspace offsets, fixture z offsets, robot
base offsets, agent-view cameras. ``ARENAS`` is the ``occbench.arenas`` entry point of
the ``libero`` world.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import partial
from pathlib import Path

import numpy as np
from robosuite.models.arenas import Arena

from occbench.libero import assets, look
from occbench.libero.provider import HIDDEN_GROUP
from occbench.scene.cameras import CameraSpec
from occbench.scene.world import ArenaSpec

FLOOR_STYLES = {
    "dark": "dark_floor_texture.png",
    "rustic": "rustic_floor.png",
    "light-gray": "light-gray-floor-tile.png",
    "white-marble": "white_marble_floor.png",
    "wood-plank": "seamless_wood_planks_floor.png",
    "brown-ceramic": "brown_ceramic_tile.png",
    "gray-ceramic": "gray_ceramic_tile.png",
    "tile_grigia_caldera": "tile_grigia_caldera_porcelain_floor.png",
}
"""LIBERO's floor styles and their texture files (``arenas/style.py``)."""
WALL_STYLES = {
    "light-blue": "light_blue_wall.png",
    "dark-blue": "dark_blue_wall.png",
    "dark-gray-plaster": "dark_gray_plaster.png",
    "gray-plaster": "gray_plaster.png",
    "dark-green": "dark_green_plaster_wall.png",
    "light-gray-plaster": "light-gray-plaster.png",
    "ceramic": "ceramic.png",
    "white": "white_wall.png",
    "yellow-linen": "yellow_linen_wall_texture.png",
}
"""LIBERO's wall styles and their texture files."""

TABLE_FRICTION = (1.0, 0.005, 0.0001)
LEG_INSET = 0.1


class LiberoArena(Arena):
    """A LIBERO scene file with its styles applied and its collision geoms hidden.

    Args:
        scene: the scene file's name under ``assets/scenes``.
        floor_style: a key of :data:`FLOOR_STYLES`.
        wall_style: a key of :data:`WALL_STYLES`.
        table: ``(full_size, offset)`` for scenes whose ``table`` body LIBERO sizes and
            places (kitchen and main table); None leaves the file's table as it is.
    """

    def __init__(
        self,
        scene: str,
        floor_style: str,
        wall_style: str,
        table: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None,
    ) -> None:
        super().__init__(str(assets.assets_root() / "scenes" / scene))
        for tex_name, style in (
            ("texplane", FLOOR_STYLES[floor_style]),
            ("tex-wall", WALL_STYLES[wall_style]),
        ):
            tex = self.asset.find(f"./texture[@name='{tex_name}']")
            if tex is not None:
                tex.set("file", str(Path(tex.get("file")).with_name(style)))
        if table is not None:
            self._place_table(*table)
        for camera in self.worldbody.findall("camera"):
            if camera.get("name") == "agentview":  # occbench adds the problem's own
                self.worldbody.remove(camera)
        for geom in self.worldbody.iter("geom"):
            if geom.get("group", "0") == "0" and geom.get("name") != "floor":
                geom.set("group", HIDDEN_GROUP)

    def _place_table(
        self, full_size: tuple[float, float, float], offset: tuple[float, float, float]
    ) -> None:
        """Size and place the ``table`` body as LIBERO's table arenas do."""
        half = np.asarray(full_size) / 2.0
        body = self.worldbody.find("./body[@name='table']")
        centre = np.asarray(offset) - np.array([0.0, 0.0, half[2]])
        body.set("pos", _fmt(centre))
        for name in ("table_collision", "table_visual"):
            body.find(f"./geom[@name='{name}']").set("size", _fmt(half))
        body.find("./geom[@name='table_collision']").set("friction", _fmt(TABLE_FRICTION))
        body.find("./site[@name='table_top']").set("pos", _fmt((0.0, 0.0, half[2])))
        z = (offset[2] - half[2]) / 2.0
        for i, (dx, dy) in enumerate(((0.1, 0.1), (-0.1, 0.1), (-0.1, -0.1), (0.1, -0.1)), 1):
            x = np.sign(dx) * half[0] - dx if half[0] > abs(dx * 2.0) else 0.0
            y = np.sign(dy) * half[1] - dy if half[1] > abs(dy * 2.0) else 0.0
            leg = body.find(f"./geom[@name='table_leg{i}_visual']")
            leg.set("pos", _fmt((x, y, -z)))
            leg.set("size", _fmt((0.025, z)))


def _finish(root: ET.Element) -> None:
    """Draw the assembled model in the chosen look (``OCCBENCH_LIBERO_LOOK``)."""
    look.apply(root)


def _fmt(values: object) -> str:
    return " ".join(f"{float(v):.8g}" for v in np.asarray(values, dtype=float).ravel())


def _camera(pos: tuple[float, float, float], quat: tuple[float, float, float, float]) -> CameraSpec:
    return CameraSpec(name="agentview", pos=pos, quat=quat, fovy=45.0)


TABLETOP_CAMERA_QUAT = (
    0.6380177736282349,
    0.3048497438430786,
    0.30484986305236816,
    0.6380177736282349,
)
LOW_CAMERA_QUAT = (0.6182166934013367, 0.3432307541370392, 0.3432314395904541, 0.6182177066802979)
TABLE_SIZE = (1.0, 1.2, 0.05)
PANDA_INIT_QPOS = (0.0, -0.161037389, 0.0, -2.44459747, 0.0, 2.2267522, 0.7853981633974483)
"""LIBERO's ``MountedPanda``/``OnTheGroundPanda`` arm pose at reset."""

ARENAS: dict[str, ArenaSpec] = {
    "libero_kitchen_tabletop_manipulation": ArenaSpec(
        name="libero_kitchen_table",
        make=partial(
            LiberoArena,
            "libero_kitchen_tabletop_base_style.xml",
            "gray-ceramic",
            "yellow-linen",
            (TABLE_SIZE, (0.0, 0.0, 0.90)),
        ),
        workspace="table",
        workspace_names=frozenset({"kitchen_table"}),
        origin=(0.0, 0.0, 0.90),
        robot_base=(-0.16 - TABLE_SIZE[0] / 2, 0.0, 0.0),
        agentview=_camera((0.6586131746834771, 0.0, 1.6103500240372423), TABLETOP_CAMERA_QUAT),
        placement="libero",
        robot_init_qpos=PANDA_INIT_QPOS,
        finish=_finish,
        robot_look="mesh",
        fixture_z=0.01 - TABLE_SIZE[2],
        object_z=0.01,
    ),
    "libero_tabletop_manipulation": ArenaSpec(
        name="libero_main_table",
        make=partial(
            LiberoArena,
            "libero_tabletop_base_style.xml",
            "light-gray",
            "light-gray-plaster",
            (TABLE_SIZE, (0.0, 0.0, 0.90)),
        ),
        workspace="table",
        workspace_names=frozenset({"main_table", "table"}),
        origin=(0.0, 0.0, 0.90),
        robot_base=(-0.16 - TABLE_SIZE[0] / 2, 0.0, 0.0),
        agentview=_camera((0.6586131746834771, 0.0, 1.6103500240372423), TABLETOP_CAMERA_QUAT),
        placement="libero",
        robot_init_qpos=PANDA_INIT_QPOS,
        finish=_finish,
        robot_look="mesh",
        fixture_z=0.01 - TABLE_SIZE[2],
        object_z=0.01,
        keep_inside=True,
    ),
    "libero_study_tabletop_manipulation": ArenaSpec(
        name="libero_study_table",
        make=partial(
            LiberoArena, "libero_study_base_style.xml", "light-gray", "light-gray-plaster"
        ),
        workspace="study_table",
        workspace_names=frozenset({"study_table"}),
        origin=(-0.2, 0.0, 0.867),
        robot_base=(-0.25 - TABLE_SIZE[0] / 2, 0.0, 0.0),
        agentview=_camera((0.4586131746834771, 0.0, 1.6103500240372423), TABLETOP_CAMERA_QUAT),
        placement="libero",
        robot_init_qpos=PANDA_INIT_QPOS,
        finish=_finish,
        robot_look="mesh",
        fixture_z=0.01 - TABLE_SIZE[2],
        object_z=0.01,
    ),
    "libero_living_room_tabletop_manipulation": ArenaSpec(
        name="libero_living_room_table",
        make=partial(
            LiberoArena,
            "libero_living_room_tabletop_base_style.xml",
            "wood-plank",
            "light-gray-plaster",
        ),
        workspace="living_room_table",
        workspace_names=frozenset({"living_room_table"}),
        origin=(0.0, 0.0, 0.41),
        robot_base=(-0.16 - 0.70 / 2, 0.0, 0.42),
        robot_mount="NullMount",
        agentview=_camera((0.6065773716836134, 0.0, 0.96), LOW_CAMERA_QUAT),
        placement="libero",
        robot_init_qpos=PANDA_INIT_QPOS,
        finish=_finish,
        robot_look="mesh",
        fixture_z=0.01 - 0.024,
        object_z=0.01,
    ),
    "libero_floor_manipulation": ArenaSpec(
        name="libero_floor",
        make=partial(
            LiberoArena, "libero_floor_base_style.xml", "light-gray", "light-gray-plaster"
        ),
        workspace="floor",
        workspace_names=frozenset({"floor"}),
        origin=(0.0, 0.0, -0.035),
        robot_base=(-0.6, 0.0, 0.0),
        robot_mount="NullMount",
        agentview=_camera((0.8965773716836134, 5.216182733499864e-07, 0.65), LOW_CAMERA_QUAT),
        placement="libero",
        robot_init_qpos=PANDA_INIT_QPOS,
        finish=_finish,
        robot_look="mesh",
        fixture_z=-0.025,
        object_z=0.01,
        keep_inside=True,
    ),
}
"""LIBERO's arenas by lower-cased problem name (the ``libero`` world's entry point)."""
