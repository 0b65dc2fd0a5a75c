"""The scripted expert finds parts by role in both worlds (built-in objects and LIBERO's)."""

import math

import numpy as np
import pytest

from occbench.env import OccEnv
from occbench.libero.provider import LiberoProvider
from occbench.policies.scripted import parts
from occbench.policies.scripted.plans.scene8_moka import YAW_MAX

needs_libero = pytest.mark.skipif(
    not LiberoProvider().categories(), reason="LIBERO's assets are not installed"
)


def view_of(task, provider=None, seed=0):
    env = OccEnv(task, cameras=(), provider=provider)
    env.reset(seed=seed)
    return env, env.scene_view()


def _front(v):
    """Where the cabinet's front (local -y) faces: -x at yaw -pi/2, turned with the cabinet
    (scene1_bowl's cabinet is placed and turned per init state)."""
    rot = v.rotation("wooden_cabinet_1")
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    assert abs(yaw + math.pi / 2) <= math.radians(5) + 1e-9  # the sheet's -95..-85 degrees
    return np.array([math.sin(yaw), -math.cos(yaw), 0.0])


def test_builtin_drawer_faces_the_robot_with_its_capsule_handle():
    env, v = view_of("scene1_bowl")  # its front (local -y) faces the robot, turned by its yaw
    d = parts.drawer(v, "wooden_cabinet_1", "bottom")
    np.testing.assert_allclose(d.out, _front(v), atol=1e-9)
    bar = d.handle(v)
    assert bar.radius == pytest.approx(0.007, abs=1e-6)  # the capsule's radius
    # the bar is the geom furthest out: 26 mm proud of the drawer front, itself 12 mm proud
    # of the 19 cm deep carcass (LIBERO's sizes)
    out = (bar.centre - v.position("wooden_cabinet_1")) @ _front(v)
    assert out == pytest.approx(0.095 + 0.012 + 0.026, abs=0.002)
    assert d.travel == pytest.approx((-0.16, 0.01))
    env.close()


def test_builtin_knob_lever_follows_the_joint():
    env, v = view_of("scene8_moka")
    k = parts.knob(v, "flat_stove_1")
    # the built-in lever lies along (-sin a, cos a) on a stove at yaw 0, a = q - ref (-0.005)
    a = k.q + 0.005
    np.testing.assert_allclose(k.lever[:2], [-math.sin(a), math.cos(a)], atol=1e-4)
    assert k.top - k.base == pytest.approx(0.0285, abs=1e-6)  # lever top (the mark, 0.5 mm up)
    assert k.lowest == pytest.approx(-0.5)
    env.close()


@needs_libero
def test_libero_drawer_faces_the_robot_and_stops_at_its_own_travel():
    env, v = view_of("scene1_bowl", "libero")
    d = parts.drawer(v, "wooden_cabinet_1", "bottom")
    np.testing.assert_allclose(d.out, _front(v), atol=1e-6)
    assert d.travel == pytest.approx((-0.16, 0.01))
    bar = d.handle(v)
    # LIBERO's unnamed bar: a 7.7 x 8.2 mm box 10.16 cm in front of the cabinet's origin
    assert 0.007 < bar.radius < 0.009
    assert bar.centre[0] == pytest.approx(v.position("wooden_cabinet_1")[0] - 0.1016, abs=0.003)
    env.close()


@needs_libero
def test_libero_knob_door_and_footing():
    env, v = view_of("scene8_moka", "libero")
    k = parts.knob(v, "flat_stove_1")
    assert k.top - k.base == pytest.approx(0.05, abs=0.002)  # LIBERO's dial is 5 cm tall
    assert k.lowest == pytest.approx(-0.005)
    # the moka pot's root sits at its middle, its footing on its collision geoms' bottom
    assert v.position("moka_pot_1")[2] - parts.footing(v, "moka_pot_1")[2] > 0.05
    env.close()
    env, v = view_of("scene7_mug", "libero")
    lo, hi = parts.door_box(v, "microwave_1")
    assert hi[2] - lo[2] > 0.15  # the door, not a handle alone
    env.close()


def test_knob_grip_yaw_family_stays_below_the_wrist_limit():
    # yaw(q) is reduced modulo pi into (YAW_MAX - pi, YAW_MAX]
    for y in np.linspace(-6, 6, 25):
        r = y - math.pi * math.ceil((y - YAW_MAX) / math.pi)
        assert YAW_MAX - math.pi < r <= YAW_MAX + 1e-12
        assert math.isclose(math.sin(2 * r), math.sin(2 * y), abs_tol=1e-9)
