"""The files a CALVIN scene needs from the user's ``calvin_env`` checkout, checked up front.

A scene is the robot, its blocks, its table and the floor: their URDFs and the meshes
those name (``../meshes/x.obj``, ``package://meshes/x.obj``). A checkout that lacks one
would fail every episode the same way, so the replay refuses it before the first one,
naming the file. Materials are not checked: CALVIN's own meshes name ``.mtl`` files its
repository does not ship, and PyBullet draws them without.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from occbench.calvin.errors import CalvinError

FLOOR = "plane/plane.urdf"


def scene_urdfs(setup: Any) -> dict[str, Path]:
    """What loads each body of the scene: ``{what: URDF path}`` (robot, blocks, table, floor)."""
    objects = setup.scene_cfg["objects"]
    out = {"robot": setup.data_path / str(setup.robot["filename"])}
    for group in ("movable_objects", "fixed_objects"):
        for name, cfg in objects.get(group, {}).items():
            out[name] = setup.data_path / str(cfg["file"])
    out["floor"] = setup.data_path / FLOOR
    return out


def _mesh_path(urdf: Path, filename: str, data: Path) -> list[Path]:
    """Where PyBullet looks for a URDF's mesh (next to the URDF, then on the search path)."""
    name = filename.removeprefix("package://")
    return [urdf.parent / name, data / name]


def missing_files(setup: Any) -> list[str]:
    """The files scene ``setup`` needs that its checkout lacks, each with what needs it."""
    missing: list[str] = []
    for what, urdf in scene_urdfs(setup).items():
        if not urdf.is_file():
            missing.append(f"{urdf} ({what})")
            continue
        try:
            root = ET.parse(urdf).getroot()
        except ET.ParseError as exc:
            missing.append(f"{urdf} ({what}: not valid XML, {exc})")
            continue
        for mesh in root.iter("mesh"):
            filename = mesh.get("filename")
            if not filename:
                continue
            if not any(p.is_file() for p in _mesh_path(urdf, filename, setup.data_path)):
                want = os.path.normpath(urdf.parent / filename.removeprefix("package://"))
                missing.append(f"{want} ({what})")
    return list(dict.fromkeys(missing))


def check_checkout(setup: Any) -> None:
    """Refuse (one line) a checkout that lacks a file scene ``setup`` needs."""
    missing = missing_files(setup)
    if missing:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise CalvinError(
            f"scene {setup.scene} needs {missing[0]}{more}, missing from the checkout "
            f"{setup.checkout}: restore it (git checkout) or point --calvin-env at a whole one"
        )
