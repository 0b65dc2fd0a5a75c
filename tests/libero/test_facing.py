"""Both libraries' fixtures face alike at one yaw: a task file's ``:yaw_rotation`` means one thing.

LIBERO's cabinets and microwave face their local -y and its stove's knob sits at the
stove's -x end; the built-in objects are turned inside themselves to match
(``occbench.objects.builtin.mjcf.FRONT_AS_LIBERO``).
"""

from pathlib import Path

import numpy as np
import pytest

from occbench.env import OccEnv
from occbench.libero import assets

pytestmark = pytest.mark.skipif(not assets.available(), reason="LIBERO's assets not installed")

FILE = Path(__file__).parents[1] / "data" / "bddl" / "facing_fixtures.bddl"


def _facing(tmp_path: Path, provider: str, yaw: float) -> dict[str, np.ndarray]:
    """Per fixture, a horizontal unit vector of where its front (or knob) points, in the world."""
    path = tmp_path / f"facing_{provider}.bddl"
    path.write_text(FILE.read_text().replace("YAW", repr(yaw)))
    env = OccEnv(path, provider=provider, cameras=())
    env.reset(seed=0)
    m, d, index = env.model, env.data, env.scene.index
    out = {}
    for inst in ("wooden_cabinet_1", "microwave_1", "flat_stove_1"):
        bodies = index.instance(inst).bodies
        root = d.xpos[index.instance(inst).root_body]
        visual = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies and m.geom_group[g] == 1]
        centre = np.mean([d.geom_xpos[g] for g in visual], axis=0)
        joints = [j for j in range(m.njnt) if m.jnt_bodyid[j] in bodies and m.jnt_type[j] in (2, 3)]
        j = joints[0]
        body = m.jnt_bodyid[j]
        if m.jnt_type[j] == 2:  # a drawer: a negative value slides it out through the front
            v = -(d.xmat[body].reshape(3, 3) @ m.jnt_axis[j])
        elif inst == "microwave_1":  # the door's hinge stands at the front: centre -> hinge
            v = d.xanchor[j] - root
        else:  # the knob: stove centre -> knob
            v = d.xpos[body] - centre
        v = np.asarray(v[:2], dtype=float)
        out[inst] = v / np.linalg.norm(v)
    env.close()
    return out


@pytest.mark.parametrize("yaw", [0.0, np.pi / 2])
def test_fixtures_face_alike_in_both_libraries(tmp_path, yaw):
    ours, libero = _facing(tmp_path, "builtin", yaw), _facing(tmp_path, "libero", yaw)
    front = np.array([np.sin(yaw), -np.cos(yaw)])  # local -y, turned by the file's yaw
    for lib in (ours, libero):
        np.testing.assert_allclose(lib["wooden_cabinet_1"], front, atol=1e-6)
        assert lib["microwave_1"] @ front > 0.3  # the hinge is on the front half
        assert lib["flat_stove_1"] @ [-1.0, 0.0] > 0.6  # the knob at the -x end (stove at yaw 0)
    # the hinge's side: the same front corner in both libraries
    side = np.array([-front[1], front[0]])
    assert np.sign(ours["microwave_1"] @ side) == np.sign(libero["microwave_1"] @ side) != 0


def test_a_libero_drawer_front_is_its_handle_mesh(tmp_path):
    """LIBERO's drawer is one mesh, mostly inside its cabinet: its front cue is the handle."""
    import mujoco

    from occbench.scene.visibility import resolve_target

    path = tmp_path / "facing.bddl"
    path.write_text(FILE.read_text().replace("YAW", "0.0"))
    env = OccEnv(path, provider="libero", cameras=())
    m = env.model
    target = resolve_target(m, env.scene.index, "wooden_cabinet_1", "bottom_drawer_front")
    meshes = [m.mesh(m.geom_dataid[g]).name for g in target.geoms]
    assert meshes == ["wooden_cabinet_1_wooden_cabinet_bottom_handle_vis"]
    drawer = resolve_target(m, env.scene.index, "wooden_cabinet_1", "bottom_drawer")
    assert set(target.geoms) < set(drawer.geoms)  # the handle rides on the drawer's body
    assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in target.geoms)
    env.close()
