"""LIBERO-dialect folders: a user's checkout laid out as LIBERO's data, read where it is.

LIBERO-Occ (and any fork that keeps LIBERO's layout) ships ``bddl_files/<suite>/*.bddl``
and ``init_files/<suite>/<stem>.pruned_init``. occbench never copies such files: a
task is named by its path (a file in that layout is a task of a :class:`LiberoSuite`
rooted at the checkout, with its own init states), or by id once ``OCCBENCH_LIBERO_OCC``
names the checkout (``libero_goal_occluded/put_the_bowl_on_the_plate``). Which files are in
that layout is :meth:`LiberoSuite.suite_for_file`'s to say.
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


def layout_files(root: str | Path, only: str = "") -> list[Path]:
    """The task files under a checkout in LIBERO's layout (``bddl_files/<suite>/*.bddl``,
    at any depth), sorted, those whose path matches the regular expression ``only``."""
    import re

    every = sorted(Path(root).rglob("bddl_files/*/*.bddl"))
    return [f for f in every if re.search(only, str(f))]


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
