"""``--env.type=occbench``: lerobot-eval's config of occbench's tasks, and the vector envs it makes.

``lerobot-eval`` makes the envs before the policy and hands them nothing of it, so the
observation a policy reads (its image keys, their conventions and size, the state) is
read from the saved policy's ``config.json``: ``--env.policy_path`` if given, else the
``--policy.path`` of the command line, read through LeRobot's own parser helper (as
LeRobot's ``EvalPipelineConfig`` reads it). With neither, or ``--env.conventions`` set
to a convention and no policy, the envs give LeRobot's LIBERO layout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.envs.utils import _LazyAsyncVectorEnv, freeze_after_episode_end
from lerobot.utils.constants import ACTION

from occbench import catalog, protocol
from occbench.dataset import conventions as obs_conventions
from occbench.policies.lerobot_adapter import PolicyInputs, policy_inputs, saved_inputs

from .env import STATE_KEY, ProtocolEnv, observation_key

ACTION_FEATURE = PolicyFeature(type=FeatureType.ACTION, shape=(7,))
DEFAULT_IMAGE_SIZE = 128
"""Image size without a policy to read and without a convention's own size."""


def cli_policy_path() -> str | None:
    """The ``--policy.path`` of lerobot-eval's command line (LeRobot's parser reads it)."""
    from lerobot.configs import parser

    return parser.get_path_arg("policy")


def default_inputs(conventions: str, image_size: int | None) -> PolicyInputs:
    """The agent view, the wrist camera and the state, named as ``conventions`` names them.

    ``auto`` without a policy is ``libero``: LeRobot's LIBERO env layout
    (``observation.images.image``/``image2`` at 256, ``observation.state``).
    """
    conv = obs_conventions.get("libero" if conventions == "auto" else conventions)
    size = image_size or conv.image_size or DEFAULT_IMAGE_SIZE
    keys = [conv.image_key("agentview"), conv.image_key("wrist")]
    shapes = {k: (3, size, size) for k in keys} | {STATE_KEY: (8,)}
    return policy_inputs(shapes, {ACTION: ACTION_FEATURE}, Path("--env"), conv.name)


def task_groups(spec: str) -> dict[str, list[str]]:
    """``{suite: [task ids]}`` of a comma-separated list of suites and task ids, in order."""
    groups: dict[str, list[str]] = {}
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        if item in catalog.suites():
            group, tasks = item, list(catalog.task_files(item))
        else:
            catalog.resolve(item)  # TaskNotFoundError naming the known tasks
            found = catalog.find_task(item)
            group = found[0].name if found is not None else Path(item).parent.name
            tasks = [catalog.canonical_id(item)]
        listed = groups.setdefault(group, [])
        listed.extend(t for t in tasks if t not in listed)
    if not groups:
        raise ValueError(f"--env.task={spec!r} names no suite or task")
    return groups


def make_protocol_env(
    task: str, inputs: PolicyInputs, max_steps: int, first_episode: int, stride: int,
    record_dir: str | None,
) -> ProtocolEnv:  # fmt: skip
    """One sub-env (a module-level function: AsyncVectorEnv's workers unpickle it)."""
    return ProtocolEnv(
        task,
        inputs,
        max_steps=max_steps,
        first_episode=first_episode,
        stride=stride,
        record_dir=record_dir,
    )


@EnvConfig.register_subclass("occbench")
@dataclass
class OccbenchEnv(EnvConfig):
    """occbench's tasks under occbench's scoring protocol, for ``lerobot-eval``.

    Attributes:
        task: comma-separated suites (``occlusion-lite``, ``occlusion``, ``libero_10``...)
            and task ids (``scene2_bowl``, ``occlusion/scene2_bowl``); one result group per
            suite, its tasks numbered in the suite's order.
        fps: the control rate (occbench's: 20 Hz); informational, as for LIBERO.
        episode_length: max policy steps of every task (default: each task's own, from its
            suite's metadata, as ``occbench score`` takes it).
        conventions: how images are named and oriented: ``auto`` (the policy's, as the
            in-process adapter picks them), ``occbench`` or ``libero``.
        image_size: image size when no policy is read (default: the convention's, or 128).
        policy_path: the saved policy whose inputs shape the observation (default:
            lerobot-eval's ``--policy.path``).
        record_dir: append each episode's occbench record (init state, seed, steps,
            success, sub-goals, final state) to ``record_dir/episodes.jsonl``.
    """

    task: str = "occlusion-lite"
    fps: int = protocol.CONTROL_HZ
    episode_length: int | None = None
    conventions: str = "auto"
    image_size: int | None = None
    policy_path: str | None = None
    record_dir: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=lambda: {ACTION: ACTION_FEATURE})
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION})

    def __post_init__(self) -> None:
        known = ("auto", *obs_conventions.names())
        if self.conventions not in known:
            raise ValueError(
                f"--env.conventions={self.conventions!r}: use one of {', '.join(known)}"
            )
        if self.episode_length is not None and self.episode_length < 1:
            raise ValueError(f"--env.episode_length={self.episode_length}: must be at least 1")
        if self.image_size is not None and self.image_size < 1:
            raise ValueError(f"--env.image_size={self.image_size}: must be at least 1")

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        """Unused: ``create_envs`` builds the envs itself."""
        return {}

    def inputs(self) -> PolicyInputs:
        """What the envs give: the policy's inputs when a policy is named, else the default."""
        path = self.policy_path or cli_policy_path()
        if path:
            return saved_inputs(path, self.conventions)
        return default_inputs(self.conventions, self.image_size)

    def describe(self, inputs: PolicyInputs) -> None:
        """Set ``features``/``features_map`` to the observation the envs give."""
        size = inputs.needs.image_size
        for key, shape in inputs.shapes.items():
            top, name = observation_key(key)
            raw = f"{top}/{name}" if name is not None else top
            visual = name is not None
            self.features[raw] = PolicyFeature(
                type=FeatureType.VISUAL if visual else FeatureType.STATE,
                shape=(size, size, 3) if visual else shape,
            )
            self.features_map[raw] = key

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, Any]]:
        """``{suite: {task index: vector env}}``; sub-env k plays episodes k, k + n, k + 2n..."""
        from occbench.eval.runner import resolve_max_steps
        from occbench.eval.score import check_init_states

        inputs = self.inputs()
        self.describe(inputs)
        out: dict[str, dict[int, Any]] = {}
        for group, tasks in task_groups(self.task).items():
            steps = resolve_max_steps(tuple(tasks), self.episode_length)
            for index, task in enumerate(tasks):
                check_init_states(task)
                make = partial(make_protocol_env, task, inputs, steps[task])
                fns: list[Callable[[], ProtocolEnv]] = [
                    partial(make, k, n_envs, self.record_dir) for k in range(n_envs)
                ]
                out.setdefault(group, {})[index] = self._vector(fns, use_async_envs)
        return out

    @staticmethod
    def _vector(fns: list[Callable[[], ProtocolEnv]], use_async: bool) -> Any:
        """A vector env whose finished sub-envs wait, frozen, for the batch's next reset.

        Gymnasium's autoreset would start a finished sub-env's next episode (and so use up
        its next init state) while the rest of the batch plays on; LeRobot's
        ``FreezeAfterEpisodeEnd`` absorbs that reset, so only lerobot-eval's own resets
        move a sub-env to its next episode.
        """
        if use_async and len(fns) > 1:
            return _LazyAsyncVectorEnv(fns)  # it wraps each in FreezeAfterEpisodeEnd itself
        return gym.vector.SyncVectorEnv(
            [freeze_after_episode_end(fn) for fn in fns],
            autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
        )
