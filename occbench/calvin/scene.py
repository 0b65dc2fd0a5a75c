"""CALVIN's play table in PyBullet, built from the user's ``calvin_env`` checkout, and
a frame of it restored from its observation vectors.

occbench imports none of ``calvin_env``'s code (it needs gym, hydra and more): it
reads the checkout's YAML configs (``conf/config_data_collection.yaml`` for the
robot, ``conf/scene/calvin_scene_<X>.yaml``, ``conf/cameras/cameras/*.yaml``) and
loads its URDFs in the order and with the arguments ``PlayTableSimEnv`` does (robot,
its base cylinder, the blocks, the table, the floor), so body ids, draw order and
therefore images are CALVIN's. A frame is restored the way ``PlayTableScene.reset``
and ``Robot.reset`` restore one: joint states reset, block poses set, light colours
changed; no physics is stepped.
"""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.calvin import RENDERERS, SCENES
from occbench.calvin.bullet import bullet, quiet_stdout
from occbench.calvin.cameras import BulletCamera
from occbench.calvin.errors import CalvinError

ROBOT_OBS_SIZE = 15
ARM_JOINTS = slice(7, 14)
GRIPPER_WIDTH = 6
TCP = slice(0, 6)
LIGHT_OFF = (1.0, 1.0, 1.0, 1.0)
BULLET_HZ = 240.0
_REF = re.compile(r"^\$\{([A-Za-z_][\w.]*)\}$")


