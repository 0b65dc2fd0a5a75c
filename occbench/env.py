"""The gymnasium environment: a task file in, images and state out, ``evaluate()`` in ``info``.

Action: ``Box(-1, 1, (7,))``, robosuite's OSC_POSE deltas at 20 Hz (at most
0.05 m and 0.5 rad per step) and the gripper (-1 open, +1 close). Observation:
the requested cameras (uint8, upright), ``state`` (end-effector position 3,
axis-angle 3, gripper joint positions 2) and, on request, ``sim_state`` (the
flattened MuJoCo integration state, which ``set_state`` restores exactly).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces
from robosuite.utils.transform_utils import quat2axisangle

from occbench import catalog
from occbench.bddl import Problem
from occbench.init_states import InitStateError
from occbench.protocol import CONTROL_HZ
from occbench.scene.cameras import CameraSpec
from occbench.scene.render import CameraRenderer
from occbench.scene.scene import WRIST_CAMERA, TabletopScene
from occbench.scene.view import SceneView

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
CAMERA_ALIASES = {"wrist": WRIST_CAMERA}
DEFAULT_CAMERAS = ("agentview", "wrist")


def real_numbers(values: Any, what: str) -> np.ndarray:
    """``values`` as float64, refusing complex (its imaginary part would be dropped) or text."""
    a = np.asarray(values)
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{what} must be real numbers, got dtype {a.dtype}")
    return a.astype(np.float64)


class OccEnv(gymnasium.Env):
    """One occbench task as a gymnasium environment.

    Args:
        task: a task id (``scene2_bowl``), a path to a ``.bddl`` file, or a parsed Problem.
        image_size: height and width of every camera image.
        cameras: cameras to render each step, by name (``agentview``, ``wrist``,
            any extra camera's name); empty: no frame is ever rendered.
        sim_state: add the flattened MuJoCo state to each observation.
        extra_cameras: camera specs added to the model (the ring, for example).
        max_steps: steps after which an episode is truncated (None: never).
        layout_seed: seed of the fixture layout (part of the model's identity).
        init_states: flattened states that ``reset(options={"init_state": i})`` picks from.
        render_mode: ``"rgb_array"`` makes ``render()`` return the agent view.
        robot_look: ``"simple"`` (the robot's collision meshes: fast on a CPU) or
            ``"mesh"`` (its detailed visual meshes); default: the arena's (``simple`` for
            occbench's table, ``mesh`` in LIBERO's arenas, as LIBERO draws it).
        model_xml: compile this stored model (from a recorded dataset) instead of
            building one from the task; ``extra_cameras`` are injected into it.
        provider: the world to build in, by object provider name (``libero``: LIBERO's
            objects and arenas); default: the provider of the task id's suite
            (``occlusion/<stem>``: ``libero``; ``occlusion-lite/<stem>`` or a bare
            ``<stem>`` or the file's path: ``builtin``), else the first provider that
            knows every category.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str | Path | Problem,
        *,
        image_size: int = 128,
        cameras: Sequence[str] = DEFAULT_CAMERAS,
        sim_state: bool = False,
        extra_cameras: Sequence[CameraSpec] = (),
        max_steps: int | None = None,
        layout_seed: int = 0,
        init_states: np.ndarray | None = None,
        render_mode: str | None = None,
        robot_look: str | None = None,
        model_xml: str | None = None,
        provider: str | None = None,
    ) -> None:
        self.problem = task if isinstance(task, Problem) else catalog.load(task)
        self.task = task if isinstance(task, str) else self.problem.path
        if provider is None and not isinstance(task, Problem):
            provider = catalog.provider_of(task)  # the provider follows the id's suite
        self.scene = TabletopScene(
            self.problem,
            cameras=extra_cameras,
            layout_seed=layout_seed,
            model_xml=model_xml,
            provider=provider,
        )
        self.scene.outputs_elsewhere = True  # observation, success, visuals: step() below
        self.model: mujoco.MjModel = self.scene.sim.model._model
        self.data: mujoco.MjData = self.scene.sim.data._data
        self.image_size = image_size
        self.cameras = tuple(cameras)
        known = {s.name for s in self.scene.camera_specs} | set(CAMERA_ALIASES)
        unknown = [c for c in self.cameras if c not in known]
        if unknown:
            raise ValueError(f"unknown cameras {unknown}; this scene has {sorted(known)}")
        self.with_sim_state = sim_state
        self.max_steps = max_steps
        self.init_states = init_states
        self.render_mode = render_mode
        self.robot_look = robot_look or self.scene.arena_spec.robot_look
        self._renderer: CameraRenderer | None = None
        self._state_size = mujoco.mj_stateSize(self.model, STATE_SPEC)
        eef_body = self.scene.robots[0].robot_model.eef_name["right"]
        self._eef_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, eef_body)
        self._steps = 0
        self.action_space = spaces.Box(-1.0, 1.0, shape=(7,), dtype=np.float32)
        image = spaces.Box(0, 255, shape=(image_size, image_size, 3), dtype=np.uint8)
        obs: dict[str, spaces.Space] = {c: image for c in self.cameras}
        obs["state"] = spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float64)
        if sim_state:
            obs["sim_state"] = spaces.Box(
                -np.inf, np.inf, shape=(self._state_size,), dtype=np.float64
            )
        self.observation_space = spaces.Dict(obs)

    # -- state -----------------------------------------------------------------

    def get_state(self) -> np.ndarray:
        """The flattened MuJoCo integration state (time, qpos, qvel, act, warm start, ...)."""
        out = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, out, STATE_SPEC)
        return out

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from ``get_state`` exactly, then recompute derived quantities."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self._state_size,):
            raise ValueError(
                f"state has shape {state.shape}; this model's states have ({self._state_size},)"
            )
        mujoco.mj_setState(self.model, self.data, state, STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        self.scene.restore_controller_state()
        self.scene.refresh_visuals()

    @property
    def model_hash(self) -> str:
        """sha256 of the compiled model (install-specific paths removed)."""
        return self.scene.model_hash

    # -- gymnasium API ---------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """New episode: sample the :init predicates, or restore ``options["init_state"]``.

        ``init_state`` is an index into ``init_states`` or a flattened state.
        """
        super().reset(seed=seed)
        self.scene.placement_rng = self.np_random
        self.scene.reset()
        init = (options or {}).get("init_state")
        if init is not None:
            self.set_state(self._init_state(init))
        self.scene.refresh_visuals()
        self._steps = 0
        obs = self._observe()
        return obs, {**self.scene.evaluate(), "model_hash": self.model_hash}

    def _init_state(self, init: int | np.ndarray) -> np.ndarray:
        if isinstance(init, (int, np.integer)):
            if self.init_states is None:
                self.init_states = self.load_init_states()
            return self.init_states[int(init) % len(self.init_states)]
        return np.asarray(init, dtype=np.float64)

    def load_init_states(self) -> np.ndarray:
        """The task's stored init states, refused if they belong to another model."""
        if self.task is None:
            raise InitStateError("init_state given as an index but this env has no init_states")
        return catalog.init_states(self.task, self)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One 20 Hz control step; ``terminated`` when the goal holds."""
        a = real_numbers(action, "the action")
        if a.shape != (7,):
            raise ValueError(f"action must have shape (7,), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"the action must be finite numbers, got {a.tolist()}")
        self.scene.step(a)
        # robosuite's split step leaves positions one physics substep behind the state:
        # bring position-dependent quantities (poses, contacts) up to date, so images,
        # evaluate() and a restored get_state() all describe the same instant
        mujoco.mj_fwdPosition(self.model, self.data)
        self.scene.refresh_visuals()
        self._steps += 1
        info = self.scene.evaluate()
        success = info["success"]
        truncated = self.max_steps is not None and self._steps >= self.max_steps
        return self._observe(), float(success), success, truncated, info

    def proprio(self) -> np.ndarray:
        """End-effector position (3), axis-angle (3) and gripper finger positions (2), now.

        Same conventions as robosuite's ``robot0_eef_pos``/``robot0_eef_quat``/
        ``robot0_gripper_qpos`` (and so LIBERO's), read from the current physics.
        """
        robot = self.scene.robots[0]
        eef = self.data.site_xpos[robot.eef_site_id["right"]]
        quat_wxyz = self.data.xquat[self._eef_body]
        fingers = self.data.qpos[robot._ref_gripper_joint_pos_indexes["right"]]
        return np.concatenate([eef, quat2axisangle(quat_wxyz[[1, 2, 3, 0]]), fingers])

    def _observe(self) -> dict[str, np.ndarray]:
        obs = self.render_cameras(self.cameras) if self.cameras else {}
        obs["state"] = self.proprio()
        if self.with_sim_state:
            obs["sim_state"] = self.get_state()
        return obs

    def render_cameras(
        self, cameras: Sequence[str], size: int | None = None
    ) -> dict[str, np.ndarray]:
        """Images of the named cameras at the current state."""
        names = [CAMERA_ALIASES.get(c, c) for c in cameras]
        images = self.renderer.render(self.data, names, size or self.image_size)
        return {c: images[n] for c, n in zip(cameras, names, strict=True)}

    @property
    def renderer(self) -> CameraRenderer:
        """The env's offscreen renderer (made on first use)."""
        if self._renderer is None:
            self._renderer = CameraRenderer(self.model, self.robot_look)
        return self._renderer

    def render(self) -> np.ndarray | None:
        """The agent view, when ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        return self.render_cameras(("agentview",))["agentview"]

    def evaluate(self) -> dict[str, bool]:
        """Success and each sub-goal at the current state."""
        return self.scene.evaluate()

    def scene_view(self) -> SceneView:
        """Live read access to the simulation, for privileged policies (experts)."""
        assert self.scene.index is not None
        eef = self.scene.robots[0].eef_site_id["right"]
        return SceneView(self.scene.index, self.model, self.data, int(eef))

    def close(self) -> None:
        """Free the GL contexts and the simulation."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.scene.close()


def make(task: str | Path | Problem, **options: Any) -> OccEnv:
    """An ``OccEnv`` for a task id, a ``.bddl`` path or a Problem (options: see OccEnv)."""
    return OccEnv(task, **options)
