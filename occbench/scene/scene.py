"""Problem -> a robosuite 1.5 scene: LIBERO's kitchen table, a mounted Panda, objects, cameras.

Fixtures are placed once, when the model is built, from a layout seed (so the
compiled model and its hash are fixed for a task); movable objects and
articulations are drawn at every reset from the scene's placement generator.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import mujoco
import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.objects import MujocoObject
from robosuite.models.tasks import ManipulationTask

from occbench.bddl import BDDLError, BDDLReferenceError, Predicate, Problem, Region
from occbench.objects import registry
from occbench.objects.base import ObjectProvider
from occbench.protocol import CONTROL_HZ
from occbench.scene import placement
from occbench.scene.cameras import CameraSpec
from occbench.scene.control import LeanControl
from occbench.scene.index import (
    TABLE_TOP_Z,
    InstanceIndex,
    JointIndex,
    SceneError,
    SceneIndex,
    SiteIndex,
    free_joint,
    name2id,
    subtree_bodies,
)
from occbench.scene.world import BUILTIN_ARENA, World, choose_world

TABLE_FULL_SIZE = (1.0, 1.2, 0.05)
WORKSPACE_NAMES = frozenset(
    {"kitchen_table", "main_table", "living_room_table", "study_table", "coffee_table", "table"}
)
WRIST_CAMERA = "robot0_eye_in_hand"
ARTICULATION_PREDICATES = {
    "Open": ("open", True),
    "Close": ("open", False),
    "TurnOn": ("turn", True),
    "TurnOff": ("turn", False),
}
DROP_HEIGHT = 0.002  # movables start this far above their support and settle
DRAWN_RANGE_M = 0.05
DRAWN_YAW_RAD = math.radians(5.0)
"""A fixture's region wider than this (or holding several ranges or yaw ranges) is drawn
anew at every reset, so its place is part of each init state (see ``drawn_region``)."""
GRIPPER_STATE_SIZE = 2  # robosuite's PandaGripper.current_action


ROBOT_PREFIXES = ("robot0_", "gripper0_", "fixed_mount0_")
ROBOT_MESH_GROUP = 3  # the robot's detailed visual meshes: shown only with robot_look="mesh"
ROBOT_COLOURS = {"robot0_": "0.92 0.92 0.92 1", "gripper0_": "0.25 0.25 0.25 1"}
MOUNT_COLOUR = "0.30 0.30 0.30 1"


def restyle_robot(task: ManipulationTask) -> None:
    """Move the robot's detailed visual meshes to their own geom group; colour its collision meshes.

    On llvmpipe the Panda's visual meshes (about 170k triangles) cost four fifths of a
    frame; its collision meshes (15k) draw the same silhouette. occbench renders the
    collision meshes by default and the visual meshes on request (see scene.render).
    """
    for body in task.worldbody.iter("body"):
        name = body.get("name", "")
        if not name.startswith(ROBOT_PREFIXES):
            continue
        colour = next((c for p, c in ROBOT_COLOURS.items() if name.startswith(p)), MOUNT_COLOUR)
        for geom in body.findall("geom"):
            if geom.get("group") == "1":
                geom.set("group", str(ROBOT_MESH_GROUP))
            elif geom.get("group", "0") == "0":
                geom.set("rgba", colour)
                geom.attrib.pop("material", None)


def drawn_region(region: Region) -> bool:
    """Whether a fixture on ``region`` is drawn per reset rather than fixed in the model.

    LIBERO draws every fixture in its region at each reset; its regions are 1-2 cm wide,
    and occbench fixes such a fixture at the region's centre (built-in look: a draw of
    the layout seed), so the model and its hash stay fixed. A region over
    ``DRAWN_RANGE_M`` (5 cm) across, or a yaw range over ``DRAWN_YAW_RAD`` (5 degrees), or
    several of either, asks for the place to vary: the fixture becomes a mocap body
    (welded, immovable) placed at each reset, and its place is in the flattened state
    (``mjSTATE_INTEGRATION`` holds ``mocap_pos``/``mocap_quat``), so init states pin it.
    """
    ranges = np.asarray(region.ranges, dtype=float).reshape(-1, 4)
    wide = bool(np.any(ranges[:, 2:] - ranges[:, :2] > DRAWN_RANGE_M))
    yaws = region.yaw_rotation or ()
    turned = any(hi - lo > DRAWN_YAW_RAD for lo, hi in yaws)
    return wide or turned or len(ranges) > 1 or len(yaws) > 1


def geom_footprints(
    m: mujoco.MjModel, d: mujoco.MjData, inst: InstanceIndex
) -> list[placement.Footprint]:
    """One table-plane rectangle per geom of an instance, in its current pose.

    An open door or drawer counts where it is, and a door at an angle counts as the
    turned slab it is, not as the box around it.
    """
    boxes = []
    for g in np.flatnonzero(np.isin(m.geom_bodyid, inst.bodies)):
        rot = d.geom_xmat[g].reshape(3, 3)
        centre = d.geom_xpos[g] + rot @ m.geom_aabb[g, :3]
        # the geom's box seen from above: its local x/y half-extents turned by its yaw
        # (geoms that tilt out of the plane fall back to their world-aligned box)
        if abs(rot[2, 2]) > 0.999:
            yaw = math.atan2(rot[1, 0], rot[0, 0])
            hx, hy = m.geom_aabb[g, 3], m.geom_aabb[g, 4]
        else:
            yaw = 0.0
            hx, hy = (np.abs(rot) @ m.geom_aabb[g, 3:])[:2]
        boxes.append(
            placement.Footprint(float(centre[0]), float(centre[1]), float(hx), float(hy), yaw)
        )
    return boxes


def is_workspace(name: str, category: str) -> bool:
    """True for the table the task happens on: it is the arena, not an object."""
    return name in WORKSPACE_NAMES or category in WORKSPACE_NAMES


def model_hash(xml: str, extra_cameras: Sequence[str] = ()) -> str:
    """sha256 of a model's XML, install-specific file paths reduced to file names.

    Extra cameras (the ring) are left out: they change what can be rendered, not the
    physics, so states stay valid whichever cameras a build adds.
    """
    root = ET.fromstring(xml)
    world = root.find("worldbody")
    for cam in list(world.findall("camera")):
        if cam.get("name") in extra_cameras:
            world.remove(cam)
    xml = ET.tostring(root, encoding="unicode")
    normal = re.sub(r'(file|meshdir|texturedir|assetdir)="[^"]*?([^/"]*)"', r'\1="\2"', xml)
    return hashlib.sha256(normal.encode()).hexdigest()


def inject_cameras(xml: str, cameras: Sequence[CameraSpec]) -> str:
    """A model's XML with fixed cameras added to its worldbody (names must be new)."""
    root = ET.fromstring(xml)
    world = root.find("worldbody")
    if world is None:
        raise SceneError("the model XML has no <worldbody>")
    have = {c.get("name") for c in root.iter("camera")}
    clash = sorted(have & {c.name for c in cameras})
    if clash:
        raise SceneError(f"the model already has cameras named {clash}")
    for spec in cameras:
        world.append(spec.mjcf())
    return ET.tostring(root, encoding="unicode")


