"""One occbench task under occbench's scoring protocol, as a gymnasium env for ``lerobot-eval``.

Each reset starts the env's next episode the way ``occbench score`` starts it
(``occbench.protocol.start_episode``): episode k restores init state k (wrapping) and runs
the ten warm-up steps; the episode ends when the goal holds (terminated) or after the
task's max policy steps (truncated). As in ``occbench.eval.episode.run_episode``, actions
outside [-1, 1] are clipped and counted, and a non-finite action or an unstable simulation
ends the episode as a failure with its reason. A goal that already holds after the warm-up
is a success in 0 steps: the first step ends the episode without moving the simulation.

The observation is LeRobot's layout, as ``lerobot.envs.utils.preprocess_observation`` reads
it: ``pixels`` (one image per image key of the policy, named and oriented in its
conventions), ``agent_pos`` (the 8-D state: ``observation.state``) and, for a policy that
reads it, ``sim_state`` (``observation.sim_state``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from occbench import catalog, protocol
from occbench.eval.episode import EpisodeRecord, check_action, unstable
from occbench.policies.lerobot_adapter import IMAGE_PREFIX, PolicyInputs

STATE_KEY = "observation.state"
"""The LeRobot key that ``preprocess_observation`` fills from ``agent_pos``."""
OBS_PREFIX = "observation."


def observation_key(key: str) -> tuple[str, str | None]:
    """Where a LeRobot input key sits in this env's observation: (top key, image name)."""
    if key.startswith(IMAGE_PREFIX):
        return "pixels", key.removeprefix(IMAGE_PREFIX)
    if key == STATE_KEY:
        return "agent_pos", None
    return key.removeprefix(OBS_PREFIX), None


