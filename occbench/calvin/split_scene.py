"""Which CALVIN scene a split was recorded in, from what the split says of itself.

A split names its scene in two places: ``scene_info.npy`` (each scene's frame range,
in the splits CALVIN publishes, mixed ones included) and the ``.hydra/`` config
CALVIN's ``datarenderer.py`` saves beside the frames (``merged_config.yaml``: the
recording's config merged with the rendering one; ``config.yaml`` where only that is
there). The config's ``scene`` node is matched to the checkout's scenes by the files
of its fixed objects (each scene has its own table), not by a name. ``scene_info.npy``
wins where both are there: it is per episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occbench.calvin.errors import CalvinError
from occbench.calvin.source import SCENE_FILE

HYDRA_CONFIGS = (Path(".hydra") / "merged_config.yaml", Path(".hydra") / "config.yaml")


@dataclass(frozen=True)
class SplitScenes:
    """The scenes a split says it holds, and the file that says so.

    Attributes:
        scenes: ``A`` .. ``D``, sorted (empty: the split does not say).
        per_episode: whether each episode's scene is known (``scene_info.npy``); else the
            whole split is ``scenes[0]``.
        where: the file that says it (None when nothing does).
    """

    scenes: tuple[str, ...]
    per_episode: bool
    where: Path | None


def _fixed_files(scene_cfg: Any) -> tuple[str, ...] | None:
    objects = scene_cfg.get("objects") if isinstance(scene_cfg, dict) else None
    fixed = objects.get("fixed_objects") if isinstance(objects, dict) else None
    if not isinstance(fixed, dict):
        return None
    files = [str(c.get("file")) for c in fixed.values() if isinstance(c, dict)]
    return tuple(sorted(files)) or None


def config_scene(root: Path, checkout: Path, scenes: tuple[str, ...]) -> tuple[str, Path] | None:
    """The scene the split's ``.hydra`` config was recorded in, and that config's path
    (None when the split has none)."""
    import yaml

    from occbench.calvin.scene import load_setup

    path = next((root / c for c in HYDRA_CONFIGS if (root / c).is_file()), None)
    if path is None:
        return None
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalvinError(f"{path} is not valid YAML ({str(exc).splitlines()[0]})") from None
    files = _fixed_files(data.get("scene") if isinstance(data, dict) else None)
    if files is None:
        raise CalvinError(f"{path} has no scene.objects.fixed_objects: which scene is it?")
    for name in scenes:
        try:
            setup = load_setup(checkout, name)
        except CalvinError:
            continue
        if _fixed_files(setup.scene_cfg) == files:
            return name, path
    raise CalvinError(
        f"{path}: its scene ({', '.join(files)}) is none of {checkout}'s scenes {', '.join(scenes)}"
    )


def split_scenes(split: Any, checkout: Path, scenes: tuple[str, ...]) -> SplitScenes:
    """What ``split`` (a ``CalvinSplit``) says of its scenes."""
    if split.scenes:
        return SplitScenes(tuple(sorted(split.scenes)), True, split.root / SCENE_FILE)
    found = config_scene(split.root, checkout, scenes)
    if found is None:
        return SplitScenes((), False, None)
    return SplitScenes((found[0],), False, found[1])


def choose_scenes(said: SplitScenes, requested: str, root: Path) -> list[str]:
    """The scenes to build: the split's (``auto``), or ``requested`` where the split agrees
    or says nothing; a disagreement is refused."""
    if requested == "auto":
        if not said.scenes:
            raise CalvinError(
                f"{root} says nothing of its scene (no scene_info.npy, no .hydra/ config): "
                "pass --scene A, B, C or D"
            )
        return list(said.scenes)
    if said.scenes and set(said.scenes) != {requested}:
        raise CalvinError(
            f"--scene {requested} disagrees with the split: {said.where} says "
            f"{', '.join(said.scenes)} (leave --scene out to use the split's)"
        )
    return [requested]
