"""A checkout imports its own plug-in folders: ``policies/``, ``collectors/`` and ``tasks/``.

pyproject.toml's ``package-dir`` installs these top-level folders of the repository as
``occbench.policies``, ``occbench.collectors`` and ``occbench.tasks``. A wheel copies them
under ``occbench/``; an editable install instead maps the three names to the folders of
the checkout it was made from, whichever ``occbench`` is imported. So a second checkout (a
worktree, the scratch copy of ``make mutate``) run with ``PYTHONPATH=<checkout>`` would
import its own ``occbench`` but the installed checkout's policies, collectors and tasks.

``install`` (called first thing by ``occbench/__init__.py``) puts in front of the import
system's finders one that finds the three names in the folders beside the ``occbench``
package being imported, when they are there and the package does not hold them itself
(a wheel's layout, where nothing changes): the code imported is then always one tree's.
"""

from __future__ import annotations

import importlib.util
import sys
from importlib.machinery import ModuleSpec
from pathlib import Path
from typing import Any

FOLDERS = {
    "occbench.collectors": "collectors",
    "occbench.policies": "policies",
    "occbench.tasks": "tasks",
}
"""pyproject.toml's ``package-dir`` less occbench itself: import name -> top-level folder."""


class CheckoutFinder:
    """Finds ``occbench.collectors``, ``.policies`` and ``.tasks`` in one checkout's folders.

    Their modules are then found by the ordinary path finder, under each folder.
    """

    def __init__(self, folders: dict[str, Path]) -> None:
        self.folders = folders

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> ModuleSpec | None:
        """The package ``name`` from its folder, or None for any other name."""
        folder = self.folders.get(name)
        if folder is None:
            return None
        return importlib.util.spec_from_file_location(
            name, folder / "__init__.py", submodule_search_locations=[str(folder)]
        )


def plugin_folders(package_dir: Path) -> dict[str, Path]:
    """The folders of ``FOLDERS`` beside ``package_dir`` (the imported ``occbench/``).

    Only those that are packages and that ``package_dir`` does not hold itself: in a
    wheel's layout (``site-packages/occbench/policies``) there are none, whatever else
    ``site-packages`` holds.
    """
    root = package_dir.parent
    return {
        name: root / folder
        for name, folder in FOLDERS.items()
        if (root / folder / "__init__.py").is_file()
        and not (package_dir / name.rpartition(".")[2]).exists()
    }


def install(package_dir: Path) -> None:
    """Make ``occbench.collectors``, ``.policies`` and ``.tasks`` import from this checkout."""
    folders = plugin_folders(package_dir)
    if not folders:
        return
    if any(getattr(f, "folders", None) == folders for f in sys.meta_path):
        return
    sys.meta_path.insert(0, CheckoutFinder(folders))
