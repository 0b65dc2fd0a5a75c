"""occbench replay --format calvin: a CALVIN-made split into a LeRobot dataset with the ring."""

import hashlib
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from calvin_data import EPISODES, LENGTH

pytest.importorskip("pybullet", reason="pybullet is not installed (make setup-calvin)")

from occbench.calvin import CalvinError, CalvinReplayConfig, replay_calvin  # noqa: E402
from occbench.calvin import run as calvin_run  # noqa: E402
from occbench.calvin.cameras import RING_CONVENTION  # noqa: E402
from occbench.calvin.source import CalvinSplit, frame_file  # noqa: E402
from occbench.dataset import sidecar  # noqa: E402
from occbench.dataset.format import episode_columns, image_key, open_lerobot  # noqa: E402
from occbench.replay.fragment import RECORD_FILE, fragment_dir  # noqa: E402

RING = ["ring_030", "ring_216", "ring_288", "overhead"]


def config(split, out, checkout, **kw):
    return CalvinReplayConfig(Path(split), Path(out), checkout, "D", renderer="tiny", **kw)


def tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def replayed(split_d, checkout, tmp_path_factory):
    before = tree_digest(split_d)
    out = tmp_path_factory.mktemp("replayed") / "ring"
    summary = replay_calvin(config(split_d, out, checkout, verify=True), progress=False)
    assert tree_digest(split_d) == before  # the split is only read
    return summary, out


def test_the_dataset_holds_recorded_and_ring_views_states_actions_and_tasks(replayed, split_d):
    summary, out = replayed
    assert [r["status"] for r in summary.results] == ["ok"] * EPISODES
    ds = open_lerobot(out)
    images = [k for k in ds.meta.features if k.startswith("observation.images.")]
    assert images == [image_key(c) for c in ["static", "gripper", *RING]]
    assert ds.meta.total_episodes == EPISODES and ds.num_frames == EPISODES * LENGTH
    assert ds.meta.fps == 30
    split = CalvinSplit(split_d)
    keys = [
        "observation.state",
        "observation.environment_state",
        "action",
        "action.relative",
        "calvin.robot_obs",
        "calvin.scene_obs",
        "calvin.frame_index",
        "calvin.annotation_index",
    ]
    for row in range(EPISODES):
        ep = split.episode(row)
        cols = episode_columns(ds, row, keys)
        frames = list(split.frames(ep))
        robot = np.stack([f.robot_obs for f in frames])
        assert np.array_equal(cols["calvin.robot_obs"], robot)  # float64, exactly
        assert np.array_equal(cols["calvin.scene_obs"], np.stack([f.scene_obs for f in frames]))
        assert np.array_equal(cols["observation.state"], robot.astype(np.float32))
        assert np.array_equal(cols["action"], np.stack([f.actions for f in frames]).astype("f4"))
        rel = np.stack([f.rel_actions for f in frames]).astype("f4")
        assert np.array_equal(cols["action.relative"], rel)
        assert cols["calvin.frame_index"].ravel().tolist() == list(range(ep.start, ep.end + 1))
    # tasks: the covering annotation that began last; the episode's last frame has none
    first = ds.meta.episodes[0]["dataset_from_index"]
    tasks = [ds[first + t]["task"] for t in range(LENGTH)]
    assert tasks[:2] == ["episode 0: push the block"] * 2
    assert tasks[2:7] == ["episode 0: open the drawer"] * 5
    assert tasks[7] == ""
    ann = episode_columns(ds, 0, ["calvin.annotation_index"])["calvin.annotation_index"].ravel()
    assert ann.tolist() == [0, 0, 1, 1, 1, 1, 1, -1]


