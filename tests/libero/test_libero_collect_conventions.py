"""``collect --conventions libero`` and ``replay --conventions libero``: LeRobot's LIBERO layout.

A tiny scripted dataset collected in LIBERO's conventions has exactly LeRobot's LIBERO
keys and shapes (plus occbench's ``sim_state``, outside ``observation.*``), and its
images are the occbench render of each stored state, rotated as LeRobot presents it
(mp4 moves a few grey levels; the un-rotated render is far off). It replays, verified
bit for bit against the hashes of the upright renders; a replay can also turn an
occbench dataset into this layout.
"""

import numpy as np
import pytest

from occbench.collect import scripted_demos
from occbench.collect.session import CollectConfig
from occbench.dataset import sidecar
from occbench.dataset.conventions import LIBERO, ConventionsError
from occbench.dataset.format import episode_states, episode_video, open_lerobot
from occbench.replay.run import ReplayConfig, replay
from occbench.replay.verify import env_for

TASK = "scene2_bowl"
SIZE = 64
LEROBOT_INDEX = {"timestamp", "frame_index", "episode_index", "index", "task_index"}


@pytest.fixture(scope="module")
def libero_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("conv") / "bowl_libero"
    scripted_demos(root, TASK, 1, max_steps=5, image_size=SIZE, conventions="libero")
    return root


def _shapes(root):
    features = open_lerobot(root).meta.features
    return {k: tuple(f["shape"]) for k, f in features.items() if k not in LEROBOT_INDEX}


def test_collected_keys_and_shapes_are_lerobots_libero_layout(libero_set):
    assert _shapes(libero_set) == {
        "observation.images.image": (SIZE, SIZE, 3),
        "observation.images.image2": (SIZE, SIZE, 3),
        "observation.state": (8,),
        "action": (7,),
        "sim_state": (_shapes(libero_set)["sim_state"][0],),
    }
    spec = sidecar.read_spec(libero_set)
    assert spec.conventions == "libero" and spec.cameras == ("agentview", "wrist")


def test_collected_images_are_the_rotated_render_of_the_stored_state(libero_set):
    spec = sidecar.read_spec(libero_set)
    ds = open_lerobot(libero_set)
    states = episode_states(ds, 0)
    hashes = sidecar.read_episodes(libero_set)[0]["frame_sha256"]
    env = env_for(spec)
    try:
        for key, cam in (("image", "agentview"), ("image2", "wrist")):
            video = episode_video(ds, 0, f"observation.images.{key}").astype(np.int16)
            for t in (0, len(states) - 1):
                env.set_state(states[t])
                upright = env.render_cameras([cam], SIZE)[cam]
                assert sidecar.image_sha256(upright) == hashes[cam][t]  # the frame, exactly
                upright = upright.astype(np.int16)
                rotated = LIBERO.present(upright)
                assert np.abs(video[t] - rotated).mean() < 8, (key, t)  # mp4 at 64 pixels
                # where the two orientations disagree (a mostly-table wrist frame is nearly
                # symmetric under the turn), the video is the rotated one
                differ = np.abs(rotated - upright).max(axis=-1) > 40
                assert differ.sum() > 20, (key, t, differ.sum())
                near, far = (np.abs(video[t] - v).max(axis=-1)[differ].mean()
                             for v in (rotated, upright))  # fmt: skip
                assert near < far / 3, (key, t, near, far)
    finally:
        env.close()


def test_a_libero_layout_dataset_replays_verified_and_keeps_its_layout(libero_set, tmp_path):
    summary = replay(
        ReplayConfig(libero_set, tmp_path / "ring", cameras=("ring_060",), verify=True),
        progress=False,
    )
    assert not summary.failed
    shapes = _shapes(summary.out)
    assert {"observation.images.image", "observation.images.image2"} <= set(shapes)
    assert "observation.images.ring_060" in shapes  # a ring view keeps occbench's name
    assert not any(k.endswith(("agentview", "wrist")) for k in shapes)
    assert sidecar.read_spec(summary.out).conventions == "libero"
    before, after = open_lerobot(libero_set), open_lerobot(summary.out)
    key = "observation.images.image"
    assert np.abs(
        episode_video(before, 0, key).astype(int) - episode_video(after, 0, key).astype(int)
    ).mean() < 8


def test_replay_turns_an_occbench_dataset_into_the_libero_layout(tmp_path):
    occ = tmp_path / "occ"
    scripted_demos(occ, TASK, 1, max_steps=3, image_size=SIZE)
    assert "observation.images.agentview" in _shapes(occ)
    summary = replay(
        ReplayConfig(occ, tmp_path / "as_libero", cameras=(), conventions="libero", verify=True),
        progress=False,
    )
    assert not summary.failed
    assert {k for k in _shapes(summary.out) if k.startswith("observation.images")} == {
        "observation.images.image",
        "observation.images.image2",
    }
    src = episode_video(open_lerobot(occ), 0, "observation.images.agentview").astype(int)
    dst = episode_video(open_lerobot(summary.out), 0, "observation.images.image").astype(int)
    assert np.abs(dst - src[:, :, ::-1]).mean() < 8 < np.abs(dst - src).mean()


def test_unknown_conventions_are_one_line(tmp_path):
    with pytest.raises(ConventionsError, match="unknown conventions 'lerobot'") as e:
        CollectConfig(task=TASK, out=tmp_path / "x", conventions="lerobot")
    assert "\n" not in str(e.value)
    assert CollectConfig(task=TASK, out=tmp_path / "y", conventions="libero").image_size == 256
    assert CollectConfig(task=TASK, out=tmp_path / "z").image_size == 128


def test_conventions_with_a_calvin_replay_is_refused_in_one_line(tmp_path, capsys):
    from occbench.cli import main

    code = main(
        ["replay", str(tmp_path), "--out", str(tmp_path / "o"), "--format", "calvin",
         "--conventions", "libero"]
    )  # fmt: skip
    assert code == 2
    assert capsys.readouterr().err.strip() == (
        "--conventions is for occbench datasets, not --format calvin"
    )
    assert not (tmp_path / "o").exists()


def test_the_dataset_page_shows_a_libero_layout_dataset_upright(libero_set):
    from occbench.view.dataset import DatasetViewer

    v = DatasetViewer(libero_set, port=8632)
    try:
        t = len(v.states) - 1
        v.show_frame(t)
        upright = v.env.render_cameras(["agentview"], SIZE)["agentview"].astype(np.int16)
        shown = v.upright("observation.images.image", t).astype(np.int16)
        stored = v.videos["observation.images.image"][t].astype(np.int16)
        near, far = np.abs(shown - upright).mean(), np.abs(stored - upright).mean()
        assert near < 8 and near < far / 5, (near, far)
    finally:
        v.close()
