"""Any policy saved by LeRobot (``save_pretrained``), run as an occbench policy.

The folder holds ``config.json``, ``model.safetensors`` and the policy's processor
pipelines (``policy_preprocessor.json``, ``policy_postprocessor.json`` and their state
files). The policy's input features name the observations it reads; each is mapped to
one occbench gives (``observation.images.<camera>`` to that camera, ``observation.state``
to the 8-D state, ``observation.sim_state`` to the MuJoCo state), and a policy that reads
anything else is refused when it is built. A policy trained on LeRobot's LIBERO datasets
(``observation.images.image``/``image2``) is fed through the ``libero`` conventions
(``occbench.dataset.conventions``): the same cameras, renamed and oriented as LeRobot's
LIBERO env presents them. Loading never reaches the network: the Hub is
switched off while it runs and torchvision backbone weights are not fetched (the saved
weights replace them). Inference is LeRobot's own: preprocessor, ``select_action`` (with
its action queue), postprocessor; all three are reset at the start of each episode.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.dataset import conventions as obs_conventions
from occbench.dataset.conventions import Conventions
from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.protocol import EpisodeContext

IMAGE_PREFIX = "observation.images."
VECTOR_SOURCES = {"observation.state": "state", "observation.sim_state": "sim_state"}
"""LeRobot feature names of occbench's non-image observations, and their ``obs`` keys."""
STATE_SHAPE = (8,)
ACTION_SHAPE = (7,)
PROCESSOR_FILES = ("policy_preprocessor.json", "policy_postprocessor.json")


def task_cameras() -> tuple[str, ...]:
    """The cameras the runner's environment renders for every task."""
    from occbench.env import CAMERA_ALIASES
    from occbench.scene.cameras import AGENTVIEW

    return (AGENTVIEW.name, *CAMERA_ALIASES)


def provided_keys() -> tuple[str, ...]:
    """The LeRobot feature names occbench can fill, in the order it lists them."""
    ring = (IMAGE_PREFIX + "ring_<degrees>", IMAGE_PREFIX + "overhead")
    return (*(IMAGE_PREFIX + c for c in task_cameras()), *ring, *VECTOR_SOURCES)


def can_render(camera: str) -> bool:
    """Whether the runner can give a policy this camera (the task's, or a ring camera)."""
    from occbench.scene.ring import named

    return camera in task_cameras() or bool(named((camera,)))  # ring cameras: added on demand


def pick_conventions(name: str, keys: list[str]) -> Conventions:
    """The conventions named (``auto``: the first whose image keys occbench can all fill)."""
    if name == "auto":
        return obs_conventions.detect(keys, can_render)
    try:
        return obs_conventions.get(name)
    except obs_conventions.ConventionsError as exc:
        raise PolicyError(str(exc)) from None


def observation_sources(
    keys: list[str], where: Path, conventions: Conventions = obs_conventions.OCCBENCH
) -> dict[str, str]:
    """For each LeRobot input key, the occbench observation key that fills it.

    Raises PolicyError naming every key occbench cannot fill.
    """
    sources, missing = {}, []
    for key in keys:
        camera = conventions.camera_of(key)
        if camera and can_render(camera):
            sources[key] = camera
        elif key in VECTOR_SOURCES:
            sources[key] = VECTOR_SOURCES[key]
        else:
            missing.append(key)
    if missing:
        raise PolicyError(
            f"{where}: the policy needs inputs occbench tasks cannot provide: "
            f"{', '.join(missing)} (occbench provides {', '.join(provided_keys())}), "
            "or LeRobot's LIBERO keys observation.images.image and observation.images.image2"
        )
    return sources


def image_size(shapes: dict[str, tuple[int, ...]], where: Path) -> int:
    """The one square size of the policy's (3, H, W) image inputs (128 if it has none)."""
    sizes = {tuple(s) for s in shapes.values()}
    if not sizes:
        return Needs().image_size
    (shape, *others) = sizes
    if others or len(shape) != 3 or shape[0] != 3 or shape[1] != shape[2]:
        listed = ", ".join(f"{k} {tuple(s)}" for k, s in shapes.items())
        raise PolicyError(
            f"{where}: occbench renders every camera as one square RGB size, "
            f"but the policy's images are {listed}"
        )
    return int(shape[1])


@dataclass(frozen=True)
class PolicyInputs:
    """What a saved LeRobot policy reads, and where occbench takes each input from.

    Attributes:
        conventions: how the policy's image keys are named and oriented.
        sources: LeRobot input key -> the occbench observation key that fills it.
        shapes: LeRobot input key -> its shape in the policy's config.
        needs: what an env must render and give for it.
    """

    conventions: Conventions
    sources: dict[str, str]
    shapes: dict[str, tuple[int, ...]]
    needs: Needs