def test_every_camera_has_intrinsics_and_extrinsics_and_the_checks_are_recorded(replayed):
    _, out = replayed
    info = json.loads((out / sidecar.SIDECAR / "replay.json").read_text())
    assert list(info["cameras"]) == ["static", "gripper", *RING]
    static = info["cameras"]["static"]
    assert static["fov"] == 10 and static["width"] == 200
    assert np.allclose(np.array(static["intrinsics"])[0, 0], 100 / np.tan(np.radians(5)))
    e = np.array(info["cameras"]["ring_030"]["extrinsics"])
    assert np.allclose(e[:3, :3] @ e[:3, :3].T, np.eye(3))  # a rotation
    # the camera centre maps to the origin of its own frame
    centre = np.append(info["cameras"]["ring_030"]["look_from"], 1.0)
    assert np.allclose((e @ centre)[:3], 0.0, atol=1e-9)
    assert info["cameras"]["gripper"]["extrinsics"] is None
    assert info["settings"]["renderer"] == "tiny" and info["format"] == "calvin"
    assert info["ring"]["convention"] == RING_CONVENTION
    assert "clockwise seen from above" in RING_CONVENTION and "robot's side" in RING_CONVENTION
    assert info["ring"]["static_camera_azimuth"] == pytest.approx(270.27, abs=0.01)
    records = sidecar.read_episodes(out)
    assert [r["episode_index"] for r in records] == list(range(EPISODES))
    exact = sum(r["checks"]["static_exact_frames"] for r in records)
    assert exact >= 0.9 * EPISODES * LENGTH  # the rest far above 35 dB (--verify passed)
    for r in records:
        assert r["checks"]["verified"] and r["checks"]["static_checked"]
        assert float(r["checks"]["static_psnr_min"]) > 45
        assert r["checks"]["state_error"] < 1e-5
        assert all(len(v) == LENGTH for v in r["frame_sha256"].values())
    assert (out / sidecar.SIDECAR / "preview.png").is_file()


def test_decoded_ring_video_is_the_render(replayed, split_d, checkout):
    from occbench.calvin.render import FrameRenderer, psnr
    from occbench.calvin.scene import CalvinScene, load_setup

    _, out = replayed
    ds = open_lerobot(out)
    split = CalvinSplit(split_d)
    setup = load_setup(checkout, "D")
    ring = calvin_run.plan_cameras(config(split_d, out, checkout), (200, 200), setup)
    scene = CalvinScene(setup, "tiny")
    try:
        renderer = FrameRenderer(scene, ring)
        start = split.episode(2).start
        rendered = [renderer.frame(split.read_frame(2, start + t))[0] for t in (3, 0, 7)]
    finally:
        scene.close()
    item = ds[2 * LENGTH + 3]
    for cam in RING:
        decoded = (item[image_key(cam)].numpy().transpose(1, 2, 0) * 255).round().astype(np.uint8)
        own, *others = (psnr(decoded, r[cam]) for r in rendered)
        assert own > 25 and own > max(others) + 2, (cam, own, others)  # h264 is lossy


def test_broken_frames_fail_their_episode_alone(split_d, checkout, tmp_path):
    src = tmp_path / "broken"
    shutil.copytree(split_d, src)
    split = CalvinSplit(src)
    frame_file(src, split.episode(1).start + 4).unlink()
    frame_file(src, split.episode(2).start + 2).write_bytes(b"not a zip")
    summary = replay_calvin(config(src, tmp_path / "out", checkout), progress=False)
    assert [r["status"] for r in summary.results] == ["ok", "failed", "failed"]
    start1, start2 = split.episode(1).start, split.episode(2).start
    assert (
        summary.results[1]["reason"]
        == f"frame {start1 + 4} is missing (episode_{start1 + 4:07d}.npz)"
    )
    assert summary.results[2]["reason"].startswith(f"frame {start2 + 2} cannot be read")
    ds = open_lerobot(tmp_path / "out")
    assert ds.meta.total_episodes == 1 and ds.num_frames == LENGTH
    assert sidecar.read_episodes(tmp_path / "out")[0]["source_episode_index"] == 0
    assert not calvin_run.parts_dir(tmp_path / "out").exists()


