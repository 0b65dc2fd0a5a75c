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


@pytest.fixture(scope="session")
def split_of(tmp_path_factory, calvin_git):
    """``split_of("D")``: three 8-frame episodes recorded by PlayTableSimEnv in that scene
    (``"A,D"``: three in A, then three in D, with ``scene_info.npy``), rendered by
    TinyRenderer (or ``split_of("D", "egl")``: by PyBullet's EGL plugin)."""
    from occbench.calvin.reference import run_child

    made: dict[tuple[str, str], Path] = {}

    def make(scene: str, renderer: str = "tiny") -> Path:
        if (scene, renderer) not in made:
            name = f"split_{scene.replace(',', '')}_{renderer}"
            out = tmp_path_factory.mktemp(name) / "training"
            seed = str(sum(map(ord, scene)))
            run_child(
                calvin_git, "make-split", str(calvin_git), str(out), "--scene", scene,
                "--episodes", str(EPISODES), "--length", str(LENGTH), "--seed", seed,
                "--renderer", renderer,
            )  # fmt: skip
            made[scene, renderer] = out
        return made[scene, renderer]

    return make


@pytest.fixture(scope="session")
def split_d(split_of) -> Path:
    """Scene D's split."""
    return split_of("D")