def policy_inputs(
    shapes: dict[str, tuple[int, ...]],
    outputs: dict[str, Any],
    where: Path,
    conventions: str = "auto",
) -> PolicyInputs:
    """How occbench feeds a policy with these input shapes and output features.

    Raises PolicyError for an input occbench cannot fill, a state or action of another
    robot, or images that are not one square size. The in-process adapter and the
    ``lerobot-eval`` env plug-in (``integrations/lerobot_env_occbench``) both ask this.
    """
    keys = list(shapes)
    conv = pick_conventions(conventions, keys)
    sources = observation_sources(keys, where, conv)
    _check_shapes(shapes, outputs, where)
    images = {k: s for k, s in shapes.items() if k.startswith(IMAGE_PREFIX)}
    filled = set(sources.values())
    needs = Needs(
        cameras=tuple(sources[k] for k in images),
        image_size=image_size(images, where),
        state="state" in filled,
        sim_state="sim_state" in filled,
    )
    return PolicyInputs(conv, sources, dict(shapes), needs)


def saved_inputs(path: str | Path, conventions: str = "auto") -> PolicyInputs:
    """``policy_inputs`` of a saved policy, from its ``config.json`` alone (no weights).

    The keys are the config's input features as named there: what ``lerobot-eval``
    feeds (it replaces the saved preprocessor's renames by its ``--rename_map``).
    """
    where = Path(path)
    with hub_offline():
        config = _load_config(where, "cpu")
    shapes = {k: tuple(ft.shape) for k, ft in config.input_features.items()}
    return policy_inputs(shapes, config.output_features, where, conventions)


@contextlib.contextmanager
def hub_offline() -> Iterator[None]:
    """huggingface_hub refuses every request while the block runs."""
    from huggingface_hub import constants

    previous = constants.HF_HUB_OFFLINE
    constants.HF_HUB_OFFLINE = True
    try:
        yield
    finally:
        constants.HF_HUB_OFFLINE = previous


def check_folder(path: Path) -> None:
    """Refuse a folder that is not a policy saved with its processors."""
    if not (path / "config.json").is_file() or not (path / "model.safetensors").is_file():
        raise PolicyError(
            f"{path}: not a saved LeRobot policy (needs config.json and model.safetensors "
            "from policy.save_pretrained)"
        )
    absent = [name for name in PROCESSOR_FILES if not (path / name).is_file()]
    if absent:
        raise PolicyError(
            f"{path}: no {', '.join(absent)}; save the processors beside the policy "
            "(preprocessor.save_pretrained(path), postprocessor.save_pretrained(path))"
        )


class LeRobotPolicy:
    """A policy saved by LeRobot (ACT, Diffusion, SmolVLA...), loaded offline from its folder."""

    @dataclass(frozen=True)
    class Config:
        """Options of the LeRobot adapter.

        Attributes:
            path: the folder ``save_pretrained`` wrote (config, weights and processors).
            device: torch device to run the policy on (``cpu``, ``cuda``, ``cuda:1``...).
            instruction: language passed to the policy as ``task`` (default: the task's
                instruction, ``problem.language``: LIBERO's for LIBERO's suites).
            strict: refuse weights that do not match the model's parameters exactly.
            conventions: how the policy's inputs are named and oriented: ``occbench``,
                ``libero`` (LeRobot's LIBERO datasets: ``image``/``image2``, rotated), or
                ``auto``: the first whose image keys all name a camera occbench renders.
        """

        path: Path | None = None
        device: str = "cpu"
        instruction: str | None = None
        strict: bool = True
        conventions: str = "auto"

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        if self.config.path is None:
            raise PolicyError("the lerobot policy needs --policy-arg path=PRETRAINED_DIR")
        self.path = Path(self.config.path)
        check_folder(self.path)
        self.device = _device(self.config.device)
        with hub_offline():
            config = _load_config(self.path, str(self.device))
            self.preprocessor, self.postprocessor = _load_processors(config, self.path)
            self.features = dict(config.input_features)
            raw_keys = [_unrenamed(self.preprocessor).get(k, k) for k in self.features]
            shapes = {
                raw: tuple(ft.shape)
                for raw, ft in zip(raw_keys, self.features.values(), strict=True)
            }
            outputs, conv = config.output_features, self.config.conventions
            inputs = policy_inputs(shapes, outputs, self.path, conv)
            self.conventions, self.sources = inputs.conventions, inputs.sources
            self.shapes, self.needs = inputs.shapes, inputs.needs
            self.policy = _load_policy(config, self.path, self.config.strict)
        self.instruction = self.config.instruction or ""

    def reset(self, task: EpisodeContext) -> None:
        """Empty LeRobot's action queue and the pipelines' state; take the task's language."""
        self.instruction = self.config.instruction or task.problem.language
        self.policy.reset()
        self.preprocessor.reset()
        self.postprocessor.reset()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The next action of LeRobot's ``select_action``, unnormalised, as a (7,) array."""
        import torch
        from lerobot.policies.utils import prepare_observation_for_inference

        from occbench.dataset.format import ROBOT_TYPE

        frame = {}
        for key, source in self.sources.items():
            value = np.array(observation[source])
            if key.startswith(IMAGE_PREFIX):
                frame[key] = self.conventions.present(value)
                continue
            if value.shape != self.shapes[key]:
                raise PolicyError(
                    f"{key} has shape {value.shape} here but {self.shapes[key]} in the "
                    "policy's training data (a policy trained on another task's model?)"
                )
            frame[key] = value.astype(np.float32)
        with torch.inference_mode():
            batch = prepare_observation_for_inference(
                frame, self.device, self.instruction, ROBOT_TYPE
            )
            action = self.postprocessor(self.policy.select_action(self.preprocessor(batch)))
        return action.reshape(-1).to("cpu", torch.float64).numpy()


