"""The wheel holds every data file of the repository's packages, declared as setuptools wants.

A data folder that is not a declared package makes setuptools warn at every build (the
``make demo`` install log) and, in a wheel, leaves its files out. Read from
``pyproject.toml``; nothing is built.
"""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOOL = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _package_of(folder: Path) -> str:
    """The import name a repository folder installs as (through ``package-dir``)."""
    rel = folder.relative_to(ROOT)
    for name, where in sorted(TOOL["package-dir"].items(), key=lambda kv: -len(kv[1])):
        if rel == Path(where) or Path(where) in rel.parents:
            rest = rel.relative_to(where).parts
            return ".".join([name, *rest])
    raise AssertionError(f"{rel} is under no package-dir entry")


def data_files() -> list[Path]:
    """Every file under the packages' folders that is not Python (caches and eggs aside)."""
    found = []
    for where in set(TOOL["package-dir"].values()):
        for path in (ROOT / where).rglob("*"):
            if path.is_file() and path.suffix not in (".py", ".pyc") and not any(
                part == "__pycache__" or part.endswith(".egg-info") for part in path.parts
            ):
                found.append(path)
    return sorted(found)


def test_every_data_folder_is_a_declared_package_with_its_files():
    files = data_files()
    assert any(p.suffix == ".bddl" for p in files) and any(p.suffix == ".npz" for p in files)
    left_out = []
    for path in files:
        package = _package_of(path.parent)
        patterns = TOOL["package-data"].get(package, [])
        if package not in TOOL["packages"] or not any(
            fnmatch.fnmatch(path.name, p) for p in patterns
        ):
            left_out.append(f"{path.relative_to(ROOT)} ({package})")
    assert left_out == []


def test_the_twins_ship_with_the_wheel():
    """``tasks/twins`` (certify --visible) was once left out of the wheel."""
    assert "occbench.tasks.twins.init_states.libero" in TOOL["packages"]
    assert TOOL["package-data"]["occbench.tasks.twins"] == ["*.bddl", "*.json"]
