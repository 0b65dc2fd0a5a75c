"""The ring around CALVIN's table: its angle convention, intrinsics and extrinsics."""

import math

import numpy as np
import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed (make setup-calvin)")

from occbench.calvin.cameras import (  # noqa: E402
    BulletCamera,
    azimuth_of,
    azimuth_zero,
    calvin_ring,
    elevation,
)
from occbench.calvin.errors import CalvinError  # noqa: E402
from occbench.calvin.scene import CalvinScene, load_setup  # noqa: E402
from occbench.calvin.visibility import showcase_state, visibility  # noqa: E402


@pytest.fixture(scope="module")
def setup(checkout):
    return load_setup(checkout, "D")


def horizontal_angle(cam: BulletCamera) -> float:
    d = np.subtract(cam.look_from, cam.look_at)
    return math.atan2(d[1], d[0])


def test_azimuth_0_is_the_robots_side_and_azimuths_grow_clockwise_from_above(setup):
    static, robot = setup.static_camera, setup.robot_base
    towards_robot = math.atan2(robot[1] - static.look_at[1], robot[0] - static.look_at[0])
    assert azimuth_zero(static, robot) == pytest.approx(towards_robot)
    assert azimuth_of(static, robot, static.look_from) == pytest.approx(270.27, abs=0.01)
    cams = calvin_ring(static, robot, (0.0, 90.0, 216.0), 128, overhead=False)
    assert [c.name for c in cams] == ["ring_000", "ring_090", "ring_216"]
    for cam, az in zip(cams, (0.0, 90.0, 216.0), strict=True):
        assert azimuth_of(static, robot, cam.look_from) == pytest.approx(az, abs=1e-9)
        turned = math.degrees(towards_robot - horizontal_angle(cam)) % 360
        assert turned == pytest.approx(az, abs=1e-9)
        assert elevation(cam) == pytest.approx(elevation(static), abs=1e-12)
        assert cam.look_at == static.look_at and cam.width == cam.height == 128
    # clockwise seen from above: azimuth 90 is 90 degrees right of azimuth 0
    a, b = (np.subtract(c.look_from, c.look_at)[:2] for c in cams[:2])
    assert a[0] * b[1] - a[1] * b[0] < 0
    names = [c.name for c in calvin_ring(static, robot, "calvin")]
    assert names == ["ring_030", "ring_216", "ring_288", "overhead"]
    with pytest.raises(CalvinError, match="duplicate camera names"):
        calvin_ring(static, robot, (30.0, 390.0))


@pytest.mark.parametrize("scene", ["A", "B", "C", "D"])
def test_every_ring_camera_sees_the_tabletop_the_blocks_and_the_drawer(checkout, scene):
    """Measured on the segmentation of the scene's fixed parts (and its blocks); read the
    other way round (counter-clockwise), ring_216 stands behind the desk's back panel."""
    setup = load_setup(checkout, scene)
    sc = CalvinScene(setup, "tiny")
    try:
        sc.restore(*showcase_state(sc))
        assert visibility(sc, setup.static_camera).sees_all()
        for cam in calvin_ring(setup.static_camera, setup.robot_base, "calvin", 200):
            seen = visibility(sc, cam)
            assert seen.sees_all(), seen
            assert seen.tabletop >= 0.6 and min(seen.blocks) >= 50 and seen.drawer >= 900, seen
        static = setup.static_camera
        mirrored = calvin_ring(static, setup.robot_base, (-216.0,), 200, overhead=False)[0]
        behind = visibility(sc, mirrored)
        assert behind.tabletop == 0.0 and max(behind.blocks) == 0, behind
    finally:
        sc.close()


def test_overhead_looks_down_with_the_static_camera_up_in_the_image(setup):
    static = setup.static_camera
    over = calvin_ring(static, setup.robot_base, (), 100)[0]
    e = over.extrinsics()
    assert np.allclose(e[2, :3], [0, 0, -1])  # the optical axis points down
    # a point towards the static camera from the centre appears above the image centre
    a0 = horizontal_angle(static)
    ahead = np.add(static.look_at, [0.1 * math.cos(a0), 0.1 * math.sin(a0), 0.0])
    u, v, _ = over.project(ahead)
    assert v < 50 - 5 and abs(u - 50) < 1e-6


def test_extrinsics_are_pybullets_view_matrix_in_opencv_axes(setup):
    for cam in (setup.static_camera, *calvin_ring(setup.static_camera, setup.robot_base)):
        gl = np.asarray(cam.view_matrix()).reshape(4, 4).T
        assert np.abs(np.diag([1.0, -1.0, -1.0, 1.0]) @ gl - cam.extrinsics()).max() < 1e-6
        assert np.allclose(cam.extrinsics() @ np.append(cam.look_from, 1), [0, 0, 0, 1])


def test_each_block_projects_onto_its_own_pixels(setup):
    """Render the segmentation mask: the projection of each block's centre through the
    recorded intrinsics and extrinsics lands on that block, at the centre of its pixels."""
    scene = CalvinScene(setup, "tiny")
    try:
        robot = np.zeros(15)
        robot[7:14] = setup.robot["initial_joint_positions"]
        robot[6] = 0.08
        objs = np.zeros(24)
        for k, x in enumerate((0.05, 0.15, 0.25)):
            objs[6 + 6 * k : 12 + 6 * k] = [x, -0.1, 0.48, 0.0, 0.0, 0.3 * k]
        scene.restore(robot, objs)
        ring = calvin_ring(setup.static_camera, setup.robot_base, "calvin", 200)
        p = scene.p
        for cam in (setup.static_camera, *ring):
            w, h, _, _, seg = p.getCameraImage(
                cam.width,
                cam.height,
                cam.view_matrix(),
                cam.projection_matrix(),
                physicsClientId=scene.cid,
            )
            seg = np.asarray(seg).reshape(h, w)
            for uid in scene.blocks:
                pos = p.getBasePositionAndOrientation(uid, physicsClientId=scene.cid)[0]
                u, v, depth = cam.project(pos)
                assert depth > 0
                assert seg[int(v), int(u)] == uid, (cam.name, uid)
                ys, xs = np.nonzero(seg == uid)
                assert abs(xs.mean() + 0.5 - u) < 2.5 and abs(ys.mean() + 0.5 - v) < 2.5
    finally:
        scene.close()


def test_a_camera_that_cannot_be_built_is_refused():
    with pytest.raises(CalvinError, match="fov 0"):
        BulletCamera("x", (0, 0, 1), (0, 0, 0), (0, 1, 0), 0.0, 10, 10)
    with pytest.raises(CalvinError, match="looks at its own position"):
        BulletCamera("x", (0, 0, 1), (0, 0, 1), (0, 1, 0), 40.0, 10, 10)
    with pytest.raises(CalvinError, match="up vector is along its view"):
        BulletCamera("x", (0, 0, 1), (0, 0, 0), (0, 0, 1), 40.0, 10, 10).extrinsics()