class ProtocolEnv(gymnasium.Env):
    """Episodes ``first_episode``, ``first_episode + stride``... of one task, under the protocol.

    Args:
        task: an occbench task id (``scene2_bowl``, ``occlusion/scene2_bowl``, ``libero_10/...``).
        inputs: the policy's inputs (``occbench.policies.lerobot_adapter.saved_inputs``).
        max_steps: policy steps after which an episode is truncated.
        first_episode: the episode index of the first reset (sub-env k of a batch of n: k).
        stride: how far each reset moves on (the batch size n: sub-envs share the episodes).
        record_dir: append each episode's occbench record to ``record_dir/episodes.jsonl``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": protocol.CONTROL_HZ}

    def __init__(
        self,
        task: str,
        inputs: PolicyInputs,
        *,
        max_steps: int,
        first_episode: int = 0,
        stride: int = 1,
        record_dir: str | Path | None = None,
    ) -> None:
        self.task = task
        self.problem = catalog.load(task)
        self.task_description = self.problem.language  # the language lerobot-eval passes on
        self._max_episode_steps = max_steps  # lerobot-eval's rollout reads this name
        self.inputs = inputs
        self.render_mode = "rgb_array"
        self.n_init_states = catalog.task_info(task).init_states
        self.record_dir = Path(record_dir) if record_dir is not None else None
        self._next_episode, self._stride = first_episode, stride
        self._env: Any = None  # built on first use: a suite's envs are made at once, run in turn
        size = inputs.needs.image_size
        image = spaces.Box(0, 255, shape=(size, size, 3), dtype=np.uint8)
        obs: dict[str, spaces.Space] = {}
        for key in inputs.sources:
            top, name = observation_key(key)
            if name is not None:
                obs.setdefault("pixels", spaces.Dict({}))[name] = image  # type: ignore[index]
            elif key == STATE_KEY:
                obs[top] = spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float64)
            else:  # observation.sim_state: the model's state size
                size_of = self.occ_env.get_state().shape
                obs[top] = spaces.Box(-np.inf, np.inf, shape=size_of, dtype=np.float64)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(7,), dtype=np.float32)
        self.episode = self.init_index = -1
        self._seed: int | None = None
        self._obs: dict[str, np.ndarray] = {}
        self._info: dict[str, Any] = {}
        self._ended = True

    @property
    def occ_env(self) -> Any:
        """The ``occbench.env.OccEnv`` underneath, rendering what the policy reads."""
        if self._env is None:
            from occbench.env import OccEnv
            from occbench.scene import ring

            needs = self.inputs.needs
            self._env = OccEnv(
                self.task,
                cameras=needs.cameras,
                image_size=needs.image_size,
                sim_state=needs.sim_state,
                extra_cameras=ring.named(needs.cameras),
            )
        return self._env

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start the next episode: its init state, then the warm-up (``options`` are ignored)."""
        super().reset(seed=seed)
        env = self.occ_env
        self.episode, self._next_episode = self._next_episode, self._next_episode + self._stride
        self.init_index = protocol.init_index(self.episode, self.n_init_states)
        self._seed = seed
        obs, info = protocol.start_episode(env, seed=seed, init_index=self.init_index)
        self._obs, self._info = obs, info
        self.steps = self.clipped = 0
        self.error: str | None = None
        self._success = bool(info["success"])
        self._ended = False
        self._t0 = time.perf_counter()
        return self._observation(obs), self._info_out()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One policy step; the episode ends as ``occbench score`` ends it."""
        if self._ended:
            raise RuntimeError(f"{self.task}: step() after the episode ended; call reset()")
        if not self._success:
            self._act(action)
        terminated = self._success or self.error is not None
        truncated = not terminated and self.steps >= self._max_episode_steps
        if terminated or truncated:
            self._ended = True
            self._record()
        return (
            self._observation(self._obs),
            float(self._success),
            terminated,
            truncated,
            (self._info_out()),
        )

    def _act(self, action: np.ndarray) -> None:
        try:
            chunk = check_action(action)
            if len(chunk) != 1:
                raise ValueError(f"one action per step, got {len(chunk)}")
        except ValueError as exc:
            self.error = f"{type(exc).__name__}: {exc}"
            return
        a = chunk[0]
        if np.any(np.abs(a) > 1.0):
            self.clipped += 1
            a = np.clip(a, -1.0, 1.0)
        self._obs, _, terminated, _, self._info = self.occ_env.step(a)
        self.steps += 1
        self._success = bool(terminated)
        self.error = unstable(self.occ_env.data)
        if self.error is not None:
            self._success = False

    def _observation(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        present = self.inputs.conventions.present
        for key, source in self.inputs.sources.items():
            top, name = observation_key(key)
            if name is not None:
                out.setdefault("pixels", {})[name] = present(obs[source])
            else:
                out[top] = np.asarray(obs[source], dtype=np.float64)
        return out

    def _info_out(self) -> dict[str, Any]:
        return {
            "is_success": self._success,
            "episode": self.episode,
            "init_index": self.init_index,
            "steps": self.steps,
        }

    def record(self) -> EpisodeRecord:
        """The current episode as ``occbench score`` records it, with its final 8-D state."""
        final = self.occ_env.proprio().tolist()
        return EpisodeRecord(
            self.task,
            self.episode,
            self.init_index,
            self._seed,  # type: ignore[arg-type]  (None when lerobot-eval is run unseeded)
            self._success and self.error is None,
            self.steps,
            round(time.perf_counter() - self._t0, 3),
            protocol.subgoals(self._info),
            self.error,
            self.clipped,
            {"final_state": final},
        )

    def _record(self) -> None:
        if self.record_dir is not None:
            from occbench.eval.runner import append_record

            self.record_dir.mkdir(parents=True, exist_ok=True)
            append_record(self.record_dir, self.record())

    def render(self) -> np.ndarray:
        """The agent view now, upright (lerobot-eval's videos)."""
        if "agentview" in self._obs:
            return self._obs["agentview"]
        return self.occ_env.render_cameras(("agentview",))["agentview"]

    def close(self) -> None:
        """Free the simulation and its renderer (a later reset builds them again)."""
        if self._env is not None:
            self._env.close()
            self._env = None
