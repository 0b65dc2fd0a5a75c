"""Saving long episodes (issue 27.5): LeRobot's encoder fed at its pace, progress, failures.

A synthetic episode (moving noise, 3000 frames of 32 pixels, two cameras) stands for an
episode left running for minutes: LeRobot 0.6.1 waits 120 s for its streaming encoder
after the last frame, so a save that queued every frame at once timed out on a busy
machine and lost the episode.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from occbench.collect.recorder import EpisodeStart, RecordedEpisode
from occbench.collect.saving import UNSAVED, load_unsaved, save_kept
from occbench.dataset import journal
from occbench.dataset.format import (
    ENCODER_LEAD,
    DemoDataset,
    episode_video,
    image_key,
    open_lerobot,
)
from occbench.dataset.sidecar import DatasetSpec, read_episodes

SIZE, STATE = 32, 12
CAMS = ("agentview", "wrist")


def spec() -> DatasetSpec:
    return DatasetSpec(
        task_id="synthetic",
        task_sha256="0" * 64,
        model_hash="0" * 12,
        state_size=STATE,
        state_spec="mjSTATE_INTEGRATION",
        cameras=CAMS,
        image_size=SIZE,
        fps=20,
        instruction="hold still",
    )


def episode(n: int) -> RecordedEpisode:
    rng = np.random.default_rng(n)
    base = rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)
    frames = np.stack([np.roll(base, t, axis=1) for t in range(n)])  # moving: real encoding
    return RecordedEpisode(
        start=EpisodeStart(init_index=0),
        outcome="kept",
        images={"agentview": frames, "wrist": frames[:, ::-1]},
        state=rng.normal(size=(n, 8)),
        sim_state=rng.normal(size=(n, STATE)),
        action=rng.uniform(-1, 1, (n, 7)).astype(np.float32).astype(np.float64),
        frame_success=np.zeros(n, dtype=bool),
        final_state=rng.normal(size=STATE),
        success=False,
        subgoals={},
        step_ms=np.zeros(n),
    )


@pytest.mark.slow  # about 30-60 s on two busy cores: 6000 frames hashed, encoded, decoded
def test_a_long_episode_is_saved_whole_and_the_encoder_never_falls_far_behind(
    tmp_path, monkeypatch
):
    from lerobot.datasets.video_utils import StreamingVideoEncoder

    backlog_at_finish: list[int] = []
    finish = StreamingVideoEncoder.finish_episode

    def watched(self):
        backlog_at_finish.append(max(q.qsize() for q in self._frame_queues.values()))
        return finish(self)

    monkeypatch.setattr(StreamingVideoEncoder, "finish_episode", watched)
    ds = DemoDataset.create(tmp_path / "long", spec(), "<mujoco/>")
    ep = episode(3000)
    statuses: list[str] = []
    saved = save_kept(ds, ep, "web", statuses.append, poll_s=0.05)
    assert saved.index == 0 and saved.note == "kept (episode 0, 3000 frames)"
    # LeRobot's final wait (120 s) covers only what was still queued: at most the lead
    assert backlog_at_finish and max(backlog_at_finish) <= ENCODER_LEAD
    encoded = [int(s.split("... ")[1].split("/")[0]) for s in statuses if "encoded" in s]
    assert encoded and encoded == sorted(encoded) and encoded[-1] <= 3000  # progress, onward
    assert statuses[0] == "saving episode 0: 3000 frames..."
    lr = open_lerobot(ds.root)
    assert lr.num_frames == 3000 and read_episodes(ds.root)[0]["length"] == 3000
    video = episode_video(lr, 0, image_key("agentview"))
    assert video.shape == (3000, SIZE, SIZE, 3)

    def error(a, b):
        return float(np.abs(a.astype(int) - b).mean())

    frames = ep.images["agentview"]  # noise is lossy in h264: the right frame is the nearest
    assert error(video[1500], frames[1500]) < error(video[1500], frames[1516]) - 10


def test_a_failing_encoder_keeps_the_frames_and_says_where(tmp_path, monkeypatch):
    from lerobot.datasets.video_utils import StreamingVideoEncoder

    def crashed(self, video_key, image):
        raise RuntimeError(f"Encoder thread for {video_key} crashed: test")

    ds = DemoDataset.create(tmp_path / "fails", spec(), "<mujoco/>")
    monkeypatch.setattr(StreamingVideoEncoder, "feed_frame", crashed)
    ep = dataclasses.replace(episode(40), start=EpisodeStart(seed=7))
    saved = save_kept(ds, ep, "web", lambda _text: None)
    assert saved.index is None and saved.unsaved is not None
    assert saved.unsaved.parent == ds.root / UNSAVED
    assert "save FAILED (Encoder thread for observation.images.agentview crashed" in saved.note
    assert f"40 frames are kept in {saved.unsaved}" in saved.note
    assert ds.num_episodes == 0 and not (ds.root / journal.JOURNAL).exists()  # rolled back
    back = load_unsaved(saved.unsaved)
    assert len(back) == 40 and back.start == EpisodeStart(seed=7)
    for name in ("state", "sim_state", "action", "final_state"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ep, name))
    for cam in CAMS:
        np.testing.assert_array_equal(back.images[cam], ep.images[cam])
    monkeypatch.undo()
    assert ds.save(back, "web") == 0  # the kept frames make the episode after all
    assert open_lerobot(ds.root).num_frames == 40
