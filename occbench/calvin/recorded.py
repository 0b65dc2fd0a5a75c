"""How CALVIN rendered a split's recorded frames, and which of them no restore reproduces.

CALVIN's ``datarenderer.py`` restores each recorded PyBullet state (positions and
velocities), takes one physics step, then renders; the split stores the state
observations of the recording, before that step. So no restore from the stored vectors
draws the recorded image exactly: CALVIN's own restore (``scene.reset`` then
``robot.reset``) and occbench's, which equal each other bit for bit, come within
``MIN_PSNR`` of it. One kind of frame is further off: the first image each renderer
process draws with EGL has no shadows (EGL's first renders of a process lack them), so
the first frame of each of the ``processes`` the split was rendered in is named, and
not held to the floor. Both facts are read from the ``.hydra/merged_config.yaml`` the
datarenderer saves (``env.use_egl``, ``processes``); a split without it is held to the
floor on every frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.calvin.errors import CalvinError

MERGED_CONFIG = Path(".hydra") / "merged_config.yaml"
FIRST_EGL_FRAME = (
    "the first frame CALVIN's renderer process drew with EGL (EGL's first images of a "
    "process have no shadows): no restore reproduces it"
)


@dataclass(frozen=True)
class RecordedRendering:
    """How the split's frames were rendered, as its config says.

    Attributes:
        renderer: ``egl``, ``tiny`` or None (the split does not say).
        processes: how many renderer processes drew it (None: not said, so not drawn by
            CALVIN's datarenderer, whose config holds ``processes``).
        where: the config that says it (None: there is none).
    """

    renderer: str | None
    processes: int | None
    where: Path | None


def recorded_rendering(root: Path) -> RecordedRendering:
    """What the split's ``.hydra/merged_config.yaml`` says of its rendering."""
    import yaml

    path = Path(root) / MERGED_CONFIG
    if not path.is_file():
        return RecordedRendering(None, None, None)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalvinError(f"{path} is not valid YAML ({str(exc).splitlines()[0]})") from None
    data = data if isinstance(data, dict) else {}
    env = data.get("env") if isinstance(data.get("env"), dict) else {}
    egl: Any = env.get("use_egl")
    renderer = None if not isinstance(egl, bool) else ("egl" if egl else "tiny")
    processes = data.get("processes")
    return RecordedRendering(
        renderer, int(processes) if isinstance(processes, int) and processes > 0 else None, path
    )


def unreproducible_frames(ids: np.ndarray, rendering: RecordedRendering) -> dict[int, str]:
    """``{frame: why}``: the recorded frames no restore reproduces (``ids``: the split's
    ``ep_start_end_ids``). CALVIN's datarenderer gives each of its processes a contiguous
    share of the episodes (``np.array_split``); with EGL, each share's first frame."""
    if rendering.renderer != "egl" or rendering.processes is None:
        return {}  # not drawn by CALVIN's datarenderer (it saves ``processes``)
    shares = np.array_split(np.arange(len(ids)), rendering.processes or 1)
    return {int(ids[s[0], 0]): FIRST_EGL_FRAME for s in shares if len(s)}
