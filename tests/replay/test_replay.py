"""Ring replay: every task's demonstrations re-rendered from the ring, exactly, and refusals."""

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from occbench import catalog
from occbench.collect import scripted_demos
from occbench.dataset import sidecar
from occbench.dataset.format import episode_columns, image_key, open_lerobot
from occbench.replay import ReplayConfig, ReplayError, replay
from occbench.replay import run as replay_run
from occbench.replay.fragment import RECORD_FILE, fragment_dir, visibility_key
from occbench.replay.verify import verify_dataset

TASKS = sorted(catalog.task_files("occlusion-lite"))
LIBERO_RING = ["ring_060", "ring_120", "ring_240", "ring_300", "overhead"]
STEPS = 8


def make_dataset(
    root: Path, task: str, episodes: int, steps: int = STEPS, resume: bool = False
) -> Path:
    """Scripted episodes cut at ``steps`` frames (kept as timeouts: short and real)."""
    scripted_demos(root, task, episodes, max_steps=steps, resume=resume)
    return root


@pytest.fixture(scope="module")
def scene2(tmp_path_factory) -> Path:
    """Two short scene2_bowl episodes (read-only: tests copy it before breaking it)."""
    return make_dataset(tmp_path_factory.mktemp("src") / "scene2", "scene2_bowl", 2)


