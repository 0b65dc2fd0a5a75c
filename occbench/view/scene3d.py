"""A compiled MuJoCo model drawn in a viser scene: every shown geom once, then body poses only.

``SceneDrawing`` adds one frame node per body that carries a shown geom and, under
it, each geom in its body-local pose: primitives (boxes, spheres, cylinders,
capsules, ellipsoids, planes) and meshes, in their material or geom colour, meshes
with their texture when the model has one. Which geoms are shown follows
``occbench.scene.render.scene_option`` (the scene's visual group and the robot in the
chosen look), so the 3D view matches the rendered images. ``update(data)`` then sends
only the bodies whose pose changed, inside one batched message.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from occbench.scene.render import scene_option

HIGHLIGHT = (255, 40, 160)  # the critical cue's colour
DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's default geom rgba: a material's colour wins
PLANE_EXTENT = 2.0  # half-size drawn for an infinite plane
POSE_TOLERANCE = 1e-7  # a body closer than this to its last sent pose is not sent again
G = mujoco.mjtGeom


@dataclass(frozen=True)
class GeomMesh:
    """One geom as triangles in its own frame, with its colour (RGB 0-255) and opacity."""

    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[int, int, int]
    opacity: float
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None


VIEW_FROM = (1.6, -1.2, 1.75)  # the page's first viewpoint: front left of the table, above
VIEW_AT = (0.0, 0.0, 0.9)


def frame_table(server: Any) -> None:
    """Start every new tab's camera looking at the table top, z up."""
    server.initial_camera.up = (0.0, 0.0, 1.0)
    server.initial_camera.position = VIEW_FROM
    server.initial_camera.look_at = VIEW_AT


def objects_markdown(index: Any, cue: str = "") -> str:
    """The scene's object instances as a markdown list (the critical cue marked)."""
    lines = ["**Objects**", ""]
    for inst in index.instances.values():
        kind = "fixture" if inst.fixture else "movable"
        mark = " (critical cue)" if cue and cue.split(".")[0] == inst.name else ""
        lines.append(f"- `{inst.name}`: {inst.category}, {kind}{mark}")
    return "\n".join(lines)


def geom_color(model: mujoco.MjModel, g: int) -> tuple[tuple[int, int, int], float]:
    """The colour MuJoCo draws a geom in: its material's unless the geom sets its own."""
    rgba = model.geom_rgba[g]
    mat = int(model.geom_matid[g])
    if mat >= 0 and np.allclose(rgba, DEFAULT_RGBA):
        rgba = model.mat_rgba[mat]
    rgb = tuple(int(round(float(c) * 255)) for c in np.clip(rgba[:3], 0.0, 1.0))
    return (rgb[0], rgb[1], rgb[2]), float(rgba[3])


def shown_geoms(model: mujoco.MjModel, robot_look: str = "simple") -> np.ndarray:
    """Ids of the geoms occbench's images show (by group), not fully transparent."""
    option = scene_option(robot_look)
    groups = np.clip(model.geom_group, 0, len(option.geomgroup) - 1)
    shown = np.asarray(option.geomgroup, dtype=bool)[groups]
    return np.flatnonzero(shown & (model.geom_rgba[:, 3] > 0))


def _texture(model: mujoco.MjModel, g: int) -> np.ndarray | None:
    mat = int(model.geom_matid[g])
    if mat < 0:
        return None
    tex = int(model.mat_texid[mat, int(mujoco.mjtTextureRole.mjTEXROLE_RGB)])
    if tex < 0 or model.tex_type[tex] != mujoco.mjtTexture.mjTEXTURE_2D:
        return None
    h, w, c = int(model.tex_height[tex]), int(model.tex_width[tex]), int(model.tex_nchannel[tex])
    adr = int(model.tex_adr[tex])
    image = model.tex_data[adr : adr + h * w * c].reshape(h, w, c)
    return np.ascontiguousarray(image[..., :3])