def _device(name: str) -> Any:
    import torch

    try:
        device = torch.device(name)
    except RuntimeError:
        raise PolicyError(f"device {name!r} is not a torch device (cpu, cuda, cuda:0...)") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise PolicyError(f"device {name!r}: no CUDA GPU is available here; use device=cpu")
    return device


def _load_config(path: Path, device: str) -> Any:
    """The saved policy config, set to run on ``device`` without fetching backbone weights."""
    import lerobot.policies  # noqa: F401  (registers LeRobot's policy types)
    from lerobot.configs.policies import PreTrainedConfig

    try:
        config = PreTrainedConfig.from_pretrained(path, local_files_only=True)
    except ValueError as exc:  # an unknown or missing policy type
        raise PolicyError(str(exc).splitlines()[0]) from None
    config.device = device
    if getattr(config, "pretrained_backbone_weights", None):
        config.pretrained_backbone_weights = None  # model.safetensors holds the backbone
    return config


def _load_processors(config: Any, path: Path) -> tuple[Any, Any]:
    """The saved pre- and postprocessor pipelines, the preprocessor moving data to the device."""
    from lerobot.policies.factory import make_pre_post_processors

    return make_pre_post_processors(
        config,
        pretrained_path=str(path),
        preprocessor_overrides={"device_processor": {"device": config.device}},
    )


def _load_policy(config: Any, path: Path, strict: bool) -> Any:
    """The policy with its saved weights, through its ``PreTrainedPolicy.from_pretrained``."""
    from lerobot.policies.factory import get_policy_class

    try:
        return get_policy_class(config.type).from_pretrained(
            path, config=config, local_files_only=True, strict=strict
        )
    except RuntimeError as exc:
        if "state_dict" not in str(exc):
            raise
        raise PolicyError(
            f"{path}: model.safetensors does not match a {config.type} model of this config "
            f"({str(exc).splitlines()[0]}); pass strict=false to load it anyway"
        ) from None


def _unrenamed(preprocessor: Any) -> dict[str, str]:
    """Policy feature name -> the name it is fed under, undoing the preprocessor's renames."""
    from lerobot.processor import RenameObservationsProcessorStep

    out = {}
    for step in preprocessor.steps:
        if isinstance(step, RenameObservationsProcessorStep):
            out.update({new: old for old, new in step.rename_map.items()})
    return out


def _check_shapes(shapes: dict[str, tuple[int, ...]], outputs: dict[str, Any], where: Path) -> None:
    """Refuse a state or action of another robot than occbench's Panda."""
    state = shapes.get("observation.state")
    if state is not None and state != STATE_SHAPE:
        raise PolicyError(
            f"{where}: the policy's observation.state has shape {state}; occbench's is "
            f"{STATE_SHAPE} (eef position 3, axis-angle 3, finger joints 2)"
        )
    action = outputs.get("action")
    if action is None or tuple(action.shape) != ACTION_SHAPE:
        found = None if action is None else tuple(action.shape)
        raise PolicyError(
            f"{where}: the policy's action has shape {found}; occbench's is {ACTION_SHAPE} "
            "(delta eef pose 6, gripper 1)"
        )