def _yaml(path: Path) -> dict[str, Any]:
    import yaml

    if not path.is_file():
        raise CalvinError(f"{path} is missing: is the checkout a calvin_env one?")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalvinError(f"{path} is not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise CalvinError(f"{path} is not a YAML mapping")
    return data


def _defaults(cfg: dict[str, Any]) -> list[Any]:
    out = cfg.get("defaults", [])
    return out if isinstance(out, list) else []


def _resolve(value: Any, root: dict[str, Any], where: str) -> Any:
    """OmegaConf's ``${a.b}`` references (whole values only, which is all CALVIN uses)."""
    if isinstance(value, dict):
        return {k: _resolve(v, root, where) for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(v, root, where) for v in value]
    if isinstance(value, str) and (m := _REF.match(value)):
        node: Any = root
        for part in m.group(1).split("."):
            if not isinstance(node, dict) or part not in node:
                raise CalvinError(f"{where}: {value} refers to nothing")
            node = node[part]
        return _resolve(node, root, where)
    return value


@dataclass(frozen=True)
class CalvinSetup:
    """What the checkout says about one scene.

    Attributes:
        checkout: the ``calvin_env`` checkout.
        scene: ``A``, ``B``, ``C`` or ``D``.
        data_path: its URDF folder.
        robot: the robot config (``conf/robot/<name>.yaml``, defaults merged, resolved).
        scene_cfg: ``conf/scene/calvin_scene_<X>.yaml``, resolved.
        cameras: the static and gripper camera configs.
        robot_name: which robot config (``panda_longer_finger`` for data collection).
    """

    checkout: Path
    scene: str
    data_path: Path
    robot: dict[str, Any]
    scene_cfg: dict[str, Any]
    cameras: dict[str, dict[str, Any]]
    robot_name: str

    @property
    def static_camera(self) -> BulletCamera:
        """CALVIN's static camera, as its config gives it."""
        c = self.cameras["static"]
        return BulletCamera(
            "static",
            tuple(float(v) for v in c["look_from"]),  # type: ignore[arg-type]
            tuple(float(v) for v in c["look_at"]),  # type: ignore[arg-type]
            tuple(float(v) for v in c.get("up_vector", (0.0, 0.0, 1.0))),  # type: ignore[arg-type]
            float(c["fov"]),
            int(c["width"]),
            int(c["height"]),
            float(c["nearval"]),
            float(c["farval"]),
        )

    @property
    def robot_base(self) -> tuple[float, float, float]:
        """The robot's base position (the ring's azimuth 0 is towards it)."""
        x, y, z = (float(v) for v in self.robot["base_position"])
        return (x, y, z)

    @property
    def movable_objects(self) -> list[str]:
        """The blocks in ``scene_obs`` order."""
        return list(self.scene_cfg["objects"].get("movable_objects", {}))

    def scene_obs_labels(self) -> list[str]:
        """Names of the ``scene_obs`` entries (joints, lights, then each block's pose)."""
        table = self._table()
        names: list[str] = []
        for group in ("joints", "buttons", "switches", "lights"):
            names.extend(table.get(group, {}))
        for block in self.movable_objects:
            names.extend(f"{block}_{ax}" for ax in ("x", "y", "z", "rx", "ry", "rz"))
        return names

    def robot_obs_labels(self) -> list[str]:
        """Names of the ``robot_obs`` entries, as ``Robot.get_observation_labels``."""
        return [
            *[f"tcp_pos_{a}" for a in "xyz"],
            *[f"tcp_orn_{a}" for a in "xyz"],
            "gripper_opening_width",
            *[f"robot_joint_{i}" for i in self.robot["arm_joint_ids"]],
            "gripper_action",
        ]

    def _table(self) -> dict[str, Any]:
        fixed = self.scene_cfg["objects"].get("fixed_objects", {})
        for cfg in fixed.values():
            if "joints" in cfg or "lights" in cfg:
                return cfg
        return {}


def load_setup(checkout: str | Path, scene: str) -> CalvinSetup:
    """Read a ``calvin_env`` checkout's configs for scene ``A``..``D`` (one-line refusals)."""
    root = Path(checkout)
    if scene not in SCENES:
        raise CalvinError(f"--scene must be one of {', '.join(SCENES)}, got {scene!r}")
    if not (root / "conf").is_dir() or not (root / "data").is_dir():
        raise CalvinError(f"{root} is not a calvin_env checkout (no conf/ and data/ folders)")
    top = _yaml(root / "conf" / "config_data_collection.yaml")
    robot_name = "panda_longer_finger"
    for d in _defaults(top):
        if isinstance(d, dict) and "robot" in d:
            robot_name = str(d["robot"])
    robot = _robot(root / "conf" / "robot", robot_name)
    scene_cfg = _yaml(root / "conf" / "scene" / f"calvin_scene_{scene}.yaml")
    cams = {
        name: _yaml(root / "conf" / "cameras" / "cameras" / f"{name}.yaml")
        for name in ("static", "gripper")
    }
    tree = {"robot": robot, "scene": scene_cfg, "cameras": cams, **top}
    where = f"{root}/conf"
    robot, scene_cfg = _resolve(robot, tree, where), _resolve(scene_cfg, tree, where)
    cams = _resolve(cams, tree, where)
    data = Path(str(scene_cfg.get("data_path", top.get("data_path", "data"))))
    data = data if data.is_absolute() else root / data
    for key in ("filename", "arm_joint_ids", "gripper_joint_ids", "tcp_link_id"):
        if key not in robot:
            raise CalvinError(f"{root}/conf/robot/{robot_name}.yaml has no {key}")
    if not isinstance(scene_cfg.get("objects"), dict):
        raise CalvinError(f"{root}/conf/scene/calvin_scene_{scene}.yaml has no objects")
    return CalvinSetup(root, scene, data, robot, scene_cfg, cams, robot_name)


def _robot(folder: Path, name: str) -> dict[str, Any]:
    cfg = _yaml(folder / f"{name}.yaml")
    merged: dict[str, Any] = {}
    for d in _defaults(cfg):
        if isinstance(d, str) and d != "_self_":
            merged.update(_robot(folder, d))
    merged.update({k: v for k, v in cfg.items() if k != "defaults"})
    return merged


def egl_plugin() -> str | None:
    """The path of PyBullet's EGL renderer plugin, or None when it was not built."""
    spec = importlib.util.find_spec("eglRenderer")
    return spec.origin if spec is not None and spec.origin else None


class CalvinScene:
    """CALVIN's scene in its own PyBullet client (DIRECT), restorable frame by frame.

    Args:
        setup: the checkout's configs (``load_setup``).
        renderer: ``egl`` (PyBullet's EGL plugin; refused when it does not load), ``tiny``
            (TinyRenderer, CPU) or ``auto`` (EGL where it loads, TinyRenderer otherwise).
        max_size: the largest image to render (EGL's framebuffer).
    """

    def __init__(self, setup: CalvinSetup, renderer: str = "auto", max_size: int = 200) -> None:
        p = bullet()
        if renderer not in RENDERERS:
            raise CalvinError(f"--renderer must be one of {', '.join(RENDERERS)}, got {renderer!r}")
        self.p = p
        self.setup = setup
        with quiet_stdout():
            if renderer == "tiny":
                self.cid = p.connect(p.DIRECT)
            else:
                self.cid = p.connect(p.DIRECT, options=f"--width={max_size} --height={max_size}")
        if self.cid < 0:
            raise CalvinError("PyBullet cannot start a DIRECT client")
        self.renderer = "tiny"
        if renderer != "tiny":
            plugin = egl_plugin()
            with quiet_stdout():
                loaded = plugin is not None and (
                    p.loadPlugin(plugin, "_eglRendererPlugin", physicsClientId=self.cid) >= 0
                )
            if loaded:
                self.renderer = "egl"
            elif renderer == "egl":
                self.close()
                raise CalvinError("PyBullet's EGL plugin does not load here: use --renderer tiny")
        try:
            self._load()
        except BaseException:
            self.close()
            raise
        self.light_states = [0.0] * len(self.lights)
        self._warm = self.renderer == "tiny"

    def _load(self) -> None:
        """Bodies in ``PlayTableSimEnv``'s order, with its arguments."""
        p, cid, setup = self.p, self.cid, self.setup
        p.resetSimulation(physicsClientId=cid)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        p.setTimeStep(1.0 / BULLET_HZ, physicsClientId=cid)
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -9.8, physicsClientId=cid)
        p.setAdditionalSearchPath(setup.data_path.as_posix())
        robot = setup.robot
        base_pos = [float(v) for v in robot["base_position"]]
        base_orn = p.getQuaternionFromEuler([float(v) for v in robot["base_orientation"]])
        self.robot_uid = p.loadURDF(
            fileName=self._file(robot["filename"]),
            basePosition=base_pos,
            baseOrientation=base_orn,
            useFixedBase=True,
            physicsClientId=cid,
        )
        self._base_cylinder(base_pos, base_orn)
        self.arm_joints = [int(j) for j in robot["arm_joint_ids"]]
        self.gripper_joints = [int(j) for j in robot["gripper_joint_ids"]]
        self.tcp_link = int(robot["tcp_link_id"])
        scaling = float(setup.scene_cfg.get("global_scaling", 1.0))
        objects = setup.scene_cfg["objects"]
        self.blocks: list[int] = []
        for name, cfg in objects.get("movable_objects", {}).items():
            pos = cfg["initial_pos"] if isinstance(cfg["initial_pos"], list) else [0, 0, 0]
            orn = cfg["initial_orn"] if isinstance(cfg["initial_orn"], list) else [0, 0, 0]
            self.blocks.append(
                p.loadURDF(
                    self._file(cfg["file"], name),
                    pos,
                    p.getQuaternionFromEuler(orn),
                    globalScaling=scaling,
                    physicsClientId=cid,
                )
            )
        groups: dict[str, list[tuple[int, int]]] = {"joints": [], "buttons": [], "switches": []}
        self.lights: list[tuple[int, int, tuple[float, ...]]] = []  # (body, link, colour on)
        for name, cfg in objects.get("fixed_objects", {}).items():
            uid = p.loadURDF(
                self._file(cfg["file"], name),
                cfg["initial_pos"],
                p.getQuaternionFromEuler(cfg["initial_orn"]),
                globalScaling=scaling,
                physicsClientId=cid,
            )
            joints = {self._info(uid, j)[1].decode(): j for j in range(self._njoints(uid))}
            links = {self._info(uid, j)[12].decode(): j for j in range(self._njoints(uid))}
            for group, found in groups.items():
                for jname in cfg.get(group, {}):
                    if jname not in joints:
                        raise CalvinError(f"{cfg['file']} has no joint {jname}")
                    found.append((uid, joints[jname]))
            for lname, lcfg in cfg.get("lights", {}).items():
                if lcfg["link"] not in links:
                    raise CalvinError(f"{cfg['file']} has no link {lcfg['link']} ({lname})")
                self.lights.append((uid, links[lcfg["link"]], tuple(lcfg["color"])))
        # scene_obs order: every door, then every button, switch and light (PlayTableScene)
        self.joints = [*groups["joints"], *groups["buttons"], *groups["switches"]]
        p.loadURDF(self._file("plane/plane.urdf", "floor"), physicsClientId=cid)
        self.scene_obs_size = len(self.joints) + len(self.lights) + 6 * len(self.blocks)

    def _file(self, rel: str, what: str = "robot") -> str:
        path = self.setup.data_path / rel
        if not path.is_file():
            raise CalvinError(f"{path} ({what}) is missing from the checkout")
        return path.as_posix()

    def _info(self, uid: int, j: int) -> tuple:
        return self.p.getJointInfo(uid, j, physicsClientId=self.cid)

    def _njoints(self, uid: int) -> int:
        return self.p.getNumJoints(uid, physicsClientId=self.cid)

    def _base_cylinder(self, base_pos: list[float], base_orn: tuple[float, ...]) -> None:
        """The white pedestal ``Robot.add_base_cylinder`` adds (visual only)."""
        import math

        p = self.p
        pos = list(base_pos)
        pos[2] /= 2
        angle = p.getEulerFromQuaternion(base_orn)[2]
        pos[0] -= math.cos(angle) * 0.05
        pos[1] -= math.sin(angle) * 0.05
        shape = p.createVisualShape(
            shapeType=p.GEOM_CYLINDER,
            rgbaColor=[1, 1, 1, 1],
            radius=0.13,
            length=base_pos[2],
            visualFramePosition=pos,
            physicsClientId=self.cid,
        )
        p.createMultiBody(baseVisualShapeIndex=shape, physicsClientId=self.cid)

    def restore(self, robot_obs: np.ndarray, scene_obs: np.ndarray) -> None:
        """Set the robot's and the scene's state from CALVIN's vectors (no physics step)."""
        p, cid = self.p, self.cid
        if len(scene_obs) != self.scene_obs_size:
            raise ValueError(
                f"scene_obs has {len(scene_obs)} values, the scene {self.scene_obs_size}"
            )
        if len(robot_obs) != ROBOT_OBS_SIZE:
            raise ValueError(f"robot_obs has {len(robot_obs)} values, CALVIN's {ROBOT_OBS_SIZE}")
        n = len(self.joints)
        for (uid, j), value in zip(self.joints, scene_obs[:n], strict=True):
            p.resetJointState(uid, j, float(value), physicsClientId=cid)
        for (uid, link, on), state in zip(
            self.lights, scene_obs[n : n + len(self.lights)], strict=True
        ):
            if state not in (0, 1):
                raise ValueError(f"a light's state is {state}, not 0 or 1")
            colour = list(on) if state == 1 else list(LIGHT_OFF)
            p.changeVisualShape(uid, link, rgbaColor=colour, physicsClientId=cid)
        self.light_states = [float(v) for v in scene_obs[n : n + len(self.lights)]]
        poses = np.asarray(scene_obs[n + len(self.lights) :], dtype=float).reshape(-1, 6)
        for uid, pose in zip(self.blocks, poses, strict=True):
            orn = p.getQuaternionFromEuler(pose[3:])
            p.resetBasePositionAndOrientation(uid, pose[:3], orn, physicsClientId=cid)
        for j, value in zip(self.arm_joints, robot_obs[ARM_JOINTS], strict=True):
            p.resetJointState(self.robot_uid, j, float(value), physicsClientId=cid)
        finger = float(robot_obs[GRIPPER_WIDTH]) / 2
        for j in self.gripper_joints:
            p.resetJointState(self.robot_uid, j, finger, physicsClientId=cid)

    def observe(self, gripper_action: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(robot_obs, scene_obs)`` read back from PyBullet in CALVIN's layout.

        The TCP pose comes from forward kinematics at the restored joints; CALVIN's own
        recorded TCP fields lag the joints by one substep (field facts, section 8). Lights
        are read from their colours with TinyRenderer; PyBullet's EGL plugin does not
        report colours back, so there they are the states last set (as CALVIN's ``Light``
        keeps them).
        """
        p, cid = self.p, self.cid
        tcp_pos, tcp_orn = p.getLinkState(
            self.robot_uid, self.tcp_link, computeForwardKinematics=1, physicsClientId=cid
        )[:2]
        width = sum(
            p.getJointState(self.robot_uid, j, physicsClientId=cid)[0] for j in self.gripper_joints
        )
        arm = [p.getJointState(self.robot_uid, j, physicsClientId=cid)[0] for j in self.arm_joints]
        robot = np.array(
            [*tcp_pos, *p.getEulerFromQuaternion(tcp_orn), width, *arm, gripper_action]
        )
        scene = [p.getJointState(uid, j, physicsClientId=cid)[0] for uid, j in self.joints]
        if self.renderer == "tiny":
            for uid, link, on in self.lights:
                rgba = p.getVisualShapeData(uid, physicsClientId=cid)
                colour = next(tuple(v[7]) for v in rgba if v[1] == link)
                scene.append(1.0 if np.allclose(colour, on) else 0.0)
        else:  # EGL's plugin keeps the colours: the states set, as CALVIN's Light keeps them
            scene.extend(self.light_states)
        for uid in self.blocks:
            pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=cid)
            scene.extend([*pos, *p.getEulerFromQuaternion(orn)])
        return robot, np.array(scene)

    def render(
        self,
        camera: BulletCamera,
        view: tuple[float, ...] | None = None,
        projection: tuple[float, ...] | None = None,
    ) -> np.ndarray:
        """(H, W, 3) uint8 RGB of ``camera`` (matrices may be passed in, precomputed)."""
        if not self._warm:
            # EGL's first two renders of a process have no shadows (field facts, section 8)
            with quiet_stdout():  # the plugin reports its GL vendor on first use
                for _ in range(2):
                    self._get(camera, view, projection)
            self._warm = True
        w, h, rgba = self._get(camera, view, projection)
        return np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]

    def _get(self, camera: BulletCamera, view: Any, projection: Any) -> tuple[int, int, Any]:
        w, h, rgba, _, _ = self.p.getCameraImage(
            width=camera.width,
            height=camera.height,
            viewMatrix=view if view is not None else camera.view_matrix(),
            projectionMatrix=projection if projection is not None else camera.projection_matrix(),
            flags=self.p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.cid,
        )
        return w, h, rgba

    def close(self) -> None:
        """Disconnect the client."""
        if self.cid is not None and self.cid >= 0:
            try:
                with quiet_stdout():
                    self.p.disconnect(physicsClientId=self.cid)
            except Exception:  # noqa: BLE001  (already gone)
                pass
            self.cid = -1