def _mesh(model: mujoco.MjModel, g: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A mesh geom's vertices and faces (and per-corner texture coordinates when it has them)."""
    k = int(model.geom_dataid[g])
    v0, nv = int(model.mesh_vertadr[k]), int(model.mesh_vertnum[k])
    f0, nf = int(model.mesh_faceadr[k]), int(model.mesh_facenum[k])
    vertices = model.mesh_vert[v0 : v0 + nv].astype(np.float32)
    faces = model.mesh_face[f0 : f0 + nf].astype(np.int32)
    t0, nt = int(model.mesh_texcoordadr[k]), int(model.mesh_texcoordnum[k])
    if t0 < 0 or nt == 0:
        return vertices, faces, None
    # texture coordinates are indexed per face corner: give every corner its own vertex
    corners = model.mesh_facetexcoord[f0 : f0 + nf].reshape(-1)
    uv = model.mesh_texcoord[t0 : t0 + nt][corners].astype(np.float32)
    return vertices[faces.reshape(-1)], np.arange(nf * 3, dtype=np.int32).reshape(nf, 3), uv


def _primitive(kind: int, size: np.ndarray) -> Any:
    """A trimesh of a primitive geom, in the geom's frame (MuJoCo's axes: length along z)."""
    import trimesh

    if kind == G.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size[:3])
    if kind == G.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=float(size[0]))
    if kind == G.mjGEOM_ELLIPSOID:
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        sphere.apply_scale(size[:3])
        return sphere
    if kind == G.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=float(size[0]), height=2 * float(size[1]))
    if kind == G.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(
            height=2 * float(size[1]), radius=float(size[0]), count=[16, 16]
        )
    if kind == G.mjGEOM_PLANE:
        hx = float(size[0]) or PLANE_EXTENT
        hy = float(size[1]) or PLANE_EXTENT
        return trimesh.creation.box(extents=(2 * hx, 2 * hy, 1e-4))
    return None


def geom_mesh(model: mujoco.MjModel, g: int) -> GeomMesh | None:
    """Triangles for geom ``g`` in its own frame; None for kinds not drawn (height fields)."""
    color, opacity = geom_color(model, g)
    kind = int(model.geom_type[g])
    if kind == G.mjGEOM_MESH:
        vertices, faces, uv = _mesh(model, g)
        texture = _texture(model, g) if uv is not None else None
        return GeomMesh(
            vertices, faces, color, opacity, uv if texture is not None else None, texture
        )
    shape = _primitive(kind, model.geom_size[g])
    if shape is None:
        return None
    return GeomMesh(
        np.asarray(shape.vertices, np.float32), np.asarray(shape.faces, np.int32), color, opacity
    )


