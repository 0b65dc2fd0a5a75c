"""The ring around CALVIN's table: its angle convention, intrinsics and extrinsics."""

import math

import numpy as np
import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed (make setup-calvin)")

from occbench.calvin.cameras import (  # noqa: E402
    BulletCamera,
    azimuth_zero,
    calvin_ring,
    elevation,
)
from occbench.calvin.errors import CalvinError  # noqa: E402
from occbench.calvin.scene import CalvinScene, load_setup  # noqa: E402


@pytest.fixture(scope="module")
def setup(checkout):
    return load_setup(checkout, "D")


def horizontal_angle(cam: BulletCamera) -> float:
    d = np.subtract(cam.look_from, cam.look_at)
    return math.atan2(d[1], d[0])


def test_azimuths_put_the_static_camera_at_180_counting_counter_clockwise(setup):
    static = setup.static_camera
    assert math.degrees(azimuth_zero(static)) == pytest.approx(-36.4, abs=0.1)
    cams = calvin_ring(static, (0.0, 90.0, 216.0), 128, overhead=False)
    assert [c.name for c in cams] == ["ring_000", "ring_090", "ring_216"]
    for cam, az in zip(cams, (0.0, 90.0, 216.0), strict=True):
        turned = math.degrees(horizontal_angle(cam) - azimuth_zero(static)) % 360
        assert turned == pytest.approx((az + 180.0) % 360, abs=1e-9)  # occbench's convention
        assert elevation(cam) == pytest.approx(elevation(static), abs=1e-12)
        assert cam.look_at == static.look_at and cam.width == cam.height == 128
    # counter-clockwise seen from above: azimuth 90 is 90 degrees left of azimuth 0
    a, b = (np.subtract(c.look_from, c.look_at)[:2] for c in cams[:2])
    assert a[0] * b[1] - a[1] * b[0] > 0
    names = [c.name for c in calvin_ring(static, "calvin")]
    assert names == ["ring_030", "ring_216", "ring_288", "overhead"]
    with pytest.raises(CalvinError, match="duplicate camera names"):
        calvin_ring(static, (30.0, 390.0))


def test_overhead_looks_down_with_the_static_camera_up_in_the_image(setup):
    static = setup.static_camera
    over = calvin_ring(static, (), 100)[0]
    e = over.extrinsics()
    assert np.allclose(e[2, :3], [0, 0, -1])  # the optical axis points down
    # a point towards the static camera from the centre appears above the image centre
    a0 = azimuth_zero(static)
    ahead = np.add(static.look_at, [0.1 * math.cos(a0), 0.1 * math.sin(a0), 0.0])
    u, v, _ = over.project(ahead)
    assert v < 50 - 5 and abs(u - 50) < 1e-6


def test_extrinsics_are_pybullets_view_matrix_in_opencv_axes(setup):
    for cam in (setup.static_camera, *calvin_ring(setup.static_camera)):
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
        ring = calvin_ring(setup.static_camera, "calvin", 200)
        p = scene.p
        for cam in (setup.static_camera, *[c for c in ring if c.name != "ring_288"]):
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
