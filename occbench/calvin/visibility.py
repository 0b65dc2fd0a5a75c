"""What a camera sees of CALVIN's scene: the tabletop, each block and the drawer.

Measured on PyBullet's segmentation mask (object and link of every pixel) and its depth
buffer: the tabletop is a grid of points on the table's top, found by casting rays down
onto the table's base link over the scene's ``surfaces.table`` area; a point counts as
seen where its pixel shows the table's base link at that point's depth (not a block, the
arm or the back panel in front of it). Blocks and the drawer count the pixels that show
them. ``ring_visibility`` is what the ring's convention is chosen by and tested on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occbench.calvin.cameras import BulletCamera
from occbench.calvin.scene import CalvinScene

DRAWER_LINK = "drawer_link"
GRID = (8, 4)
"""Tabletop points along x and y of ``surfaces.table``."""
DEPTH_TOLERANCE = 0.02
"""Metres: how far a pixel's depth may be from a tabletop point's for the point to be seen."""


@dataclass(frozen=True)
class Visibility:
    """What one camera sees.

    Attributes:
        camera: its name.
        tabletop: the fraction of the tabletop's points it sees.
        blocks: pixels of each block, in ``scene_obs`` order.
        drawer: pixels of the drawer.
    """

    camera: str
    tabletop: float
    blocks: tuple[int, ...]
    drawer: int

    def sees_all(self, tabletop: float = 0.5, block: int = 20, drawer: int = 200) -> bool:
        """Whether it sees at least ``tabletop`` of the top, ``block`` pixels of every block
        and ``drawer`` pixels of the drawer (at 200 x 200)."""
        return self.tabletop >= tabletop and min(self.blocks) >= block and self.drawer >= drawer


def _table(scene: CalvinScene) -> int:
    return scene.joints[0][0]


def _link(scene: CalvinScene, uid: int, name: str) -> int:
    p = scene.p
    for j in range(p.getNumJoints(uid, physicsClientId=scene.cid)):
        if p.getJointInfo(uid, j, physicsClientId=scene.cid)[12].decode() == name:
            return j
    raise ValueError(f"the table has no link {name}")


def tabletop_points(scene: CalvinScene) -> np.ndarray:
    """(N, 3): points on the table's top over ``surfaces.table`` (rays cast down onto it)."""
    (x0, y0, _), (x1, y1, _) = scene.setup.scene_cfg["surfaces"]["table"]
    xs, ys = np.meshgrid(np.linspace(x0, x1, GRID[0]), np.linspace(y0, y1, GRID[1]))
    top = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 2.0)], axis=1)
    scene.p.performCollisionDetection(physicsClientId=scene.cid)  # bounds of a fresh scene
    hits = scene.p.rayTestBatch(
        top.tolist(), (top - [0.0, 0.0, 2.0]).tolist(), physicsClientId=scene.cid
    )
    table = _table(scene)
    return np.array([h[3] for h in hits if h[0] == table and h[1] == -1], dtype=float)


def visibility(scene: CalvinScene, camera: BulletCamera) -> Visibility:
    """What ``camera`` sees of ``scene`` in its current state."""
    p = scene.p
    w, h, _, depth, seg = p.getCameraImage(
        camera.width,
        camera.height,
        camera.view_matrix(),
        camera.projection_matrix(),
        flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=scene.cid,
    )
    seg = np.asarray(seg, dtype=np.int64).reshape(h, w)
    body, link = seg & ((1 << 24) - 1), (seg >> 24) - 1
    body[seg < 0] = -1
    z = np.asarray(depth, dtype=float).reshape(h, w)
    near, far = camera.near, camera.far
    distance = far * near / (far - (far - near) * z)  # along the optical axis
    table = _table(scene)
    drawer = _link(scene, table, DRAWER_LINK)
    points = tabletop_points(scene)
    seen = 0
    for point in points:
        u, v, d = camera.project(point)
        if d <= 0 or not (0 <= u < w and 0 <= v < h):
            continue
        iu, iv = int(u), int(v)
        on_top = body[iv, iu] == table and link[iv, iu] == -1
        seen += bool(on_top and abs(distance[iv, iu] - d) < DEPTH_TOLERANCE)
    return Visibility(
        camera.name,
        seen / max(len(points), 1),
        tuple(int((body == uid).sum()) for uid in scene.blocks),
        int(((body == table) & (link == drawer)).sum()),
    )


def showcase_state(scene: CalvinScene) -> tuple[np.ndarray, np.ndarray]:
    """``(robot_obs, scene_obs)``: the robot at its initial joints, the gripper open, the
    drawer 10 cm open and the blocks on the table's ``surfaces.table`` (left, middle, right)."""
    setup = scene.setup
    robot = np.zeros(15)
    robot[7:14] = setup.robot["initial_joint_positions"]
    robot[6] = 0.08
    robot[14] = 1.0
    n = len(scene.joints) + len(scene.lights)
    objs = np.zeros(scene.scene_obs_size)
    objs[_drawer_index(scene)] = 0.1
    (x0, y0, _), (x1, y1, _) = setup.scene_cfg["surfaces"]["table"]
    top = float(tabletop_points(scene)[:, 2].max())
    for k in range(len(scene.blocks)):
        f = (k + 0.5) / len(scene.blocks)
        objs[n + 6 * k : n + 6 * k + 6] = [x0 + f * (x1 - x0), (y0 + y1) / 2, top + 0.03, 0, 0, 0]
    return robot, objs


def _drawer_index(scene: CalvinScene) -> int:
    """The drawer's entry in ``scene_obs`` (its joint's child link is the drawer)."""
    drawer = _link(scene, _table(scene), DRAWER_LINK)
    return next(k for k, (_, j) in enumerate(scene.joints) if j == drawer)