def body_label(model: mujoco.MjModel, b: int) -> str:
    """A scene-tree name for body ``b``: its MuJoCo name, or ``body<id>``."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in name)


def _static_bodies(model: mujoco.MjModel) -> np.ndarray:
    """True for bodies welded to the world (no joint on the way up, not mocap)."""
    static = np.zeros(model.nbody, dtype=bool)
    static[0] = True
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        static[b] = static[parent] and model.body_jntnum[b] == 0 and model.body_mocapid[b] < 0
    return static


class SceneDrawing:
    """The bodies and geoms of one model in a viser scene, under ``root``.

    Args:
        server: a ``viser.ViserServer`` (or anything with its ``scene`` and ``atomic()``).
        model: the compiled model.
        robot_look: which robot geoms to show (``simple`` or ``mesh``), as in the images.
        root: the scene-tree folder everything is added under.
        highlight: geom ids drawn in ``HIGHLIGHT`` (the critical cue).
    """

    def __init__(
        self,
        server: Any,
        model: mujoco.MjModel,
        *,
        robot_look: str = "simple",
        root: str = "/scene",
        highlight: Iterable[int] = (),
    ) -> None:
        self.server = server
        self.model = model
        self.root = root
        self.highlight = frozenset(int(g) for g in highlight)
        self.geoms = shown_geoms(model, robot_look)
        self.bodies = np.unique(model.geom_bodyid[self.geoms])
        self.static = _static_bodies(model)
        self.moving = np.array([b for b in self.bodies if not self.static[b]], dtype=np.int64)
        self.body_handles: dict[int, Any] = {}
        self.geom_handles: dict[int, Any] = {}
        self._sent_pos = np.full((model.nbody, 3), np.nan)
        self._sent_quat = np.full((model.nbody, 4), np.nan)
        self.sent_updates = 0
        self._placed = False
        self._build()

    def body_path(self, b: int) -> str:
        """The scene-tree path of body ``b``'s frame."""
        return f"{self.root}/{body_label(self.model, b)}"

    def _build(self) -> None:
        scene = self.server.scene
        m = self.model
        with self.server.atomic():
            for b in self.bodies:
                self.body_handles[int(b)] = scene.add_frame(self.body_path(int(b)), show_axes=False)
            for g in self.geoms:
                mesh = geom_mesh(m, int(g))
                if mesh is None:
                    continue
                b = int(m.geom_bodyid[g])
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or f"geom{int(g)}"
                path = f"{self.body_path(b)}/{name}"
                self.geom_handles[int(g)] = self._add_geom(path, int(g), mesh)

    def _add_geom(self, path: str, g: int, mesh: GeomMesh) -> Any:
        scene = self.server.scene
        pose = dict(position=tuple(self.model.geom_pos[g]), wxyz=tuple(self.model.geom_quat[g]))
        color = HIGHLIGHT if g in self.highlight else mesh.color
        opacity = None if mesh.opacity >= 1.0 else mesh.opacity
        if mesh.texture is not None and g not in self.highlight:
            import trimesh
            from PIL import Image

            visual = trimesh.visual.TextureVisuals(uv=mesh.uv, image=Image.fromarray(mesh.texture))
            tm = trimesh.Trimesh(mesh.vertices, mesh.faces, visual=visual, process=False)
            return scene.add_mesh_trimesh(path, tm, **pose)
        return scene.add_mesh_simple(
            path,
            mesh.vertices,
            mesh.faces,
            color=color,
            opacity=opacity,
            flat_shading=False,
            **pose,
        )

    def set_highlight(self, on: bool) -> None:
        """Show the critical cue in ``HIGHLIGHT`` (True) or in its own colours."""
        for g in self.highlight:
            handle = self.geom_handles.get(g)
            if handle is not None and hasattr(handle, "color"):
                handle.color = HIGHLIGHT if on else geom_color(self.model, g)[0]

    def update(self, data: mujoco.MjData, force: bool = False) -> int:
        """Send the poses of the bodies that moved since the last update; how many were sent.

        The first update sends every body (static ones too); later ones only the bodies
        that can move and did.
        """
        force = force or not self._placed
        self._placed = True
        bodies = self.bodies if force else self.moving
        if not len(bodies):
            return 0
        pos, quat = data.xpos[bodies], data.xquat[bodies]
        if force:
            changed = np.ones(len(bodies), dtype=bool)
        else:
            dp = np.abs(pos - self._sent_pos[bodies]).max(axis=1)
            dq = np.abs(quat - self._sent_quat[bodies]).max(axis=1)
            changed = ~((dp < POSE_TOLERANCE) & (dq < POSE_TOLERANCE))
        if not changed.any():
            return 0
        with self.server.atomic():
            for i in np.flatnonzero(changed):
                b = int(bodies[i])
                handle = self.body_handles[b]
                handle.position = tuple(float(v) for v in pos[i])
                handle.wxyz = tuple(float(v) for v in quat[i])
        self._sent_pos[bodies[changed]] = pos[changed]
        self._sent_quat[bodies[changed]] = quat[changed]
        self.sent_updates += int(changed.sum())
        return int(changed.sum())

    def remove(self) -> None:
        """Take every node this drawing added off the scene."""
        with self.server.atomic():
            for handle in (*self.geom_handles.values(), *self.body_handles.values()):
                handle.remove()
        self.geom_handles.clear()
        self.body_handles.clear()

    @property
    def node_names(self) -> list[str]:
        """Every scene-tree path this drawing added (bodies, then geoms)."""
        return [self.body_path(int(b)) for b in self.bodies] + [
            h.name for h in self.geom_handles.values()
        ]