@pytest.mark.slow  # about 14 s: a CALVIN split replayed, then verified
def test_verify_fails_a_frame_off_its_record(split_d, checkout, tmp_path):
    src = tmp_path / "tampered"
    shutil.copytree(split_d, src)
    split = CalvinSplit(src)
    f = split.episode(0).start + 5
    with np.load(frame_file(src, f)) as z:
        data = dict(z)
    data["rgb_static"] = data["rgb_static"][::-1].copy()  # not what that state looks like
    np.savez(frame_file(src, f), **data)
    g = split.episode(1).start + 1
    with np.load(frame_file(src, g)) as z:
        data = dict(z)
    data["scene_obs"][4] = 0.5  # a light neither on nor off
    np.savez(frame_file(src, g), **data)
    strict = replay_calvin(config(src, tmp_path / "strict", checkout, verify=True), progress=False)
    assert [r["status"] for r in strict.results] == ["failed", "failed", "ok"]
    assert strict.results[0]["reason"].startswith(f"frame {f}: the re-rendered static image is")
    assert "not 0 or 1" in strict.results[1]["reason"]
    loose = replay_calvin(config(src, tmp_path / "loose", checkout), progress=False)
    assert [r["status"] for r in loose.results] == ["ok", "failed", "ok"]


def test_refusals_name_what_and_where(split_d, checkout, tmp_path):
    with pytest.raises(CalvinError, match="is not a CALVIN split"):
        replay_calvin(config(tmp_path / "nothing", tmp_path / "o", checkout))
    with pytest.raises(CalvinError, match="is not a calvin_env checkout"):
        replay_calvin(config(split_d, tmp_path / "o", tmp_path))
    with pytest.raises(CalvinError, match=r"unknown cameras \['ring_999'\]"):
        replay_calvin(config(split_d, tmp_path / "o", checkout, cameras=("ring_999",)))
    with pytest.raises(CalvinError, match="already exists"):
        replay_calvin(config(split_d, split_d.parent, checkout))
    with pytest.raises(CalvinError, match="inside the CALVIN split"):
        replay_calvin(config(split_d, split_d / "out", checkout))
    with pytest.raises(CalvinError, match="--scene must be one of"):
        replay_calvin(CalvinReplayConfig(split_d, tmp_path / "o", checkout, "E"))
    bad = tmp_path / "bad_ids"
    shutil.copytree(split_d, bad)
    np.save(bad / "ep_start_end_ids.npy", np.array([[5, 2]]))
    with pytest.raises(CalvinError, match="episode 0 runs from 5 to 2"):
        replay_calvin(config(bad, tmp_path / "o", checkout))
    assert not (tmp_path / "o").exists() and not calvin_run.parts_dir(tmp_path / "o").exists()


def test_an_interrupted_replay_resumes(split_d, checkout, tmp_path, monkeypatch):
    out = tmp_path / "out"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(calvin_run, "_finish", interrupted)
    with pytest.raises(KeyboardInterrupt):
        replay_calvin(config(split_d, out, checkout), progress=False)
    monkeypatch.undo()
    parts = calvin_run.parts_dir(out)
    (fragment_dir(parts, 1) / RECORD_FILE).unlink()  # episode 1 was being written
    with pytest.raises(CalvinError, match="pass --resume"):
        replay_calvin(config(split_d, out, checkout), progress=False)
    with pytest.raises(CalvinError, match="other settings"):
        replay_calvin(config(split_d, out, checkout, size=64, resume=True), progress=False)
    summary = replay_calvin(config(split_d, out, checkout, resume=True), progress=False)
    assert [r.get("resumed", False) for r in summary.results] == [True, False, True]
    assert open_lerobot(out).meta.total_episodes == EPISODES and not parts.exists()


@pytest.mark.slow
def test_one_and_two_workers_write_the_same_dataset(replayed, split_d, checkout, tmp_path):
    _, one = replayed
    summary = replay_calvin(
        config(split_d, tmp_path / "two", checkout, verify=True, workers=2), progress=False
    )
    assert not summary.failed
    a, b = sidecar.read_episodes(one), sidecar.read_episodes(tmp_path / "two")
    assert a == b  # every ring frame's sha256 included
    keys = ["calvin.robot_obs", "action", "calvin.frame_index"]
    da, db = open_lerobot(one), open_lerobot(tmp_path / "two")
    for ep in range(EPISODES):
        ca, cb = episode_columns(da, ep, keys), episode_columns(db, ep, keys)
        assert all(np.array_equal(ca[k], cb[k]) for k in keys)


