"""Ring geometry: names, azimuths, and every camera sees the whole table top."""

import math

import numpy as np
import pytest

from occbench.scene.cameras import CameraError
from occbench.scene.ring import PRESETS, ring

TABLE_CORNERS = [(x, y, 0.9) for x in (-0.5, 0.5) for y in (-0.6, 0.6)]


def azimuth(cam):
    """The paper's azimuth: 0 on the robot's side (-x), counter-clockwise from above."""
    return (math.degrees(math.atan2(cam.pos[1], cam.pos[0])) - 180.0) % 360


def test_libero_preset_names_and_azimuths():
    cams = ring("libero")
    assert [c.name for c in cams] == ["ring_060", "ring_120", "ring_240", "ring_300", "overhead"]
    assert [round(azimuth(c), 6) for c in cams[:4]] == [60.0, 120.0, 240.0, 300.0]


def test_calvin_preset_and_custom_list():
    assert [c.name for c in ring("calvin")] == ["ring_030", "ring_216", "ring_288", "overhead"]
    cams = ring([45, 7.2], overhead=False)
    assert [c.name for c in cams] == ["ring_045", "ring_007"]
    assert azimuth(cams[1]) == pytest.approx(7.2)


def test_azimuth_zero_is_the_robots_side_and_180_the_agent_views():
    zero, quarter, half = ring([0, 90, 180], overhead=False)
    assert zero.pos[0] < -1.0 and zero.pos[1] == pytest.approx(0.0, abs=1e-12)
    assert quarter.pos[1] < -1.0  # counter-clockwise from above: 90 is -y, the agent view's left
    assert half.pos[0] > 1.0 and half.pos[1] == pytest.approx(0.0, abs=1e-12)
    # ring_120 stands on the agent view's side and its left (+x, -y), ring_300 across from it
    libero = {c.name: c for c in ring("libero")}
    assert libero["ring_120"].pos[0] > 0 > libero["ring_120"].pos[1]
    assert libero["ring_300"].pos[0] < 0 < libero["ring_300"].pos[1]


def test_ring_poses_leave_the_model_hash_alone():
    from occbench.env import OccEnv

    plain = OccEnv("scene2_bowl", cameras=())
    moved = OccEnv("scene2_bowl", cameras=(), extra_cameras=ring([7, 123, 301]))
    assert plain.model_hash == moved.model_hash
    plain.close()
    moved.close()


@pytest.mark.parametrize("preset", [*PRESETS, tuple(range(0, 360, 15))])
def test_every_ring_camera_sees_the_table_centre_and_corners(preset):
    for cam in ring(preset):
        u, v, depth = cam.project((0.0, 0.0, 0.9), 128, 128)
        assert (u, v) == pytest.approx((64.0, 64.0)) and depth > 0
        for corner in TABLE_CORNERS:
            u, v, depth = cam.project(corner, 128, 128)
            assert depth > 0 and 0 <= u <= 128 and 0 <= v <= 128, (cam.name, corner, u, v)


def test_overhead_looks_straight_down():
    overhead = ring("libero")[-1]
    np.testing.assert_allclose(-overhead.rotation[:, 2], [0, 0, -1], atol=1e-9)


def test_bad_presets():
    with pytest.raises(CameraError, match="unknown ring preset"):
        ring("nope")
    with pytest.raises(CameraError, match="duplicate"):
        ring([60, 60.2])
