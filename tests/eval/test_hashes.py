"""Frame hashes against independent values (issue 18).

A dataset's per-frame sha256 must be ``hashlib.sha256(frame.tobytes())`` of a frame
rendered here, independently of occbench's renderer: the model compiled again from the
XML stored with the dataset, a fresh ``mujoco.Renderer``, the stored state set with
MuJoCo's own ``mj_setState``. And a change of one pixel in the bottom row of one frame
must be reported by ``occbench replay --verify`` (a hash over part of the image would
miss it).
"""

import hashlib
import json

import mujoco
import numpy as np
import pytest

from occbench.cli import main
from occbench.collect import scripted_demos
from occbench.dataset.format import episode_states, open_lerobot
from occbench.dataset.sidecar import image_sha256, read_episodes, read_model_xml
from occbench.scene.render import CameraRenderer

TASK = "scene2_bowl"
SIZE = 64
STEPS = 4
CAMERAS = {"agentview": "agentview", "wrist": "robot0_eye_in_hand"}  # mujoco's names


def independent_frames(xml: str, states: np.ndarray) -> dict[str, list[np.ndarray]]:
    """Each camera's frame at each state, without occbench: MuJoCo's renderer on a fresh model."""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[0] = option.geomgroup[1] = 1  # the scene, the robot's simple look
    option.sitegroup[:] = 0
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    out: dict[str, list[np.ndarray]] = {c: [] for c in CAMERAS}
    with mujoco.Renderer(model, SIZE, SIZE) as renderer:
        for state in states:
            mujoco.mj_setState(model, data, state, spec)
            mujoco.mj_forward(model, data)
            for cam, name in CAMERAS.items():
                renderer.update_scene(data, camera=name, scene_option=option)
                out[cam].append(renderer.render().copy())
    return out


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("hash") / "ds"
    scripted_demos(root, TASK, 1, max_steps=STEPS, image_size=SIZE)
    return root


def test_image_sha256_is_sha256_of_the_bytes():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)
    assert image_sha256(img) == hashlib.sha256(img.tobytes()).hexdigest()
    bottom = img.copy()
    bottom[-1, -1, 2] ^= 1  # the very last byte
    assert image_sha256(bottom) != image_sha256(img)
    # a view that is not contiguous (a crop, a flip) hashes as its pixels, not its buffer
    flipped = img[::-1]
    assert image_sha256(flipped) == hashlib.sha256(flipped.copy().tobytes()).hexdigest()
    # other integer types hash as their uint8 pixels (one byte per channel), not their buffer
    assert image_sha256(img.astype(np.int64)) == image_sha256(img)


def test_frame_hashes_match_an_independent_render(dataset):
    (record,) = read_episodes(dataset)
    states = episode_states(open_lerobot(dataset), 0)
    assert len(states) == record["length"] == STEPS
    frames = independent_frames(read_model_xml(dataset, record["model_hash"]), states)
    for cam in CAMERAS:
        assert len(record["frame_sha256"][cam]) == STEPS
        for t, frame in enumerate(frames[cam]):
            assert frame.shape == (SIZE, SIZE, 3) and frame.std() > 5  # a real picture
            want = hashlib.sha256(frame.tobytes()).hexdigest()
            assert record["frame_sha256"][cam][t] == want, (cam, t)
    # consecutive frames differ (the robot moves), so a hash of a stale frame would be caught
    assert len(set(record["frame_sha256"]["wrist"])) == STEPS


def test_a_one_pixel_change_in_the_bottom_row_is_reported_by_verify(tmp_path, monkeypatch, capsys):
    """The recorded wrist frame 2 differs from what renders by one pixel of the last row."""
    calls = {"wrist": 0}
    hit = {}
    render = CameraRenderer.render

    def one_pixel_off(self, data, cameras, height, width=None):
        out = render(self, data, cameras, height, width)
        for cam in list(out):
            if cam == CAMERAS["wrist"] and height == SIZE:
                calls["wrist"] += 1
                if calls["wrist"] == 3:  # the warm-up renders nothing: frame 1 or 2
                    img = out[cam].copy()
                    img[-1, SIZE // 2, 1] ^= 1
                    out[cam] = img
                    hit["digest"] = image_sha256(img)
        return out

    root = tmp_path / "ds"
    with monkeypatch.context() as m:
        m.setattr(CameraRenderer, "render", one_pixel_off)
        scripted_demos(root, TASK, 1, max_steps=STEPS, image_size=SIZE)
    (record,) = read_episodes(root)
    assert hit and hit["digest"] in record["frame_sha256"]["wrist"]
    frame = record["frame_sha256"]["wrist"].index(hit["digest"])
    # occbench replay --verify re-renders the true frame and must name that frame, that camera
    out = tmp_path / "replayed"
    code = main(["replay", str(root), "--out", str(out), "--verify"])
    text = capsys.readouterr()
    assert code == 1, text
    assert f"frame {frame}: the wrist image differs" in text.out + text.err
    # the same dataset unchanged verifies
    clean = tmp_path / "clean"
    scripted_demos(clean, TASK, 1, max_steps=STEPS, image_size=SIZE)
    assert main(["replay", str(clean), "--out", str(tmp_path / "r2"), "--verify"]) == 0
    json.dumps(record)  # the record is plain JSON
