"""CALVIN test data, made once per session by CALVIN's own env from the user's checkout.

The checkout is ``OCCBENCH_CALVIN_ENV`` or ``../shared/third_party/calvin_env`` beside
the repository. It is copied into the session's temporary folder as a git repository
(calvin_env reads its own commit), and ``PlayTableSimEnv`` records small splits there.
"""

from pathlib import Path

import pytest
from calvin_data import CHECKOUT, EPISODES, LENGTH, need_reference


@pytest.fixture(scope="session")
def checkout() -> Path:
    """The user's checkout (read-only)."""
    need_reference()
    return CHECKOUT


@pytest.fixture(scope="session")
def calvin_git(tmp_path_factory, checkout) -> Path:
    """The checkout as a git repository (a committed copy when it is not one)."""
    from occbench.calvin.reference import git_copy

    return git_copy(checkout, tmp_path_factory.mktemp("calvin_git"))


def _split(tmp_path_factory, calvin_git: Path, scene: str, seed: int) -> Path:
    from occbench.calvin.reference import run_child

    out = tmp_path_factory.mktemp(f"split_{scene}") / "training"
    run_child(
        calvin_git,
        "make-split",
        str(calvin_git),
        str(out),
        "--scene",
        scene,
        "--episodes",
        str(EPISODES),
        "--length",
        str(LENGTH),
        "--seed",
        str(seed),
    )
    return out


@pytest.fixture(scope="session")
def split_d(tmp_path_factory, calvin_git) -> Path:
    """Three 8-frame episodes of scene D recorded by PlayTableSimEnv (TinyRenderer)."""
    return _split(tmp_path_factory, calvin_git, "D", 0)


@pytest.fixture(scope="session")
def split_a(tmp_path_factory, calvin_git) -> Path:
    """The same in scene A (its blocks come in another order: pink, blue, red)."""
    return _split(tmp_path_factory, calvin_git, "A", 1)
