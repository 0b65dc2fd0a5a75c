"""Where the CALVIN tests find the checkout, how much data they make, and when they skip."""

import importlib.util
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CHECKOUT = Path(
    os.environ.get("OCCBENCH_CALVIN_ENV", REPO.parent / "shared" / "third_party" / "calvin_env")
)
EPISODES, LENGTH = 3, 8
REF_MODULES = ("hydra", "omegaconf", "gym", "quaternion", "git", "hydra_plugins.hydra_colorlog")


def need_reference() -> None:
    """Skip unless CALVIN's own env can run here (pybullet, calvin-ref, the checkout)."""
    if importlib.util.find_spec("pybullet") is None:
        pytest.skip("pybullet is not installed (make setup-calvin)")
    missing = [m for m in REF_MODULES if importlib.util.find_spec(m.split(".")[0]) is None]
    if missing:
        pytest.skip(f"calvin_env's requirements are not installed ({missing}): make setup-calvin")
    if not (CHECKOUT / "calvin_env" / "envs" / "play_table_env.py").is_file():
        pytest.skip(f"no calvin_env checkout at {CHECKOUT} (set OCCBENCH_CALVIN_ENV)")