def tree_digest(root: Path) -> str:
    """A digest of every file's path and bytes under ``root``."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize("task", TASKS)
def test_every_task_replays_exactly_from_the_ring(task, tmp_path):
    src = make_dataset(tmp_path / "src", task, 1)
    before = tree_digest(src)
    summary = replay(ReplayConfig(src, tmp_path / "ring", verify=True), progress=False)
    assert [r["status"] for r in summary.results] == ["ok"]
    assert tree_digest(src) == before  # the input is only read
    ds = open_lerobot(tmp_path / "ring")
    keys = [image_key(c) for c in ["agentview", "wrist", *LIBERO_RING]]
    assert [k for k in ds.meta.features if k.startswith("observation.images.")] == keys
    assert ds.meta.total_episodes == 1 and ds.num_frames == STEPS
    item = ds[STEPS - 1]
    assert all(tuple(item[k].shape) == (3, 128, 128) for k in keys)
    # the non-image features are carried over exactly (float64 states included)
    old = episode_columns(open_lerobot(src), 0, ["sim_state", "action"])
    new = episode_columns(ds, 0, ["sim_state", "action"])
    assert all(np.array_equal(old[k], new[k]) for k in old)
    # the new dataset is itself exact: its ring frames reproduce from its states
    (report,) = verify_dataset(tmp_path / "ring")
    assert report.ok and report.frames == STEPS


def test_presets_and_angle_lists_name_and_size_the_cameras(scene2, tmp_path):
    calvin = replay(ReplayConfig(scene2, tmp_path / "calvin", ring="calvin"), progress=False)
    custom = replay(
        ReplayConfig(scene2, tmp_path / "custom", ring=(45.0, 135.0), size=64), progress=False
    )
    assert not calvin.failed and not custom.failed
    c = open_lerobot(tmp_path / "calvin").meta.features
    assert [k for k in c if k.startswith("observation.images.ring") or "overhead" in k] == [
        image_key(n) for n in ("ring_030", "ring_216", "ring_288", "overhead")
    ]
    f = open_lerobot(tmp_path / "custom").meta.features
    assert f[image_key("ring_045")]["shape"] == (64, 64, 3)
    assert f[image_key("ring_135")]["shape"] == (64, 64, 3)
    assert f[image_key("agentview")]["shape"] == (128, 128, 3)  # recorded cameras keep theirs
    info = json.loads((tmp_path / "custom" / sidecar.SIDECAR / "replay.json").read_text())
    ring_045 = info["cameras"]["ring_045"]
    assert np.allclose(np.array(ring_045["intrinsics"])[0, 2], 32.0)
    assert np.array(ring_045["extrinsics"]).shape == (4, 4)
    assert info["cameras"]["wrist"]["extrinsics"] is None  # it moves with the hand
    (a, b) = verify_dataset(tmp_path / "custom")
    assert a.ok and b.ok


def test_visibility_says_which_camera_sees_the_cue(scene2, tmp_path):
    replay(ReplayConfig(scene2, tmp_path / "vis", visibility=True), progress=False)
    ds = open_lerobot(tmp_path / "vis")
    cols = episode_columns(ds, 0, [visibility_key(c) for c in ("agentview", "ring_060")])
    # scene2: the cabinet hides the left plate from the agent view; ring_060 sees all of it
    assert cols[visibility_key("agentview")].max() < 0.05
    assert cols[visibility_key("ring_060")].min() > 0.9


def test_decoded_ring_video_matches_the_render_in_every_episode(scene2, tmp_path):
    replay(ReplayConfig(scene2, tmp_path / "ring"), progress=False)
    ds = open_lerobot(tmp_path / "ring")
    from occbench.replay.verify import env_for, extra_cameras

    extra, _ = extra_cameras(tmp_path / "ring")
    env = env_for(sidecar.read_spec(tmp_path / "ring"), extra)
    try:
        for ep in (0, 1):
            states = episode_columns(ds, ep, ["sim_state"])["sim_state"]
            start = int(ds.meta.episodes[ep]["dataset_from_index"])
            env.set_state(states[5])
            want = env.render_cameras(["ring_300"])["ring_300"].astype(float)
            got = ds[start + 5][image_key("ring_300")].permute(1, 2, 0).numpy() * 255.0
            psnr = 10 * np.log10(255.0**2 / np.mean((got - want) ** 2))
            assert psnr > 28.0, f"episode {ep}: PSNR {psnr:.1f} dB"
    finally:
        env.close()


@pytest.mark.slow  # about 25 s: the same replay twice, with one and two workers
def test_one_and_two_workers_give_the_same_dataset(scene2, tmp_path):
    one = replay(ReplayConfig(scene2, tmp_path / "one", workers=1), progress=False)
    two = replay(ReplayConfig(scene2, tmp_path / "two", workers=2), progress=False)
    assert not one.failed and not two.failed
    a, b = (sidecar.read_episodes(tmp_path / n) for n in ("one", "two"))
    for ra, rb in zip(a, b, strict=True):
        ra.pop("recorded_at"), rb.pop("recorded_at")
        assert ra == rb
    keys = ["sim_state", "action", "observation.state"]
    da, db = open_lerobot(tmp_path / "one"), open_lerobot(tmp_path / "two")
    for ep in (0, 1):
        ca, cb = episode_columns(da, ep, keys), episode_columns(db, ep, keys)
        assert all(np.array_equal(ca[k], cb[k]) for k in keys)


def test_broken_episodes_are_reported_and_the_rest_written(scene2, tmp_path):
    src = tmp_path / "broken"
    shutil.copytree(scene2, src)
    make_dataset(src, "scene2_bowl", 4, resume=True)  # now four episodes
    folder = src / sidecar.SIDECAR / "episodes"
    (folder / "episode_000001.json").unlink()  # a save that never finished
    rec = json.loads((folder / "episode_000002.json").read_text())
    rec["model_hash"] = "f" * 64
    (folder / "episode_000002.json").write_text(json.dumps(rec))
    rec = json.loads((folder / "episode_000003.json").read_text())
    rec["length"] += 3
    (folder / "episode_000003.json").write_text(json.dumps(rec))
    summary = replay(ReplayConfig(src, tmp_path / "out", verify=True), progress=False)
    reasons = {r["episode"]: r.get("reason", "") for r in summary.results}
    assert summary.results[0]["status"] == "ok"
    assert "no occbench record" in reasons[1]
    assert "recorded on model ffffffffffff" in reasons[2]
    assert f"{STEPS} states stored, its record says {STEPS + 3}" in reasons[3]
    ds = open_lerobot(tmp_path / "out")
    assert ds.meta.total_episodes == 1
    assert sidecar.read_episodes(tmp_path / "out")[0]["source_episode_index"] == 0


def test_verify_fails_an_episode_whose_frames_differ(scene2, tmp_path):
    src = tmp_path / "tampered"
    shutil.copytree(scene2, src)
    path = sidecar.episode_path(src, 1)
    rec = json.loads(path.read_text())
    rec["frame_sha256"]["wrist"][3] = "0" * 64
    path.write_text(json.dumps(rec))
    strict = replay(ReplayConfig(src, tmp_path / "strict", verify=True), progress=False)
    assert [r["status"] for r in strict.results] == ["ok", "failed"]
    assert strict.results[1]["reason"].startswith("frame 3: the wrist image differs")
    loose = replay(ReplayConfig(src, tmp_path / "loose"), progress=False)
    assert not loose.failed
    assert sidecar.read_episodes(tmp_path / "loose")[1]["replay"]["image_mismatches"] == 1


def test_verify_decodes_every_stored_video(scene2, tmp_path):
    """A cut mp4 (the frames of episode 1 half gone) fails that episode under --verify."""
    src = tmp_path / "cut_video"
    shutil.copytree(scene2, src)
    key = "observation.images.wrist"
    video = src / open_lerobot(src).meta.get_video_file_path(1, key)
    data = video.read_bytes()
    video.write_bytes(data[: int(len(data) * 0.7)])
    strict = replay(ReplayConfig(src, tmp_path / "strict", verify=True), progress=False)
    statuses = [r["status"] for r in strict.results]
    assert statuses[0] == "ok" and statuses[1] == "failed", strict.results
    reason = strict.results[1]["reason"]
    assert "observation.images.wrist video" in reason
    loose = replay(ReplayConfig(src, tmp_path / "loose"), progress=False)
    assert not loose.failed  # without --verify the states are what is replayed


def test_a_dataset_that_cannot_be_read_is_refused(scene2, tmp_path):
    with pytest.raises(ReplayError, match="is not a LeRobot dataset"):
        replay(ReplayConfig(tmp_path / "nothing", tmp_path / "out"))
    src = tmp_path / "noinfo"
    shutil.copytree(scene2, src)
    (src / sidecar.SIDECAR / "dataset.json").unlink()
    with pytest.raises(ReplayError, match="not written by occbench collect"):
        replay(ReplayConfig(src, tmp_path / "out"))
    with pytest.raises(ReplayError, match="unknown cameras \\['ring_999'\\]"):
        replay(ReplayConfig(scene2, tmp_path / "out", cameras=("ring_999",)))
    with pytest.raises(ReplayError, match="already exists"):
        replay(ReplayConfig(scene2, scene2.parent))


def test_an_interrupted_replay_resumes(scene2, tmp_path, monkeypatch):
    out = tmp_path / "out"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(replay_run, "_finish", interrupted)
    with pytest.raises(KeyboardInterrupt):
        replay(ReplayConfig(scene2, out), progress=False)
    monkeypatch.undo()
    parts = replay_run.parts_dir(out)
    (fragment_dir(parts, 1) / RECORD_FILE).unlink()  # episode 1 was being written
    with pytest.raises(ReplayError, match="pass --resume"):
        replay(ReplayConfig(scene2, out), progress=False)
    with pytest.raises(ReplayError, match="other settings"):
        replay(ReplayConfig(scene2, out, ring="calvin", resume=True), progress=False)
    summary = replay(ReplayConfig(scene2, out, resume=True), progress=False)
    assert [r.get("resumed", False) for r in summary.results] == [True, False]
    assert open_lerobot(out).meta.total_episodes == 2 and not parts.exists()
    assert all(r.ok for r in verify_dataset(out))


def test_cli_reports_and_exits(scene2, tmp_path, capsys):
    from occbench.cli import main

    assert main(["replay", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert "is not a LeRobot dataset" in capsys.readouterr().err
    code = main(["replay", str(scene2), "--out", str(tmp_path / "o"), "--ring", "90", "--verify"])
    assert code == 0
    out = capsys.readouterr().out
    assert "replayed 2 of 2 episodes (16 frames)" in out
    assert image_key("ring_090") in open_lerobot(tmp_path / "o").meta.features


@pytest.mark.slow
def test_ray_backend_gives_the_local_output(scene2, tmp_path):
    pytest.importorskip("ray")
    local = replay(ReplayConfig(scene2, tmp_path / "local"), progress=False)
    ray_ = replay(ReplayConfig(scene2, tmp_path / "ray", backend="ray", workers=2), progress=False)
    assert not local.failed and not ray_.failed
    a, b = (sidecar.read_episodes(tmp_path / n) for n in ("local", "ray"))
    assert [r["frame_sha256"] for r in a] == [r["frame_sha256"] for r in b]


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_every_whole_expert_episode_replays_exactly(task, tmp_path):
    """Whole scripted episodes (the stove's burner lights up in scene8) replay bit for bit."""
    src = make_dataset(tmp_path / "src", task, 1, steps=None)
    summary = replay(ReplayConfig(src, tmp_path / "ring", verify=True), progress=False)
    assert [r["status"] for r in summary.results] == ["ok"]
    assert sidecar.read_episodes(tmp_path / "ring")[0]["success"] is True
