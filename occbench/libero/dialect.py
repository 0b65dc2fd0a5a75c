"""LIBERO-dialect folders: a user's checkout laid out as LIBERO's data, read where it is.

LIBERO-Occ (and any fork that keeps LIBERO's layout) ships ``bddl_files/<suite>/*.bddl``
and ``init_files/<suite>/<stem>.pruned_init``. occbench never copies such files: a
task is named by its path (a file in that layout is a task of a :class:`LiberoSuite`
rooted at the checkout, with its own init states), or by id once ``OCCBENCH_LIBERO_OCC``
names the checkout (``libero_goal_occluded/put_the_bowl_on_the_plate``).
"""

from __future__ import annotations

import os
from pathlib import Path

from occbench.libero.data import LiberoDataError
from occbench.libero.suite import LiberoSuite

OCC_ENV_VAR = "OCCBENCH_LIBERO_OCC"
"""Environment variable naming a LIBERO-Occ checkout (or its ``benchmark_assets/``)."""
OCC_SUITES = (
    "libero_spatial_occluded",
    "libero_object_occluded",
    "libero_goal_occluded",
    "libero_10_occluded",
)
"""LIBERO-Occ's four suites (folder names under ``benchmark_assets/bddl_files/``)."""
OCC_DATA = "benchmark_assets"
"""The checkout's folder that holds ``bddl_files/`` and ``init_files/``."""


def layout_root(path: Path) -> Path | None:
    """The folder holding ``bddl_files/`` and ``init_files/`` of which ``path`` is a task
    file (``<root>/bddl_files/<suite>/<stem>.bddl`` with an ``init_files/<suite>/``), or None."""
    path = Path(path).resolve()
    if path.suffix != ".bddl" or len(path.parents) < 3 or path.parents[1].name != "bddl_files":
        return None
    root = path.parents[2]
    return root if (root / "init_files" / path.parent.name).is_dir() else None


def suite_for_file(path: str | Path) -> tuple[LiberoSuite, str] | None:
    """The dialect suite and task id of a file in LIBERO's layout (None: not such a file)."""
    root = layout_root(Path(path))
    if root is None:
        return None
    suite = LiberoSuite(Path(path).resolve().parent.name, root=root)
    return suite, f"{suite.name}/{Path(path).stem}"


def occ_root() -> Path:
    """The LIBERO-Occ data folder named by ``OCCBENCH_LIBERO_OCC`` (the checkout or its
    ``benchmark_assets/``)."""
    given = os.environ.get(OCC_ENV_VAR)
    if not given:
        raise LiberoDataError(
            f"LIBERO-Occ's files are not named: set {OCC_ENV_VAR} to a LIBERO-Occ checkout "
            "(or give a task as the path of its .bddl file)"
        )
    path = Path(given).expanduser()
    for root in (path / OCC_DATA, path):
        if (root / "bddl_files").is_dir() and (root / "init_files").is_dir():
            return root.resolve()
    raise LiberoDataError(
        f"{OCC_ENV_VAR}={given} holds no bddl_files/ and init_files/ "
        f"(nor {OCC_DATA}/bddl_files/ and {OCC_DATA}/init_files/)"
    )


def occ_suite(name: str) -> LiberoSuite:
    """One of LIBERO-Occ's suites, read from ``$OCCBENCH_LIBERO_OCC``."""
    return LiberoSuite(name, root=occ_root())


def libero_spatial_occluded() -> LiberoSuite:
    """LIBERO-Occ's LIBERO-Spatial: the bowls behind occluders."""
    return occ_suite("libero_spatial_occluded")


def libero_object_occluded() -> LiberoSuite:
    """LIBERO-Occ's LIBERO-Object: the groceries behind a cabinet or fridge."""
    return occ_suite("libero_object_occluded")


def libero_goal_occluded() -> LiberoSuite:
    """LIBERO-Occ's LIBERO-Goal."""
    return occ_suite("libero_goal_occluded")


def libero_10_occluded() -> LiberoSuite:
    """LIBERO-Occ's LIBERO-10."""
    return occ_suite("libero_10_occluded")