@pytest.mark.slow
def test_a_mixed_split_is_replayed_scene_by_scene(split_of, checkout, tmp_path):
    mixed = split_of("A,D")
    auto = CalvinReplayConfig(
        mixed, tmp_path / "auto", checkout, renderer="tiny", verify=True, cameras=("overhead",)
    )
    summary = replay_calvin(auto, progress=False)
    assert not summary.failed
    records = sidecar.read_episodes(tmp_path / "auto")
    assert [r["scene"] for r in records] == ["A"] * EPISODES + ["D"] * EPISODES
    assert all(float(r["checks"]["static_psnr_min"]) > 45 for r in records)
    names = open_lerobot(tmp_path / "auto").meta.features["observation.environment_state"]
    # A lists its blocks pink, blue, red and D red, blue, pink: named by position
    assert names["names"][6:8] == ["block_0_x", "block_0_y"]
    # one scene for a split that says it holds two: refused before any episode
    with pytest.raises(CalvinError, match=r"--scene D disagrees with the split: .* says A, D"):
        replay_calvin(config(mixed, tmp_path / "forced", checkout), progress=False)
    bare = tmp_path / "no_scene_info"
    shutil.copytree(mixed, bare)
    (bare / "scene_info.npy").unlink()
    with pytest.raises(CalvinError, match="says nothing of its scene .*: pass --scene"):
        replay_calvin(CalvinReplayConfig(bare, tmp_path / "o", checkout), progress=False)


