"""Observation conventions: how a policy's or dataset's keys and images map to occbench's.

occbench's own convention names each image ``observation.images.<camera>`` and keeps
frames upright (row 0 at the top). LeRobot's LIBERO convention, the one every
policy trained on its LIBERO datasets expects, differs in names and orientation:

- ``observation.images.image`` is the agent view and ``observation.images.image2`` the
  wrist camera, at 256 x 256 (LeRobot's ``LiberoEnv``: ``camera_name_mapping`` and
  ``observation_height/width``);
- LeRobot's ``LiberoEnv`` hands robosuite's frames on as rendered, rows bottom-up
  (OpenGL's order: the upright image flipped vertically), and its
  ``LiberoProcessorStep`` then flips both height and width (a 180-degree rotation),
  as the datasets were stored. Composed, the policy sees the upright image mirrored
  left to right: ``upright[:, ::-1]``. (Checked against rpent-libero's env: its
  agentview frame is ``mujoco.Renderer``'s upright frame flipped vertically, mean
  absolute difference 14 grey levels against 43-71 for the other three flips.)
- ``observation.state`` is the same 8 numbers in both: eef position (3), axis-angle
  of the eef quaternion (3), gripper finger positions (2).

A convention is found by name in the ``occbench.conventions`` entry-point group
(``occbench``, ``libero``), as policies are, so ``--conventions libero`` selects it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from occbench.dataset.errors import ConventionsError

GROUP = "occbench.conventions"
IMAGE_PREFIX = "observation.images."


@dataclass(frozen=True)
class Conventions:
    """How observation keys and images are named and oriented.

    Attributes:
        name: the convention's registered name.
        cameras: image key suffix -> occbench camera (``{"image": "agentview"}``); empty
            means the suffix is the occbench camera's own name.
        image_size: the size its images have (None: any).
        flip_rows: images are stored upside down relative to occbench's.
        flip_cols: images are stored mirrored left to right relative to occbench's.
    """

    name: str
    cameras: Mapping[str, str] = field(default_factory=dict)
    image_size: int | None = None
    flip_rows: bool = False
    flip_cols: bool = False

    def camera_of(self, key: str) -> str | None:
        """The occbench camera that fills image key ``key`` (None: not an image key)."""
        if not key.startswith(IMAGE_PREFIX):
            return None
        suffix = key.removeprefix(IMAGE_PREFIX)
        return self.cameras.get(suffix) if self.cameras else suffix

    def image_key(self, camera: str) -> str:
        """The image key under which this convention stores occbench camera ``camera``."""
        if not self.cameras:
            return IMAGE_PREFIX + camera
        for suffix, cam in self.cameras.items():
            if cam == camera:
                return IMAGE_PREFIX + suffix
        raise ConventionsError(
            f"the {self.name} convention has no key for camera {camera!r} (it has "
            f"{', '.join(f'{IMAGE_PREFIX}{s} = {c}' for s, c in self.cameras.items())})"
        )

    def dataset_key(self, camera: str) -> str:
        """The key a dataset in this convention stores ``camera`` under.

        The convention's own name for the camera, else occbench's (ring views keep
        ``observation.images.ring_060`` in a LIBERO-layout dataset). ``collect``,
        ``replay`` and ``export`` all name cameras through this one mapping.
        """
        try:
            return self.image_key(camera)
        except ConventionsError:
            return IMAGE_PREFIX + camera

    def present(self, image: np.ndarray) -> np.ndarray:
        """An occbench (upright, H x W x C) image as this convention stores it."""
        rows = slice(None, None, -1) if self.flip_rows else slice(None)
        cols = slice(None, None, -1) if self.flip_cols else slice(None)
        return np.ascontiguousarray(image[rows, cols])

    def restore(self, image: np.ndarray) -> np.ndarray:
        """An image of this convention back in occbench's orientation (flips are involutions)."""
        return self.present(image)

    def frame(self, observation: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """occbench's observation (camera names, ``state``) as this convention's keys."""
        out: dict[str, np.ndarray] = {}
        for key, value in observation.items():
            if key == "state":
                out["observation.state"] = value
            elif key == "sim_state":  # occbench datasets' name: not a LeRobot policy input
                out["sim_state"] = value
            elif np.ndim(value) == 3:
                out[self.image_key(key)] = self.present(value)
        return out


OCCBENCH = Conventions("occbench")
"""occbench's own: ``observation.images.<camera>``, upright, any size."""
LIBERO = Conventions(
    "libero",
    cameras={"image": "agentview", "image2": "wrist"},
    image_size=256,
    flip_rows=False,
    flip_cols=True,
)
"""LeRobot's LIBERO datasets and env: ``image``/``image2``, 256, robosuite's frame rotated."""


def names() -> tuple[str, ...]:
    """The registered conventions' names."""
    return tuple(sorted(ep.name for ep in metadata.entry_points(group=GROUP)))


def get(name: str | Conventions) -> Conventions:
    """The registered convention ``name`` (a Conventions passes through)."""
    if isinstance(name, Conventions):
        return name
    eps = {ep.name: ep for ep in metadata.entry_points(group=GROUP)}
    if name not in eps:
        known = ", ".join(sorted(eps)) or "(none registered)"
        raise ConventionsError(f"unknown conventions {name!r}; known: {known}")
    try:
        found = eps[name].load()
    except (ImportError, AttributeError) as exc:  # metadata of an older install (a moved module)
        raise ConventionsError(
            f"conventions {name!r} ({eps[name].value}) does not load ({exc}); "
            "reinstall the package that registers it (pip install -e .)"
        ) from None
    found = found() if callable(found) else found
    if not isinstance(found, Conventions):
        raise ConventionsError(f"conventions {name!r} ({eps[name].value}) is not a Conventions")
    return found


def detect(keys: Iterable[str], can_render: Callable[[str], bool]) -> Conventions:
    """The first registered convention (occbench's first) whose image keys all name a camera.

    Args:
        keys: a policy's input keys (``observation.images.image``...).
        can_render: whether occbench can render a camera of that name for the policy.
    """
    image_keys = [k for k in keys if k.startswith(IMAGE_PREFIX)]
    registered = names()
    order = [OCCBENCH, *(get(n) for n in registered if n != OCCBENCH.name)]
    for conv in order:
        cams = [conv.camera_of(k) for k in image_keys]
        if all(c is not None and can_render(c) for c in cams):
            return conv
    return OCCBENCH
