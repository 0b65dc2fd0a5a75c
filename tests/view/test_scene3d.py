"""The 3D drawing of a compiled model: every shown geom once, then only bodies that moved."""

import mujoco
import numpy as np
import pytest

from occbench.view.cameras3d import camera_wxyz
from occbench.view.scene3d import HIGHLIGHT, SceneDrawing, geom_color, geom_mesh, shown_geoms

XML = """
<mujoco>
  <asset>
    <material name="red" rgba="0.8 0.1 0.1 1"/>
    <mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" group="1"/>
    <geom name="hidden" type="box" size="0.1 0.1 0.1" group="2"/>
    <body name="fixed" pos="0.3 0 0.1">
      <geom name="fixed_box" type="box" size="0.05 0.1 0.02" material="red" group="1"/>
    </body>
    <body name="ball" pos="0 0 0.5">
      <freejoint/>
      <geom name="ball_sphere" type="sphere" size="0.05" rgba="0 1 0 1" group="1"/>
      <geom name="ball_capsule" type="capsule" size="0.02 0.1" pos="0 0 0.1" group="1"/>
      <geom name="ball_mesh" type="mesh" mesh="tet" group="1"/>
    </body>
    <camera name="cam" pos="1 0 1" xyaxes="0 1 0 -0.7 0 0.7"/>
  </worldbody>
</mujoco>
"""


class FakeHandle:
    def __init__(self, name, **kw):
        self.name = name
        self.__dict__.update(kw)
        self.removed = False

    def remove(self):
        self.removed = True


class FakeScene:
    def __init__(self):
        self.nodes = {}

    def _add(self, name, **kw):
        self.nodes[name] = FakeHandle(name, **kw)
        return self.nodes[name]

    def add_frame(self, name, show_axes=True, **kw):
        return self._add(name, position=(0, 0, 0), wxyz=(1, 0, 0, 0), **kw)

    def add_mesh_simple(self, name, vertices, faces, **kw):
        return self._add(name, vertices=vertices, faces=faces, **kw)

    def add_mesh_trimesh(self, name, mesh, **kw):
        return self._add(name, mesh=mesh, **kw)


class FakeServer:
    """Records what the drawing sends, and counts pose assignments."""

    def __init__(self):
        self.scene = FakeScene()

    def atomic(self):
        import contextlib

        return contextlib.nullcontext()


@pytest.fixture()
def model():
    m = mujoco.MjModel.from_xml_string(XML)
    return m, mujoco.MjData(m)


def test_shown_geoms_follow_the_image_groups(model):
    m, _ = model
    names = {m.geom(int(g)).name for g in shown_geoms(m)}
    assert names == {"floor", "fixed_box", "ball_sphere", "ball_capsule", "ball_mesh"}


def test_geom_meshes_have_the_geoms_shape_and_colour(model):
    m, _ = model
    box = geom_mesh(m, m.geom("fixed_box").id)
    assert np.allclose(box.vertices.max(axis=0), [0.05, 0.1, 0.02])
    assert box.color == (204, 26, 26)  # the material's colour: the geom sets none
    sphere = geom_mesh(m, m.geom("ball_sphere").id)
    assert np.allclose(np.linalg.norm(sphere.vertices, axis=1), 0.05, atol=1e-6)
    assert geom_color(m, m.geom("ball_sphere").id) == ((0, 255, 0), 1.0)
    capsule = geom_mesh(m, m.geom("ball_capsule").id)
    assert np.isclose(capsule.vertices[:, 2].max(), 0.1 + 0.02, atol=1e-6)  # along z
    tet = geom_mesh(m, m.geom("ball_mesh").id)
    assert tet.faces.shape == (4, 3)
    assert tet.vertices.shape == (4, 3)  # MuJoCo recentres the mesh: 4 vertices, 4 faces


def test_update_sends_only_bodies_that_moved(model):
    m, d = model
    mujoco.mj_forward(m, d)
    server = FakeServer()
    drawing = SceneDrawing(server, m, highlight=[m.geom("ball_sphere").id])
    assert set(server.scene.nodes) >= {"/scene/ball", "/scene/fixed", "/scene/ball/ball_mesh"}
    assert server.scene.nodes["/scene/ball/ball_sphere"].color == HIGHLIGHT
    assert server.scene.nodes["/scene/fixed/fixed_box"].color == (204, 26, 26)
    assert drawing.update(d) == 3  # the first update places every body: world, fixed, ball
    assert np.allclose(server.scene.nodes["/scene/fixed"].position, (0.3, 0, 0.1))
    assert drawing.update(d) == 0  # nothing moved
    for _ in range(20):
        mujoco.mj_step(m, d)  # the ball falls
    assert drawing.update(d) == 1  # only the free body
    assert np.allclose(server.scene.nodes["/scene/ball"].position, d.xpos[m.body("ball").id])
    drawing.set_highlight(False)
    assert server.scene.nodes["/scene/ball/ball_sphere"].color == (0, 255, 0)
    drawing.remove()
    assert all(h.removed for h in server.scene.nodes.values())


def test_frustum_looks_where_the_mujoco_camera_looks(model):
    m, d = model
    mujoco.mj_forward(m, d)
    c = m.camera("cam").id
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array(camera_wxyz(d.cam_xmat[c])))
    rot = rot.reshape(3, 3)
    mj = d.cam_xmat[c].reshape(3, 3)
    assert np.allclose(rot[:, 2], -mj[:, 2])  # OpenCV +z ahead = MuJoCo -z
    assert np.allclose(rot[:, 1], -mj[:, 1])  # OpenCV +y down = MuJoCo -y (up)
    assert np.allclose(rot[:, 0], mj[:, 0])


TEXTURED = """
<mujoco>
  <asset>
    <texture name="checker" type="2d" builtin="checker" width="8" height="8"
             rgb1="1 0 0" rgb2="0 0 1"/>
    <material name="painted" texture="checker"/>
    <mesh name="quad" vertex="0 0 0  1 0 0  1 1 0  0 1 0  0.5 0.5 0.2"
          texcoord="0 0  1 0  1 1  0 1  0.5 0.5"/>
  </asset>
  <worldbody>
    <geom name="painted_mesh" type="mesh" mesh="quad" material="painted" group="1"/>
  </worldbody>
</mujoco>
"""


def test_a_textured_mesh_keeps_its_texture():
    m = mujoco.MjModel.from_xml_string(TEXTURED)
    g = m.geom("painted_mesh").id
    mesh = geom_mesh(m, g)
    assert mesh.texture is not None and mesh.texture.shape[2] == 3
    colours = {tuple(c) for c in mesh.texture.reshape(-1, 3)}
    assert colours == {(255, 0, 0), (0, 0, 255)}  # the checker's two colours
    assert mesh.uv.shape == (3 * len(mesh.faces), 2)  # one texture coordinate per corner
    assert mesh.uv.min() >= 0.0 and mesh.uv.max() <= 1.0
    server = FakeServer()
    SceneDrawing(server, m)
    node = server.scene.nodes["/scene/world/painted_mesh"]
    assert node.mesh.visual.kind == "texture"  # drawn as a textured trimesh