def test_cli_replays_and_refuses(split_d, checkout, tmp_path, capsys):
    from occbench.cli import main

    base = ["replay", str(split_d), "--format", "calvin", "--scene", "D"]
    assert main([*base, "--out", str(tmp_path / "o")]) == 2
    assert "needs --calvin-env" in capsys.readouterr().err
    code = main(
        [
            *base,
            "--calvin-env",
            str(checkout),
            "--cameras",
            "ring_030",
            "--size",
            "64",
            "--renderer",
            "tiny",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert out.startswith("renderer: tiny, TinyRenderer (CPU)\n")
    assert f"replayed {EPISODES} of {EPISODES} episodes ({EPISODES * LENGTH} frames)" in out
    feats = open_lerobot(tmp_path / "o").meta.features
    assert feats[image_key("ring_030")]["shape"] == (64, 64, 3)
    assert image_key("overhead") not in feats


@pytest.mark.slow
def test_ray_backend_writes_the_local_dataset(replayed, split_d, checkout, tmp_path):
    pytest.importorskip("ray")
    _, local = replayed
    summary = replay_calvin(
        config(split_d, tmp_path / "ray", checkout, verify=True, backend="ray", workers=2),
        progress=False,
    )
    assert not summary.failed
    assert sidecar.read_episodes(local) == sidecar.read_episodes(tmp_path / "ray")


def test_a_replay_that_writes_nothing_leaves_nothing(split_d, checkout, tmp_path):
    """Every episode failing is not an interruption: no hidden parts folder is left, and
    the next replay into that --out is not refused as one to resume."""
    src = tmp_path / "all_broken"
    shutil.copytree(split_d, src)
    split = CalvinSplit(src)
    for row in range(len(split)):
        frame_file(src, split.episode(row).start + 2).unlink()
    out = tmp_path / "out"
    summary = replay_calvin(config(src, out, checkout), progress=False)
    assert summary.out is None and [r["status"] for r in summary.results] == ["failed"] * 3
    assert not out.exists() and not calvin_run.parts_dir(out).exists()
    with pytest.raises(CalvinError, match="no interrupted replay into"):
        replay_calvin(config(split_d, out, checkout, resume=True), progress=False)
    again = replay_calvin(config(split_d, out, checkout, cameras=("overhead",)), progress=False)
    assert again.out == out and not again.failed


def test_an_interrupted_replay_is_named_with_what_it_holds(
    split_d, checkout, tmp_path, monkeypatch
):
    out = tmp_path / "out"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(calvin_run, "_finish", interrupted)
    with pytest.raises(KeyboardInterrupt):
        replay_calvin(config(split_d, out, checkout, cameras=("overhead",)), progress=False)
    monkeypatch.undo()
    (fragment_dir(calvin_run.parts_dir(out), 1) / RECORD_FILE).unlink()
    with pytest.raises(CalvinError, match=r"interrupted replay .* holds 2 whole episodes"):
        replay_calvin(config(split_d, out, checkout, cameras=("overhead",)), progress=False)


def test_the_scene_comes_from_the_split(split_d, checkout, tmp_path, capsys):
    """From ``scene_info.npy``, else from the ``.hydra/`` config CALVIN's datarenderer saves;
    a --scene that disagrees is refused with one line (exit 2), before anything is written."""
    from occbench.cli import main

    hydra_only = tmp_path / "hydra_only"
    shutil.copytree(split_d, hydra_only)
    (hydra_only / "scene_info.npy").unlink()
    auto = CalvinReplayConfig(
        hydra_only, tmp_path / "auto", checkout, renderer="tiny", cameras=("overhead",)
    )
    assert not replay_calvin(auto, progress=False).failed
    assert {r["scene"] for r in sidecar.read_episodes(tmp_path / "auto")} == {"D"}
    capsys.readouterr()  # what that replay wrote is not the refusals' output
    for split, says in ((hydra_only, ".hydra/merged_config.yaml"), (split_d, "scene_info.npy")):
        out = tmp_path / "b"
        args = ["replay", str(split), "--format", "calvin", "--calvin-env", str(checkout)]
        assert main([*args, "--scene", "B", "--renderer", "tiny", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert err.startswith(f"--scene B disagrees with the split: {split / says} says D")
        assert not out.exists() and not calvin_run.parts_dir(out).exists()
    (hydra_only / ".hydra" / "merged_config.yaml").unlink()
    with pytest.raises(CalvinError, match="says nothing of its scene.*pass --scene"):
        replay_calvin(replace(auto, out=tmp_path / "o"), progress=False)


def test_a_checkout_missing_a_scene_file_is_refused_before_any_episode(split_d, checkout, tmp_path):
    partial = tmp_path / "calvin_env"
    (partial / "data").mkdir(parents=True)
    (partial / "conf").symlink_to(checkout / "conf")
    for d in (checkout / "data").iterdir():
        if d.name != "calvin_table_D":
            (partial / "data" / d.name).symlink_to(d)
    shutil.copytree(checkout / "data" / "calvin_table_D", partial / "data" / "calvin_table_D")
    mesh = partial / "data" / "calvin_table_D" / "meshes" / "drawer_link.obj"
    mesh.unlink()
    out = tmp_path / "out"
    with pytest.raises(CalvinError) as refused:
        replay_calvin(config(split_d, out, partial), progress=False)
    assert str(refused.value).startswith(f"scene D needs {mesh} (table), missing from the checkout")
    assert not out.exists() and not calvin_run.parts_dir(out).exists()


def test_the_renderer_is_recorded_and_a_fallback_is_said_once(
    split_d, checkout, tmp_path, monkeypatch
):
    from occbench.calvin import scene

    monkeypatch.setattr(scene, "egl_plugin", lambda: None)  # a PyBullet without EGL
    said: list[str] = []
    cfg = replace(config(split_d, tmp_path / "auto", checkout), renderer="auto")
    summary = replay_calvin(replace(cfg, cameras=("overhead",)), progress=False, say=said.append)
    assert not summary.failed and len(said) == 1
    assert said[0].startswith("renderer: tiny, TinyRenderer (CPU); EGL was asked for")
    assert "built without its EGL plugin" in said[0] and "about 20 dB" in said[0]
    info = json.loads((tmp_path / "auto" / sidecar.SIDECAR / "replay.json").read_text())
    assert info["renderer"] == {
        "name": "tiny",
        "requested": "auto",
        "fallback": "this PyBullet was built without its EGL plugin (eglRenderer)",
        "description": "TinyRenderer (CPU)",
    }
    assert info["settings"]["renderer"] == "tiny"
    assert {r["renderer"] for r in sidecar.read_episodes(tmp_path / "auto")} == {"tiny"}
    asked: list[str] = []
    tiny = config(split_d, tmp_path / "tiny", checkout, cameras=("overhead",))
    replay_calvin(tiny, progress=False, say=asked.append)
    assert asked == ["renderer: tiny, TinyRenderer (CPU)"]
