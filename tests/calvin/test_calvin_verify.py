"""--verify on splits CALVIN itself recorded and rendered (its DataRecorder, then its
datarenderer.py), with EGL and with TinyRenderer.

What occbench controls is exact: its static view of each stored state is CALVIN's own
restore's, bit for bit. Against the recorded frames no restore is exact (CALVIN's
renderer steps physics once before it renders): the PSNR of every frame is recorded,
held to a floor CALVIN's own restore passes, and the frames no restore reproduces (the
first frame an EGL renderer process drew) are named.
"""

import json

import numpy as np
import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed (make setup-calvin)")

from occbench.calvin import CalvinError, CalvinReplayConfig, replay_calvin  # noqa: E402
from occbench.calvin.recorded import FIRST_EGL_FRAME, recorded_rendering  # noqa: E402
from occbench.calvin.reference import run_child  # noqa: E402
from occbench.calvin.render import MIN_PSNR, psnr  # noqa: E402
from occbench.calvin.source import CalvinSplit  # noqa: E402
from occbench.dataset import sidecar  # noqa: E402
from occbench.dataset.format import image_key, open_lerobot  # noqa: E402


def calvins_own_restore(calvin_git, split, frames, renderer, out):
    """CALVIN's env restores each stored state (scene.reset, robot.reset) and renders it."""
    run_child(
        calvin_git, "render", str(calvin_git), str(split), str(out), "--scene", "D",
        "--renderer", renderer, "--frames", ",".join(map(str, frames)),
    )  # fmt: skip
    return np.load(out)["static"]


@pytest.mark.slow  # about 60 s per renderer: CALVIN records, renders, restores; we replay
@pytest.mark.parametrize("renderer", ["tiny", "egl"])
def test_verify_holds_on_a_split_calvin_recorded_and_rendered(
    renderer, rendered_split, calvin_git, checkout, tmp_path
):
    from occbench.calvin.scene import egl_plugin

    if renderer == "egl" and egl_plugin() is None:
        pytest.skip("this pybullet has no EGL plugin")
    split_dir = rendered_split(renderer)
    assert recorded_rendering(split_dir).renderer == renderer  # from its .hydra config
    split = CalvinSplit(split_dir)
    assert not split.scenes and len(split) == 2  # no scene_info.npy: the scene from .hydra/
    # worker processes: once loaded, EGL renders everything in its process
    cfg = CalvinReplayConfig(
        split_dir, tmp_path / "out", checkout, cameras=("overhead",), renderer=renderer,
        workers=2, verify=True,
    )  # fmt: skip
    summary = replay_calvin(cfg, progress=False)
    assert not summary.failed, summary.failed
    records = sidecar.read_episodes(tmp_path / "out")
    assert [r["scene"] for r in records] == ["D", "D"]
    frames = [f for r in range(len(split)) for f in range(*split.ids[r] + (0, 1))]
    ours = [h for r in records for h in r["checks"]["static_sha256"]]
    held = [v for r in records for v in r["checks"]["static_psnr"]]
    assert len(ours) == len(frames) == 22
    recorded = np.stack([split.read_frame(0, f).rgb_static for f in frames])
    theirs = calvins_own_restore(calvin_git, split_dir, frames, renderer, tmp_path / "ref.npz")
    # 1. the exactness occbench controls: our static view is CALVIN's own restore's
    assert ours == [sidecar.image_sha256(img) for img in theirs]
    # 2. against the recorded frames: CALVIN's own restore passes the floor on every frame
    # but the named ones, and our PSNR is its PSNR
    their_psnr = [psnr(a, b) for a, b in zip(theirs, recorded, strict=True)]
    assert np.allclose([float(v) for v in held], their_psnr)
    named = {f["frame"]: f for r in records for f in r["checks"]["unreproducible"]}
    if renderer == "egl":
        assert list(named) == [frames[0]] and named[frames[0]]["why"] == FIRST_EGL_FRAME
        assert their_psnr[0] < MIN_PSNR  # without shadows: no restore reproduces it
        assert summary.results[0]["unreproducible"][0]["frame"] == frames[0]
    else:
        assert named == {}
    assert min(p for f, p in zip(frames, their_psnr, strict=True) if f not in named) >= MIN_PSNR
    assert np.median(their_psnr) > 40
    info = json.loads((tmp_path / "out" / sidecar.SIDECAR / "replay.json").read_text())
    assert info["recorded_rendering"]["renderer"] == renderer
    ds = open_lerobot(tmp_path / "out")
    assert image_key("static") in ds.meta.features and ds.num_frames == 22


@pytest.mark.slow
def test_verify_across_renderers_is_refused(rendered_split, checkout, tmp_path):
    split_dir = rendered_split("tiny")
    cfg = CalvinReplayConfig(split_dir, tmp_path / "out", checkout, renderer="egl", verify=True)
    with pytest.raises(CalvinError, match=r"rendered with tiny, this replay renders with egl"):
        replay_calvin(cfg, progress=False)
    assert not (tmp_path / "out").exists()
