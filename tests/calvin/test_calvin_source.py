"""Reading CALVIN's format: episodes, instructions, broken frames, bad splits and checkouts."""

import numpy as np
import pytest
from calvin_data import CHECKOUT

from occbench.calvin.errors import CalvinError
from occbench.calvin.scene import load_setup
from occbench.calvin.source import CalvinSplit, frame_file
from occbench.errors import OccbenchError
from occbench.replay.errors import EpisodeError


def write_frame(root, index, **over):
    data = {
        "actions": np.zeros(7),
        "rel_actions": np.zeros(7),
        "robot_obs": np.arange(15, dtype=float),
        "scene_obs": np.zeros(24),
        "rgb_static": np.zeros((20, 20, 3), np.uint8),
        "rgb_gripper": np.zeros((8, 8, 3), np.uint8),
        "depth_static": np.zeros((20, 20), np.float32),
    }
    data.update(over)
    np.savez(frame_file(root, index), **{k: v for k, v in data.items() if v is not None})


def make_split(root, episodes=((10, 14), (20, 23)), windows=None, anns=None):
    root.mkdir(parents=True, exist_ok=True)
    for a, b in episodes:
        for f in range(a, b + 1):
            write_frame(root, f)
    np.save(root / "ep_start_end_ids.npy", np.array(episodes))
    if windows is not None:
        (root / "lang_annotations").mkdir()
        lang = {"language": {"ann": anns}, "info": {"indx": windows}}
        np.save(root / "lang_annotations" / "auto_lang_ann.npy", lang, allow_pickle=True)
    return root


def test_each_frame_gets_the_covering_instruction_that_began_last(tmp_path):
    split = CalvinSplit(
        make_split(
            tmp_path / "s",
            windows=[(10, 12), (11, 13), (21, 30), (8, 10)],
            anns=["a", "b", "c", "early"],
        )
    )
    ep = split.episode(0)
    assert (ep.start, ep.end, len(ep)) == (10, 14, 5)
    assert ep.tasks == ("a", "b", "b", "b", "")  # 10: "a" began at 10, "early" at 8
    assert ep.annotations == (0, 1, 1, 1, -1)
    assert split.episode(1).tasks == ("", "c", "c", "c")
    assert split.static_size == (20, 20) and split.gripper_size == (8, 8)
    frames = list(split.frames(ep))
    assert [f.index for f in frames] == [10, 11, 12, 13, 14]
    assert np.array_equal(frames[2].robot_obs, np.arange(15.0))


def test_a_broken_frame_names_itself(tmp_path):
    root = make_split(tmp_path / "s")
    split = CalvinSplit(root)
    write_frame(root, 12, robot_obs=np.full(15, np.nan))
    write_frame(root, 13, scene_obs=None)
    write_frame(root, 21, rgb_static=np.zeros((30, 30, 3), np.uint8))
    write_frame(root, 22, actions=np.zeros(6))
    cases = {
        12: "frame 12: robot_obs is not finite",
        13: "frame 13 has no scene_obs",
        21: "frame 21: rgb_static is (30, 30, 3), the split's is (20, 20, 3)",
        22: "frame 22: actions has shape (6,), not (7,)",
    }
    for frame, reason in cases.items():
        with pytest.raises(EpisodeError, match=reason.replace("(", r"\(").replace(")", r"\)")):
            split.read_frame(0, frame)
    frame_file(root, 11).unlink()
    with pytest.raises(EpisodeError, match=r"frame 11 is missing \(episode_0000011.npz\)"):
        list(split.frames(split.episode(0)))


def test_a_split_that_cannot_be_read_is_refused(tmp_path):
    with pytest.raises(CalvinError, match="is not a CALVIN split"):
        CalvinSplit(tmp_path)
    root = make_split(tmp_path / "s")
    np.save(root / "ep_start_end_ids.npy", np.array([1.5, 2.5]))
    with pytest.raises(CalvinError, match=r"not \(N, 2\) frame indices"):
        CalvinSplit(root)
    root = make_split(tmp_path / "t", windows=[(10, 11)], anns=["a", "b"])
    with pytest.raises(CalvinError, match="2 instructions for 1 windows"):
        CalvinSplit(root)
    root = make_split(tmp_path / "u")
    for f in (10, 20):
        frame_file(root, f).write_bytes(b"")
    with pytest.raises(CalvinError, match="no episode's first frame can be read"):
        CalvinSplit(root)
    assert issubclass(CalvinError, OccbenchError) and issubclass(CalvinError, ValueError)


def test_the_checkout_is_read_from_its_yaml(tmp_path):
    if not (CHECKOUT / "conf").is_dir():
        pytest.skip(f"no calvin_env checkout at {CHECKOUT} (set OCCBENCH_CALVIN_ENV)")
    checkout = CHECKOUT
    d, a = load_setup(checkout, "D"), load_setup(checkout, "A")
    assert d.robot_name == "panda_longer_finger"
    assert d.robot["filename"] == "franka_panda/panda_longer_finger.urdf"
    assert d.robot["tcp_link_id"] == 15 and d.robot["gripper_joint_ids"] == [9, 11]
    assert d.robot["base_position"] == [-0.34, -0.46, 0.24]  # ${scene.robot_base_position}
    assert d.movable_objects == ["block_red", "block_blue", "block_pink"]
    assert a.movable_objects == ["block_pink", "block_blue", "block_red"]
    labels = d.scene_obs_labels()
    assert len(labels) == 24 and labels[:6] == [
        "base__slide",
        "base__drawer",
        "base__button",
        "base__switch",
        "lightbulb",
        "led",
    ]
    assert d.static_camera.fov == 10 and d.static_camera.width == 200
    with pytest.raises(CalvinError, match="--scene must be one of A, B, C, D"):
        load_setup(checkout, "E")
    with pytest.raises(CalvinError, match="is not a calvin_env checkout"):
        load_setup(tmp_path, "D")
