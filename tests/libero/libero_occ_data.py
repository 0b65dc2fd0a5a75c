"""Where the LIBERO-Occ tests find a checkout, and when they skip.

The checkout is ``OCCBENCH_LIBERO_OCC`` or ``../shared/third_party/Libero-Occ`` beside
the repository (a snapshot with its licence, standing in for a user's checkout); it is
read where it is, never copied.
"""

import os
from pathlib import Path

import pytest

from occbench.libero import assets

REPO = Path(__file__).resolve().parents[2]
CHECKOUT = Path(
    os.environ.get("OCCBENCH_LIBERO_OCC", REPO.parent / "shared" / "third_party" / "Libero-Occ")
)
DATA = CHECKOUT / "benchmark_assets" if (CHECKOUT / "benchmark_assets").is_dir() else CHECKOUT


def occ_file(suite: str, stem: str) -> Path:
    """A LIBERO-Occ task file (the test skips when the checkout or LIBERO's assets are absent)."""
    path = DATA / "bddl_files" / suite / f"{stem}.bddl"
    if not path.is_file():
        pytest.skip(f"no LIBERO-Occ checkout at {CHECKOUT} (set OCCBENCH_LIBERO_OCC)")
    if not assets.available():
        pytest.skip("LIBERO's assets are not installed (the libero extra)")
    return path