def check_assets(xml: str) -> None:
    """Refuse a model whose mesh or texture files are not on this machine, naming the first."""
    for elem in ET.fromstring(xml).iter():
        path = elem.get("file")
        if path and elem.tag in ("mesh", "texture", "hfield", "skin") and not Path(path).exists():
            raise SceneError(
                f"model asset {path} ({elem.tag} {elem.get('name')!r}) is not on this machine: "
                "install the library versions the data was recorded with"
            )


class TabletopScene(ManipulationEnv):
    """A BDDL problem realised as a robosuite manipulation environment.

    Args:
        problem: the parsed task file.
        cameras: extra fixed cameras added to the model (the ring, for example).
        layout_seed: seed of the fixture layout; part of the model's identity.
        provider: the world to build in, by object provider name (``libero``); default:
            the first provider that knows every category (see ``occbench.scene.world``).
            Its arena for the problem name is the scene's arena.
        model_xml: compile this stored model (a recorded dataset's) instead of the one
            built from the problem; ``cameras`` are injected into it and its asset paths
            are moved to this install. It must hold the problem's objects, by name.
        **kwargs: passed to robosuite's ``ManipulationEnv``.

    ``lean_control`` (class attribute, True): control substeps between policy steps run
    through :class:`occbench.scene.control.LeanControl` (robosuite's numbers, fewer
    Python calls); False keeps robosuite's own path throughout.
    ``outputs_elsewhere`` (False): set by :class:`occbench.env.OccEnv`, which computes
    its own observation, success and visuals after each step; robosuite's step then
    skips its per-substep observables, its reward (a second goal evaluation) and the
    visual refresh. None of them feeds the physics.
    """

    lean_control = True
    outputs_elsewhere = False

    def __init__(
        self,
        problem: Problem,
        *,
        cameras: Sequence[CameraSpec] = (),
        layout_seed: int = 0,
        provider: str | None = None,
        model_xml: str | None = None,
        **kwargs: Any,
    ) -> None:
        self.problem = problem
        self._stored_xml = inject_cameras(model_xml, cameras) if model_xml else None
        self.world: World = choose_world(problem, provider)
        self.arena_spec = self.world.arena
        self.camera_specs = (self.arena_spec.agentview, *cameras)
        self.layout_seed = layout_seed
        self.placement_rng = np.random.default_rng(0)
        self._provider_name = self.world.provider or None
        self._objects: dict[str, tuple[MujocoObject, ObjectProvider, str, bool]] = {}
        self._fixture_footprints: list[placement.Footprint] = []
        self._drawn: dict[str, Region] = {}
        self.index: SceneIndex | None = None
        self._lean: LeanControl | None = None
        options: dict[str, Any] = dict(
            robots="Panda",
            controller_configs=load_composite_controller_config(robot="Panda"),
            use_camera_obs=False,
            has_renderer=False,
            has_offscreen_renderer=False,
            render_camera=None,
            hard_reset=False,
            ignore_done=True,
            control_freq=CONTROL_HZ,
            horizon=10**9,
        )
        if self.arena_spec.robot_mount is not None:
            options["base_types"] = self.arena_spec.robot_mount
        options.update(kwargs)
        super().__init__(**options)

    # -- model -----------------------------------------------------------------

    def _load_model(self) -> None:
        super()._load_model()
        robot = self.robots[0].robot_model
        spec = self.arena_spec
        if spec is BUILTIN_ARENA:
            robot.set_base_xpos(robot.base_xpos_offset["table"](TABLE_FULL_SIZE[0]))
        else:
            robot.set_base_xpos(list(spec.robot_base))
        if spec.robot_init_qpos is not None:
            self.robots[0].init_qpos = np.array(spec.robot_init_qpos)
        arena = spec.make()
        arena.set_origin([0, 0, 0])
        rng = np.random.default_rng(self.layout_seed)
        self._objects.clear()
        self._fixture_footprints = []
        self._drawn = {}
        for decl in self.problem.declarations:
            if self._is_workspace(decl.name, decl.category):
                continue
            provider = registry.find(decl.category, self._provider_name)
            obj = provider.build(decl.category, decl.name, fixture=decl.fixture)
            self._objects[decl.name] = (obj, provider, decl.category, decl.fixture)
            if decl.fixture:
                self._place_fixture(decl.name, obj, provider, decl.category, rng)
        task = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[r.robot_model for r in self.robots],
            mujoco_objects=[o for o, *_ in self._objects.values()],
        )
        for spec in self.camera_specs:
            task.worldbody.append(spec.mjcf())
        restyle_robot(task)
        visual = task.root.find("visual")
        quality = visual.find("quality")
        if quality is None:
            quality = visual.makeelement("quality", {})
            visual.append(quality)
        quality.set("offsamples", "0")  # llvmpipe: multisampling costs more than it shows
        quality.set("shadowsize", "0")
        if self.arena_spec.finish is not None:
            self.arena_spec.finish(task.root)
        # mjData.userdata carries the gripper's command ramp (robosuite keeps it in Python),
        # so the flattened MuJoCo state is the whole state of the env.
        size = task.root.find("size")
        size.set("nuserdata", str(GRIPPER_STATE_SIZE))
        self.model = task

    def _init_predicate(self, name: str, kinds: Sequence[str]) -> Predicate | None:
        for p in self.problem.init:
            if p.name in kinds and p.args and p.args[0] == name:
                return p
        return None

    def _place_fixture(
        self,
        name: str,
        obj: MujocoObject,
        provider: ObjectProvider,
        category: str,
        rng: np.random.Generator,
    ) -> None:
        pred = self._init_predicate(name, ("On",))
        if pred is None:
            raise SceneError(f"fixture {name!r} has no (On {name} <table region>) in :init")
        region = self._table_region(pred, name)
        info = provider.info(category)
        if drawn_region(region):
            obj.get_obj().set("mocap", "true")
            self._drawn[name] = region
        if self.arena_spec.placement == "libero":
            self._place_fixture_libero(obj, region)
            return
        if name in self._drawn:  # the model's place: the centre (reset draws the real one)
            x, y, yaw = self._region_centre(region)
        else:
            x, y, yaw = placement.place(
                name, region, info.footprint, self._fixture_footprints, rng
            )
        obj.set_pos([x, y, TABLE_TOP_Z - float(obj.bottom_offset[2])])
        obj.set_euler([0.0, 0.0, yaw])

    @staticmethod
    def _region_centre(region: Region) -> tuple[float, float, float]:
        """The middle of a region's first range and of its first yaw range."""
        xmin, ymin, xmax, ymax = region.ranges[0]
        yaw = float(np.mean(region.yaw_rotation[0])) if region.yaw_rotation else 0.0
        return (xmin + xmax) / 2.0, (ymin + ymax) / 2.0, yaw

    def _draw_fixtures(self, rng: np.random.Generator, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """Place each drawn fixture (``drawn_region``) anew in its region: its mocap pose.

        Built-in look: a draw that keeps its footprint clear of the other fixtures'
        (``placement.place``); LIBERO's look: x, y and yaw uniform in the region, as
        LIBERO's fixture sampler draws them.
        """
        if not self._drawn:
            return
        assert self.index is not None
        mujoco.mj_kinematics(m, d)
        occupied = [
            box
            for inst in self.index.instances.values()
            if inst.fixture and inst.name != self.index.workspace and inst.name not in self._drawn
            for box in geom_footprints(m, d, inst)
        ]
        origin = self.arena_spec.origin
        for name, region in self._drawn.items():
            inst = self.index.instance(name)
            mocap = int(m.body_mocapid[inst.root_body])
            if self.arena_spec.placement == "libero":
                x, y, yaw = placement.sample_in_region(region, rng, origin[:2])
            else:
                assert inst.info is not None
                x, y, yaw = placement.place(name, region, inst.info.footprint, occupied, rng)
            d.mocap_pos[mocap][:2] = (x, y)
            d.mocap_quat[mocap] = (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))

    def _place_fixture_libero(self, obj: MujocoObject, region: Region) -> None:
        """LIBERO's fixture placement at the centre of its (centimetre-wide) region.

        LIBERO draws a fixture anew in its region at every reset (regions are 1-2 cm
        wide); occbench fixes it at the region's centre and the middle of its yaw range,
        so the model and its hash stay fixed.
        """
        spec = self.arena_spec
        cx, cy, yaw = self._region_centre(region)
        x = spec.origin[0] + cx
        y = spec.origin[1] + cy
        z = spec.origin[2] + spec.fixture_z - float(obj.bottom_offset[2])
        obj.set_pos([x, y, z])
        obj.set_euler([0.0, 0.0, yaw])

    def _is_workspace(self, name: str, category: str) -> bool:
        """True for the surface the task happens on in this arena: it is not an object."""
        names = self.arena_spec.workspace_names
        return name in names or category in names

    def _table_region(self, pred: Predicate, instance: str) -> Region:
        key = pred.args[1]
        try:
            region = self.problem.region(key)
        except BDDLError:
            line, col = (pred.span.line, pred.span.col) if pred.span else (0, 0)
            raise BDDLReferenceError(
                f"{instance!r} is placed on {key!r}, which is not a declared region",
                self.problem.path or "<string>",
                line,
                col,
            ) from None
        if region.is_site or not self._is_workspace(region.target, region.target):
            raise SceneError(f"{instance!r}: region {key!r} is not a table region")
        return region

    def _initialize_sim(self, xml_string: str | None = None) -> None:
        xml = xml_string or self._stored_xml or self.model.get_xml()
        for processor in self._xml_processors:  # robosuite's moves asset paths to this install
            xml = processor(xml)
        check_assets(xml)
        self.model_xml = xml
        self.model_hash = model_hash(xml, [c.name for c in self.camera_specs[1:]])
        super()._initialize_sim(xml)

    # -- references ------------------------------------------------------------

    def _setup_references(self) -> None:
        super()._setup_references()
        self.index = self._build_index(self.sim.model._model)

    def _build_index(self, m: mujoco.MjModel) -> SceneIndex:
        owner = np.full(m.ngeom, -1, dtype=np.int64)
        instances: dict[str, InstanceIndex] = {}
        spec = self.arena_spec
        workspace = next(
            (d.name for d in self.problem.fixtures if self._is_workspace(d.name, d.category)),
            spec.workspace if spec is not BUILTIN_ARENA else "kitchen_table",
        )
        table = name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.workspace)
        instances[workspace] = InstanceIndex(
            workspace, "table", True, 0, table, subtree_bodies(m, table)
        )
        sites: dict[str, SiteIndex] = {}
        joints: list[JointIndex] = []
        for ordinal, (name, (obj, provider, category, fixture)) in enumerate(
            self._objects.items(), start=1
        ):
            root = name2id(m, mujoco.mjtObj.mjOBJ_BODY, obj.root_body)
            free_q = free_v = -1
            if not fixture:
                j = free_joint(m, obj.joints)
                free_q, free_v = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            info = provider.info(category)
            instances[name] = InstanceIndex(
                name,
                category,
                fixture,
                ordinal,
                root,
                subtree_bodies(m, root),
                free_q,
                free_v,
                info,
            )
            for site in info.sites:
                key = f"{name}_{site}"
                sites[key] = SiteIndex(key, name2id(m, mujoco.mjtObj.mjOBJ_SITE, key), name, site)
            for art in info.articulations:
                j = name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_{art.joint}")
                joints.append(JointIndex(name, art, int(m.jnt_qposadr[j])))
        body_owner = np.full(m.nbody, -1, dtype=np.int64)
        for inst in instances.values():
            body_owner[list(inst.bodies)] = inst.ordinal
        owner[:] = body_owner[m.geom_bodyid]
        table_regions = {
            r.key: r
            for r in self.problem.regions
            if not r.is_site and self._is_workspace(r.target, r.target)
        }
        names = spec.workspace_names | {spec.workspace}
        aliases = {n: workspace for n in names if n != workspace}
        return SceneIndex(
            instances,
            owner,
            sites,
            tuple(joints),
            table_regions,
            workspace,
            aliases,
            spec.origin,
        )

    # -- reset -----------------------------------------------------------------

    def _reset_internal(self) -> None:
        super()._reset_internal()
        self._sample_init_state(self.placement_rng)
        self._save_controller_state()

    def _pre_action(self, action: np.ndarray, policy_step: bool = False) -> None:
        if not policy_step and self._lean is not None:
            self._lean.substep()  # robosuite's substep, same numbers (occbench.scene.control)
            return
        super()._pre_action(action, policy_step)
        if policy_step:
            self._save_controller_state()
            self._lean = self._lean_for_this_step()

    def _lean_for_this_step(self) -> LeanControl | None:
        """The lean substeps of this step's robot, checked once per policy step.

        Controllers and the model change only between steps (reset, a model load), so a
        cache still current at the policy step is current for its substeps.
        """
        if not self.lean_control or len(self.robots) != 1:
            return None
        lean, robot = self._lean, self.robots[0]
        if lean is not None and lean.current():
            return lean
        return LeanControl(robot, self.sim) if LeanControl.fits(robot, self.sim) else None

    def _save_controller_state(self) -> None:
        gripper = self.robots[0].gripper["right"]
        self.sim.data._data.userdata[:GRIPPER_STATE_SIZE] = gripper.current_action

    def restore_controller_state(self) -> None:
        """After a MuJoCo state is restored: put the gripper's command ramp back from userdata."""
        gripper = self.robots[0].gripper["right"]
        gripper.current_action = self.sim.data._data.userdata[:GRIPPER_STATE_SIZE].copy()

    def _sample_init_state(self, rng: np.random.Generator) -> None:
        """Realise the :init predicates: articulations first, then object poses."""
        assert self.index is not None
        m, d = self.sim.model._model, self.sim.data._data
        self._draw_fixtures(rng, m, d)
        for p in self.problem.init:
            if p.name in ARTICULATION_PREDICATES:
                kind, want_on = ARTICULATION_PREDICATES[p.name]
                for j in self.index.joints_of(p.args[0], kind):
                    lo, hi = j.articulation.on_range if want_on else j.articulation.off_range
                    d.qpos[j.qpos] = rng.uniform(lo, hi)
        mujoco.mj_forward(m, d)
        libero = self.arena_spec.placement == "libero"
        occupied: list[Any]
        if libero:
            occupied = [(n, self._disc(n, m, d)) for n, (*_, fx) in self._objects.items() if fx]
        else:
            # fixtures as they are now (an open drawer or door reaches beyond the closed footprint)
            occupied = [
                box
                for inst in self.index.instances.values()
                if inst.fixture and inst.name != self.index.workspace
                for box in geom_footprints(m, d, inst)
            ]
        placed: set[str] = set()
        pending = [
            p
            for p in self.problem.init
            if p.name in ("On", "In") and not self.index.instance(p.args[0]).fixture
        ]
        while pending:
            ready = [p for p in pending if self._support_ready(p, placed)]
            if not ready:
                raise SceneError(
                    "circular placement in :init: " + ", ".join(str(p) for p in pending)
                )
            for p in ready:
                if libero:
                    self._place_movable_libero(p, occupied, rng, m, d)
                else:
                    self._place_movable(p, occupied, rng, m, d)
                placed.add(p.args[0])
                pending.remove(p)
                mujoco.mj_forward(m, d)

    def _support_ready(self, p: Predicate, placed: set[str]) -> bool:
        assert self.index is not None
        support = p.args[1]
        if support in self.index.table_regions:
            return True
        owner = self.index.sites[support].owner if support in self.index.sites else support
        if self.index.aliases.get(owner, owner) not in self.index.instances:
            raise self._unknown_support(p)
        inst = self.index.instance(owner)
        return inst.fixture or inst.name in placed

    def _unknown_support(self, p: Predicate) -> BDDLReferenceError:
        """``p``'s support is no table region, site or instance: say so at ``p``'s place,
        naming a region's target that is not in the scene when the name is such a region's."""
        name, support = p.args
        message = f"{name!r} is placed on {support!r}, which is no region, site or object"
        for region in self.problem.regions:
            target = self.index.aliases.get(region.target, region.target)
            if support.endswith(f"_{region.name}") and target not in self.index.instances:
                message += f" (region {region.name!r} is on {region.target!r}, not in the scene)"
        line, col = (p.span.line, p.span.col) if p.span else (0, 0)
        return BDDLReferenceError(message, self.problem.path or "<string>", line, col)

    def _place_movable(
        self,
        p: Predicate,
        occupied: list[placement.Footprint],
        rng: np.random.Generator,
        m: mujoco.MjModel,
        d: mujoco.MjData,
    ) -> None:
        assert self.index is not None
        name, support = p.args
        inst = self.index.instance(name)
        assert inst.info is not None
        yaw = 0.0
        if support in self.index.table_regions:
            region = self.index.table_regions[support]
            x, y, yaw = placement.place(name, region, inst.info.footprint, occupied, rng)
            z = TABLE_TOP_Z
        elif support in self.index.sites:
            site = self.index.sites[support]
            x, y, zc = d.site_xpos[site.site_id]
            half_z = m.site_size[site.site_id][2]
            z = zc - half_z if p.name == "In" else zc + half_z
        else:
            base = self.index.instance(support)
            x, y, zb = d.xpos[base.root_body]
            z = zb + (base.info.height if base.info else 0.0)
        quat = np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])
        d.qpos[inst.free_qpos : inst.free_qpos + 7] = [x, y, z + DROP_HEIGHT, *quat]
        d.qvel[inst.free_qvel : inst.free_qvel + 6] = 0.0

    def _disc(self, name: str, m: mujoco.MjModel, d: mujoco.MjData) -> placement.Disc:
        """An instance as LIBERO's samplers see it, where it is now."""
        assert self.index is not None
        obj = self._objects[name][0]
        x, y, z = d.xpos[self.index.instance(name).root_body]
        return placement.Disc(
            float(x), float(y), float(obj.horizontal_radius), float(z), float(obj.top_offset[2])
        )

    def _place_movable_libero(
        self,
        p: Predicate,
        occupied: list[tuple[str, placement.Disc]],
        rng: np.random.Generator,
        m: mujoco.MjModel,
        d: mujoco.MjData,
    ) -> None:
        """Place one movable as LIBERO's samplers do (libero/envs/regions).

        On a table region: a range picked uniformly, x/y uniform in it, the bottom
        ``object_z`` above the workspace top, rejected while its disc meets a placed
        one. On a site: x/y within half the site's extent around its centre, the bottom
        on the site's top face (``In``: at the site's centre). On an object: centred on
        it, the bottom 1 cm above its top. The rotation is the category's LIBERO rotation.
        """
        assert self.index is not None
        name, support = p.args
        inst = self.index.instance(name)
        assert inst.info is not None
        obj = self._objects[name][0]
        radius = float(obj.horizontal_radius)
        bottom = float(obj.bottom_offset[2])
        spec = self.arena_spec
        skip = ""
        if support in self.index.table_regions:
            region = self.index.table_regions[support]

            def draw() -> tuple[float, float, float]:
                x, y = placement.libero_region_xy(
                    region, rng, spec.origin, radius, spec.keep_inside
                )
                return x, y, spec.origin[2] + spec.object_z - bottom

        elif support in self.index.sites:
            site = self.index.sites[support]
            skip = site.owner
            centre = d.site_xpos[site.site_id]
            half = np.abs(d.site_xmat[site.site_id].reshape(3, 3)) @ m.site_size[site.site_id]
            inside = p.name == "In"

            def draw() -> tuple[float, float, float]:
                if inside:
                    return float(centre[0]), float(centre[1]), float(centre[2]) - bottom
                hx, hy = half[0] / 2.0 - radius, half[1] / 2.0 - radius
                x = centre[0] + (rng.uniform(-hx, hx) if hx > 0 else 0.0)
                y = centre[1] + (rng.uniform(-hy, hy) if hy > 0 else 0.0)
                return float(x), float(y), float(centre[2] + half[2]) - bottom

        else:
            base = self.index.instance(support)
            skip = base.name
            top = float(self._objects[base.name][0].top_offset[2])
            bx, by, bz = d.xpos[base.root_body]

            def draw() -> tuple[float, float, float]:
                return float(bx), float(by), float(bz) + top + 0.01 - bottom

        others = [disc for owner, disc in occupied if owner != skip]
        check = support in self.index.table_regions or support in self.index.sites
        for _ in range(placement.MAX_TRIES * 5):
            x, y, z = draw()
            if not check or not any(o.blocks(x, y, radius, z, bottom) for o in others):
                break
        else:
            raise placement.PlacementError(name, support, placement.MAX_TRIES * 5)
        quat = placement.libero_quat(inst.info.rotation, rng)
        d.qpos[inst.free_qpos : inst.free_qpos + 7] = [x, y, z, *quat]
        d.qvel[inst.free_qvel : inst.free_qvel + 6] = 0.0
        occupied.append((name, placement.Disc(x, y, radius, z, float(obj.top_offset[2]))))

    # -- robosuite hooks -------------------------------------------------------

    def reward(self, action: np.ndarray | None = None) -> float:
        """1.0 when the goal holds, else 0.0 (occbench scores success, not reward).

        0.0 without evaluating while ``outputs_elsewhere`` (OccEnv evaluates the goal).
        """
        if self.outputs_elsewhere:
            return 0.0
        return float(self._check_success())

    def _check_success(self) -> bool:
        return bool(self.evaluate()["success"])

    def _post_action(self, action: np.ndarray) -> tuple[float, bool, dict]:
        if not self.outputs_elsewhere:
            self.refresh_visuals()
        return super()._post_action(action)

    def _update_observables(self, force: bool = False) -> None:
        if force or not self.outputs_elsewhere:
            super()._update_observables(force)

    # -- occbench API ----------------------------------------------------------

    def evaluate(self) -> dict[str, bool]:
        """The goal's sub-goals and success (see occbench.scene.predicates)."""
        from occbench.scene.predicates import evaluate

        assert self.index is not None
        return evaluate(self.index, self.sim.model._model, self.sim.data._data, self.problem.goal)

    def refresh_visuals(self) -> None:
        """Bring visual-only state (the stove's burner) in line with the physics."""
        m, d = self.sim.model._model, self.sim.data._data
        for name, (_, provider, category, _) in self._objects.items():
            provider.refresh_visuals(category, name, m, d)
