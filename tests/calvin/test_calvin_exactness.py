"""CALVIN frames restored without physics reproduce CALVIN's own images and observations."""

import json

import numpy as np
import pytest
from calvin_data import EPISODES, LENGTH

pytest.importorskip("pybullet", reason="pybullet is not installed (make setup-calvin)")

from occbench.calvin.cameras import calvin_ring  # noqa: E402
from occbench.calvin.reference import run_child  # noqa: E402
from occbench.calvin.render import FrameRenderer, psnr  # noqa: E402
from occbench.calvin.scene import ARM_JOINTS, CalvinScene, load_setup  # noqa: E402
from occbench.calvin.source import CalvinSplit  # noqa: E402


@pytest.fixture(scope="module")
def scenes(checkout):
    made = {}
    yield lambda scene: made.setdefault(scene, CalvinScene(load_setup(checkout, scene), "tiny"))
    for s in made.values():
        s.close()


@pytest.mark.parametrize("scene", ["A", "B", "C", "D"])
def test_every_recorded_static_frame_reproduces(scene, scenes, split_of):
    """Bit for bit nearly always; where CALVIN's own restore cannot be exact either (its
    Robot.reset puts each finger at half the recorded opening, a step may leave them a
    hair apart), far above 35 dB (59 dB at worst seen)."""
    split = CalvinSplit(split_of(scene))
    sc = scenes(scene)
    renderer = FrameRenderer(sc, ())
    static = sc.setup.static_camera
    checks = []
    for row in range(len(split)):
        for frame in split.frames(split.episode(row)):
            checks.append(renderer.frame(frame, static)[1])
    assert len(checks) == EPISODES * LENGTH
    assert min(c.static_psnr for c in checks) > 45
    assert sum(c.static_exact for c in checks) >= 0.9 * len(checks)
    assert max(c.state_error for c in checks) < 1e-5
    # CALVIN's recorded TCP lags its joints by one substep: reported, not checked
    assert 0 < max(c.tcp_error for c in checks) < 1e-2


def test_restored_observations_read_back_as_recorded(scenes, split_d):
    split = CalvinSplit(split_d)
    sc = scenes("D")
    frame = split.read_frame(1, split.episode(1).start + 5)
    sc.restore(frame.robot_obs, frame.scene_obs)
    robot, scene = sc.observe(frame.robot_obs[-1])
    np.testing.assert_allclose(robot[ARM_JOINTS], frame.robot_obs[ARM_JOINTS], atol=1e-5, rtol=0)
    np.testing.assert_allclose(robot[6], frame.robot_obs[6], atol=1e-5)
    np.testing.assert_allclose(scene, frame.scene_obs, atol=1e-5, rtol=0)
    # a state that differs reads back differently (observe reads PyBullet, not the input)
    moved = frame.scene_obs.copy()
    moved[1] += 0.05  # the drawer
    moved[4] = 1.0 - moved[4]  # the lightbulb
    sc.restore(frame.robot_obs, moved)
    _, again = sc.observe()
    assert again[1] == pytest.approx(moved[1]) and again[4] == moved[4]


def test_a_tampered_frame_is_caught(scenes, split_d):
    split = CalvinSplit(split_d)
    sc = scenes("D")
    renderer = FrameRenderer(sc, ())
    frame = split.read_frame(0, split.episode(0).start + 3)
    moved_block = frame.scene_obs.copy()
    moved_block[6] += 0.02  # the first block, 2 cm along x
    tampered = type(frame)(**{**frame.__dict__, "scene_obs": moved_block})
    sc.restore(tampered.robot_obs, tampered.scene_obs)
    img = renderer.render(sc.setup.static_camera)
    assert not np.array_equal(img, frame.rgb_static)
    assert psnr(img, frame.rgb_static) < 60


def test_calvins_own_restore_renders_what_ours_does(calvin_git, split_d, scenes, tmp_path):
    """PlayTableSimEnv restores the same frames (scene.reset, robot.reset): its static view,
    the ring seen through its own StaticCamera and its observations equal ours."""
    split = CalvinSplit(split_d)
    sc = scenes("D")
    ring = calvin_ring(sc.setup.static_camera, sc.setup.robot_base, "calvin", 96)
    frames = [split.episode(0).start, split.episode(2).start + 4]
    cams = [
        {**c.describe(), "look_from": list(c.look_from), "look_at": list(c.look_at)} for c in ring
    ]
    out = tmp_path / "ref.npz"
    run_child(
        calvin_git,
        "render",
        str(calvin_git),
        str(split_d),
        str(out),
        "--scene",
        "D",
        "--frames",
        ",".join(map(str, frames)),
        "--cameras",
        json.dumps(cams),
    )
    ref = np.load(out)
    renderer = FrameRenderer(sc, ring)
    for k, f in enumerate(frames):
        frame = split.read_frame(0, f)
        images, _ = renderer.frame(frame)
        assert np.array_equal(renderer.render(sc.setup.static_camera), ref["static"][k])
        for cam in ring:
            assert np.array_equal(images[cam.name], ref[cam.name][k]), cam.name
        robot, scene = sc.observe(frame.robot_obs[-1])
        np.testing.assert_allclose(scene, ref["scene_obs"][k], atol=1e-9, rtol=0)
        np.testing.assert_allclose(robot[6:14], ref["robot_obs"][k][6:14], atol=1e-9, rtol=0)


@pytest.mark.slow
def test_egl_renders_reproduce_calvins_egl_frames_above_35_db(split_of, checkout, tmp_path):
    """A split rendered by CALVIN's env with EGL, replayed with EGL in worker processes (once
    loaded, EGL renders everything in its process, so not in this one) under --verify."""
    from occbench.calvin import CalvinReplayConfig, replay_calvin
    from occbench.calvin.scene import egl_plugin
    from occbench.dataset import sidecar

    if egl_plugin() is None:
        pytest.skip("this pybullet has no EGL plugin")
    split = split_of("D", "egl")
    summary = replay_calvin(
        CalvinReplayConfig(
            split, tmp_path / "egl", checkout, "D", cameras=("overhead",), renderer="egl",
            workers=2, verify=True,
        ),
        progress=False,
    )  # fmt: skip
    assert not summary.failed, summary.failed
    records = sidecar.read_episodes(tmp_path / "egl")
    assert all(r["renderer"] == "egl" for r in records)
    assert min(float(r["checks"]["static_psnr_min"]) for r in records) > 35
