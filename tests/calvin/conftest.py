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


@pytest.fixture(scope="session")
def rendered_split(tmp_path_factory, calvin_git):
    """``rendered_split("tiny")``: a split made as CALVIN's own datasets are: two 12-step
    episodes recorded by CALVIN's ``DataRecorder`` from ``PlayTableSimEnv`` (scene D),
    then rendered by CALVIN's ``datarenderer.py``, unchanged, with that renderer (``egl``
    or ``tiny``): its frames, ``ep_start_end_ids.npy``, ``ep_lens.npy`` and ``.hydra/``."""
    from occbench.calvin.reference import run_child

    made: dict[str, Path] = {}

    def make(renderer: str) -> Path:
        if renderer not in made:
            root = tmp_path_factory.mktemp(f"rendered_{renderer}")
            rec, out = root / "recording", root / "training"
            run_child(
                calvin_git, "record", str(calvin_git), str(rec), "--scene", "D",
                "--episodes", "2", "--length", "12", "--seed", "5", "--renderer", renderer,
            )  # fmt: skip
            run_child(calvin_git, "render-recording", str(calvin_git), str(rec), str(out))
            made[renderer] = out
        return made[renderer]

    return make
