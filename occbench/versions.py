"""The versions occbench was validated with, the versions installed, and a manifest of both.

The pins live once, in pyproject.toml; this module reads them back from the
installed metadata so every result can record what produced it.
"""

from __future__ import annotations

import re
import subprocess
from importlib import metadata
from pathlib import Path

from occbench import _gl

TRACKED = (
    "robosuite",
    "mujoco",
    "numpy",
    "torch",
    "lerobot",
    "gymnasium",
    "opencv-python-headless",
)


def pinned() -> dict[str, str]:
    """``{package: specifier}`` of occbench's core dependencies, as declared."""
    out = {}
    for req in metadata.requires("occbench") or ():
        if "extra ==" in req:
            continue
        m = re.match(r"\s*([A-Za-z0-9_.-]+)(\[[^\]]*\])?\s*(.*)", req)
        if m:
            out[m.group(1).lower()] = m.group(3).split(";")[0].strip()
    return out


def installed(packages: tuple[str, ...] = TRACKED) -> dict[str, str | None]:
    """Installed version of each package (None when missing)."""
    found: dict[str, str | None] = {}
    for name in packages:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def git_commit() -> str | None:
    """The commit of the occbench source tree, when it is a git checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        res = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


def manifest() -> dict[str, object]:
    """What produced a result: occbench version and commit, GL backend, library versions."""
    from occbench import __version__

    return {
        "occbench": __version__,
        "git_commit": git_commit(),
        "gl_backend": _gl.backend(),
        "versions": installed(),
    }
