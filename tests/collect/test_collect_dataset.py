"""The dataset: read back through LeRobot, exact states, sidecar, resume and refusal, crashes."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from occbench.collect import CollectConfig, CollectError, collect
from occbench.collect.recorder import EpisodeStart, RecorderConfig, record_episode
from occbench.collect.session import spec_for
from occbench.collectors.base import DeviceInput
from occbench.collectors.fake_hid import FakeHID
from occbench.collectors.scripted import ScriptedDevice
from occbench.collectors.spacemouse import SpaceMouse
from occbench.dataset import journal, sidecar
from occbench.dataset.errors import DatasetRefused
from occbench.dataset.format import DemoDataset, episode_states, held_interrupts, open_lerobot
from occbench.env import OccEnv

TASK = "scene2_bowl"


@pytest.fixture(scope="module")
def env():
    e = OccEnv(TASK, cameras=(), sim_state=True)
    yield e
    e.close()


@pytest.fixture(scope="module")
def recorded(env, tmp_path_factory):
    """Two full scripted episodes."""
    root = tmp_path_factory.mktemp("ds") / "bowl"
    summary = collect(
        CollectConfig(task=TASK, out=root, device="scripted", episodes=2, view="none"), env=env
    )
    return root, summary


def short(task=TASK, **kw) -> CollectConfig:
    """A session of short scripted episodes (timed out after 8 steps, kept)."""
    options = dict(task=task, device="scripted", view="none", max_steps=8, keep_timeouts=True)
    return CollectConfig(**{**options, **kw})


def files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.relative_to(root).as_posix().startswith("meta/occbench/journal")
    }


class CrashAt:
    """The scripted expert, with ``error`` raised at read ``at`` of episode ``episode``."""

    paced = False

    def __init__(self, episode: int, at: int, error: BaseException):
        self.inner, self.episode, self.at, self.error = ScriptedDevice(), episode, at, error
        self.episodes = 0

    def open(self):
        pass

    def usage(self):
        return "crashing expert"

    def reset(self, ctx):
        self.episodes += 1
        self.reads = 0
        self.inner.reset(ctx)

    def read(self) -> DeviceInput:
        self.reads += 1
        if self.episodes == self.episode and self.reads == self.at:
            raise self.error
        return self.inner.read()

    def close(self):
        pass


# -- what is written ----------------------------------------------------------------


def test_dataset_opens_with_lerobot_with_the_expected_features(recorded, env):
    root, summary = recorded
    assert (summary.kept, summary.total_episodes, summary.interrupted) == (2, 2, False)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("anyone/bowl", root=root, video_backend="pyav")
    records = sidecar.read_episodes(root)
    lengths = [r["length"] for r in records]
    assert ds.num_episodes == 2 and len(ds) == sum(lengths)
    assert [int(e["length"]) for e in ds.meta.episodes] == lengths
    assert ds.meta.info.codebase_version == "v3.0" and ds.fps == 20
    feats = ds.features
    for cam in ("agentview", "wrist"):
        key = f"observation.images.{cam}"
        assert feats[key]["dtype"] == "video" and tuple(feats[key]["shape"]) == (128, 128, 3)
        assert feats[key]["info"]["video.codec"] == "h264"
    assert (feats["observation.state"]["dtype"], tuple(feats["observation.state"]["shape"])) == (
        "float32",
        (8,),
    )
    assert (feats["action"]["dtype"], tuple(feats["action"]["shape"])) == ("float32", (7,))
    size = len(env.get_state())
    assert (
        feats["sim_state"]["dtype"],
        tuple(feats["sim_state"]["shape"]),
    ) == ("float64", (size,))
    item = ds[lengths[0] + 3]
    assert int(item["episode_index"]) == 1 and int(item["frame_index"]) == 3
    assert tuple(item["observation.images.wrist"].shape) == (3, 128, 128)
    assert item["task"] == env.problem.language
    # the videos line up with the states: frame t decodes close to the state's rendering
    states = episode_states(ds, 1)
    env.set_state(states[3])
    rendered = env.render_cameras(("agentview",))["agentview"].astype(np.float32) / 255.0
    decoded = item["observation.images.agentview"].numpy().transpose(1, 2, 0)
    assert np.abs(decoded - rendered).mean() < 0.03
    assert list((root / "data").rglob("*.parquet")) and not (root / journal.JOURNAL).exists()


def test_sidecar_records_what_replay_needs(recorded, env):
    root, _ = recorded
    spec = sidecar.read_spec(root)
    assert spec == spec_for(env, TASK)
    assert sidecar.read_model_xml(root, env.model_hash) == env.scene.model_xml
    records = sidecar.read_episodes(root)
    assert [r["init_index"] for r in records] == [0, 1]
    for r in records:
        assert (r["task_id"], r["task_sha256"], r["model_hash"]) == (
            TASK,
            env.problem.sha256,
            env.model_hash,
        )
        assert r["success"] is True and r["seed"] is None and r["device"] == "scripted"
        assert len(r["frame_sha256"]["agentview"]) == len(r["frame_success"]) == r["length"]
        assert len(r["final_state"]) == spec.state_size
        assert r["versions"]["mujoco"] == "3.9.0"


def test_states_actions_and_images_are_stored_exactly(env, tmp_path):
    config = RecorderConfig(realtime=False, max_steps=12, keep_timeouts=True)
    ep = record_episode(env, ScriptedDevice(), TASK, EpisodeStart(init_index=4), config)
    data = DemoDataset.create(tmp_path / "exact", spec_for(env, TASK), env.scene.model_xml)
    assert data.save(ep, "scripted") == 0
    ds = open_lerobot(tmp_path / "exact")
    assert np.array_equal(episode_states(ds, 0), ep.sim_state)  # float64, bit for bit
    table = ds.hf_dataset.with_format("numpy")
    assert np.array_equal(np.stack(table["action"]), ep.action.astype(np.float32))
    assert np.array_equal(np.stack(table["observation.state"]), ep.state.astype(np.float32))
    record = data.records[0]
    assert record["frame_sha256"]["wrist"][5] == sidecar.image_sha256(ep.images["wrist"][5])
    assert record["frame_success"] == "0" * 12 and record["outcome"] == "kept"


# -- resume and refusal ---------------------------------------------------------------


def test_resume_continues_with_the_next_init_state(env, tmp_path):
    root = tmp_path / "grow"
    collect(short(out=root, episodes=1), env=env)
    summary = collect(short(out=root, episodes=3, resume=True), env=env)  # 3 in all
    assert (summary.kept, summary.total_episodes, summary.recovered) == (2, 3, None)
    assert [r["init_index"] for r in sidecar.read_episodes(root)] == [0, 1, 2]
    assert open_lerobot(root).num_episodes == 3
    sampled = collect(short(out=tmp_path / "seeds", init="sampled", seed=40), env=env)
    done = collect(short(out=tmp_path / "seeds", init="sampled", resume=True), env=env)
    assert (done.kept, done.total_episodes) == (0, 1)  # --episodes 1: reached already
    again = collect(
        short(out=tmp_path / "seeds", init="sampled", episodes=2, resume=True), env=env
    )
    assert [r["seed"] for r in sidecar.read_episodes(tmp_path / "seeds")] == [40, 41]
    assert sampled.kept == again.kept == 1


def test_refusals_say_why(recorded, env, tmp_path):
    root, _ = recorded
    spec = spec_for(env, TASK)
    xml = env.scene.model_xml
    other = dataclasses.replace(spec, task_id="scene1_bowl", model_hash="b" * 64)
    with pytest.raises(DatasetRefused) as refused:
        DemoDataset.resume(root, other, xml)
    assert str(refused.value) == (
        f"dataset {root} was recorded for task {TASK} / model {env.model_hash[:12]}, "
        "not scene1_bowl / model bbbbbbbbbbbb; collect into another --out"
    )
    rebuilt = dataclasses.replace(spec, model_hash="c" * 64)
    with pytest.raises(DatasetRefused, match="not scene2_bowl / model cccccccccccc .*changed"):
        DemoDataset.resume(root, rebuilt, xml)
    with pytest.raises(DatasetRefused, match="image_size 128, this session has 256"):
        DemoDataset.resume(root, dataclasses.replace(spec, image_size=256), xml)
    with pytest.raises(DatasetRefused, match="already exists; pass --resume"):
        DemoDataset.create(root, spec, xml)
    with pytest.raises(DatasetRefused, match="no dataset at .* to resume"):
        DemoDataset.resume(tmp_path / "none", spec, xml)
    (tmp_path / "plain" / "meta").mkdir(parents=True)
    (tmp_path / "plain" / "meta" / "info.json").write_text("{}")
    with pytest.raises(DatasetRefused, match="not written by occbench collect"):
        DemoDataset.resume(tmp_path / "plain", spec, xml)


# -- failures lose at most the episode in progress ------------------------------------


def test_crash_mid_episode_keeps_the_saved_ones(env, tmp_path):
    root = tmp_path / "crash"
    with pytest.raises(RuntimeError, match="boom"):
        collect(short(out=root, episodes=3), env=env, device=CrashAt(2, 5, RuntimeError("boom")))
    assert open_lerobot(root).num_episodes == 1 and len(sidecar.read_episodes(root)) == 1
    assert not (root / journal.JOURNAL).exists() and not list(root.glob("tmp*"))
    assert collect(short(out=root, episodes=2, resume=True), env=env).total_episodes == 2


def test_ctrl_c_mid_episode_drops_only_that_episode(env, tmp_path):
    root = tmp_path / "ctrl_c"
    summary = collect(
        short(out=root, episodes=3), env=env, device=CrashAt(2, 3, KeyboardInterrupt())
    )
    assert (summary.interrupted, summary.kept, summary.total_episodes) == (True, 1, 1)
    assert open_lerobot(root).num_episodes == 1


def test_unplugged_device_is_one_clear_error(env, tmp_path):
    root = tmp_path / "unplug"
    mouse = SpaceMouse(backend=FakeHID([[]] * 5, on_end="unplug"))
    with pytest.raises(CollectError) as lost:
        collect(short(out=root, episodes=3, max_steps=3), env=env, device=mouse)
    message = str(lost.value)
    assert "unplugged" in message and "1 episodes saved this session" in message
    assert open_lerobot(root).num_episodes == 1


def test_failed_save_rolls_back(env, tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "full_disk"
    collect(short(out=root, episodes=1), env=env)
    before = files(root)

    def disk_full(self, *args, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr(LeRobotDataset, "save_episode", disk_full)
    summary = collect(short(out=root, episodes=2, resume=True, max_attempts=1), env=env)
    assert (summary.kept, summary.total_episodes) == (0, 1)  # the session went on, no raise
    (unsaved,) = summary.unsaved
    assert unsaved.parent == root / "raw" / "unsaved" and unsaved.suffix == ".npz"
    assert {k: v for k, v in files(root).items() if not k.startswith("raw/")} == before
    monkeypatch.undo()
    from occbench.collect.saving import load_unsaved, resave

    ep = load_unsaved(unsaved)  # the frames of the failed save, whole: save them now
    assert len(ep) == 8 and ep.images["agentview"].shape == (8, 128, 128, 3)
    assert resave(root, unsaved) == 1 and not unsaved.exists()
    assert open_lerobot(root).num_episodes == 2
    assert sidecar.read_episodes(root)[1]["device"] == "scripted"
    assert collect(short(out=root, episodes=3, resume=True), env=env).total_episodes == 3


def test_save_cut_short_is_rolled_back_on_resume(env, tmp_path):
    root = tmp_path / "cut"
    collect(short(out=root, episodes=1), env=env)
    before = files(root)
    journal.begin(root, 1)  # what a save does first; then the power goes
    info = json.loads((root / "meta/info.json").read_text())
    (root / "meta/info.json").write_text(json.dumps({**info, "total_episodes": 2})[:40])
    (root / "data/chunk-000/file-001.parquet").write_bytes(b"PAR1 half a file")
    summary = collect(short(out=root, episodes=2, resume=True), env=env)
    assert summary.recovered and "rolled back" in summary.recovered
    assert summary.total_episodes == 2
    assert open_lerobot(root).num_episodes == 2
    assert all(files(root)[k] == v for k, v in before.items() if not k.startswith("meta/"))


def test_ctrl_c_during_a_save_waits_for_it():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with held_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            done.append("saved")
    assert done == ["saved"]


@pytest.mark.slow  # about 25-30 s: a collecting process, killed with SIGKILL
def test_killed_process_keeps_the_saved_episodes(tmp_path):
    root = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "occbench.cli",
        "collect",
        "--task",
        TASK,
        "--device",
        "scripted",
        "--episodes",
        "3",
        "--out",
        str(root),
        "--view",
        "none",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not sidecar.episode_path(root, 0).exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(0.5)  # into the second episode
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    # what is left opens with LeRobot alone, in a fresh process, offline
    code = (
        "import sys; from lerobot.datasets.lerobot_dataset import LeRobotDataset; "
        "ds = LeRobotDataset('occbench/killed', root=sys.argv[1], video_backend='pyav'); "
        "print(ds.num_episodes, len(ds), tuple(ds[len(ds) - 1]['observation.images.wrist'].shape))"
    )
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    run = subprocess.run(
        [sys.executable, "-c", code, str(root)], env=env, capture_output=True, text=True, check=True
    )
    (record,) = sidecar.read_episodes(root)
    assert run.stdout.split() == ["1", str(record["length"]), "(3,", "128,", "128)"]
