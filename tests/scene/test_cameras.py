import numpy as np
import pytest

from occbench.scene.cameras import AGENTVIEW, CameraError, CameraSpec, look_at, quat_to_mat


def test_look_at_points_minus_z_at_target():
    pos, target = (1.0, 0.5, 2.0), (0.0, 0.0, 0.9)
    rot = quat_to_mat(look_at(pos, target))
    forward = -rot[:, 2]
    want = np.subtract(target, pos) / np.linalg.norm(np.subtract(target, pos))
    np.testing.assert_allclose(forward, want, atol=1e-9)
    # image up has a positive world-z component, image right is horizontal
    assert rot[2, 1] > 0
    assert abs(rot[2, 0]) < 1e-9


def test_straight_down_view_is_defined():
    rot = quat_to_mat(look_at((0.0, 0.0, 2.0), (0.0, 0.0, 0.9)))
    np.testing.assert_allclose(-rot[:, 2], [0, 0, -1], atol=1e-9)


def test_projection_puts_target_at_image_centre():
    cam = CameraSpec("c", pos=(0.8, -0.4, 1.5), target=(0.0, 0.1, 0.9), fovy=50)
    u, v, depth = cam.project((0.0, 0.1, 0.9), 128, 96)
    assert (u, v) == pytest.approx((64.0, 48.0))
    assert depth == pytest.approx(np.linalg.norm(np.subtract((0.8, -0.4, 1.5), (0.0, 0.1, 0.9))))


def test_agentview_looks_back_at_robot():
    # LIBERO's agent view sits at +x and looks towards the robot at -x, down.
    forward = -AGENTVIEW.rotation[:, 2]
    assert forward[0] < -0.7 and forward[2] < -0.5 and abs(forward[1]) < 1e-6
    u, v, _ = AGENTVIEW.project((0.0, 0.3, 0.9), 128, 128)
    assert u > 64  # +y is image right in the agent view


def test_intrinsics_focal_from_fovy():
    k = CameraSpec("c", pos=(0, 0, 1), target=(0, 0, 0), fovy=90).intrinsics(100, 100)
    assert k[0, 0] == pytest.approx(50.0)
    assert k[1, 1] == pytest.approx(50.0)


def test_spec_needs_exactly_one_orientation():
    with pytest.raises(CameraError, match="exactly one"):
        CameraSpec("c", pos=(0, 0, 1))
    with pytest.raises(CameraError, match="exactly one"):
        CameraSpec("c", pos=(0, 0, 1), target=(0, 0, 0), quat=(1, 0, 0, 0))
