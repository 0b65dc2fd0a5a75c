"""Score videos that explain themselves: cameras, instruction, step, sub-goals, outcome, views."""

from pathlib import Path

import numpy as np
import pytest

from occbench.eval import video
from occbench.eval.video import (
    GREEN,
    LABEL_H,
    RED,
    SELECTED,
    TILE,
    VideoFrame,
    annotate,
    compose,
    selection_at,
    video_cameras,
)

GOAL = "(On akita_black_bowl_1 plate_1)"


def frame(step, ok=False, cams=("agentview", "wrist")):
    images = {c: np.full((64, 64, 3), 40 * (i + 1), np.uint8) for i, c in enumerate(cams)}
    return VideoFrame(step, images, {GOAL: ok})


def has_colour(region, colour, tol=10):
    return int((np.abs(region.astype(int) - colour).max(axis=-1) <= tol).sum())


def test_cameras_are_agent_view_wrist_then_the_ring_the_policy_reads():
    assert video_cameras(()) == ("agentview", "wrist")
    assert video_cameras(("agentview", "ring_120", "wrist")) == ("agentview", "wrist", "ring_120")


def test_compose_draws_tiles_goals_and_outcome():
    img = compose(frame(7, ok=True), instruction="put the bowl on the plate", max_steps=50)
    assert img.shape[1] == video.MIN_WIDTH and img.dtype == np.uint8
    # the two camera tiles, scaled to TILE, in their own colours
    assert (img[LABEL_H + 5, 5] == 40).all() and (img[LABEL_H + 5, TILE + 5] == 80).all()
    panel = img[LABEL_H + TILE :]
    assert has_colour(panel, GREEN) > 20  # the sub-goal that holds is written in green
    assert has_colour(img, RED) == 0
    done = compose(frame(50), instruction="x", outcome=("FAILED after 50 steps", RED))
    band_row = done[LABEL_H + TILE // 2]
    assert has_colour(band_row[None], RED) > 0.5 * done.shape[1]  # the outcome band


def test_views_outline_the_selected_camera_and_chart_the_entropies():
    views = [
        {"step": 0, "view": "ring_060", "entropies": {"ring_060": 0.5, "ring_120": 1.5}},
        {"step": 30, "view": "ring_120", "entropies": {"ring_060": 2.0, "ring_120": 0.4}},
    ]
    assert selection_at(views, 29)["view"] == "ring_060"
    assert selection_at(views, 30)["view"] == "ring_120"
    cams = ("agentview", "wrist", "ring_120")
    img = compose(frame(31, cams=cams), instruction="x", selection=selection_at(views, 31))
    # the selected ring camera's tile (the third) is outlined, the others are not
    assert has_colour(img[LABEL_H : LABEL_H + TILE, 2 * TILE : 2 * TILE + 3], SELECTED) > 100
    assert has_colour(img[LABEL_H : LABEL_H + TILE, 0:3], SELECTED) == 0
    chart = img[LABEL_H + TILE :, img.shape[1] // 2 :]
    assert has_colour(chart, SELECTED) > 50  # the lowest entropy's bar is in colour


def test_annotate_marks_when_goals_turned_true_and_holds_the_outcome(monkeypatch):
    calls = []
    monkeypatch.setattr(video, "compose", lambda f, **kw: calls.append((f.step, kw)) or np.zeros(1))
    frames = [frame(1), frame(2, ok=True), frame(3, ok=False), frame(4, ok=True), frame(5, ok=True)]
    out = annotate(frames, {"success": True, "steps": 5}, instruction="x", fps=20)
    assert len(out) == 5 + 20  # one second of the final frame
    turned = {step: kw["turned_true"] for step, kw in calls[:5]}
    assert turned[2] == {GOAL: 2} and turned[3] == {} and turned[5] == {GOAL: 4}
    assert calls[5][1]["outcome"][0] == "SUCCESS in 5 steps"
    assert all(kw.get("outcome") is None for _, kw in calls[:5])


def test_score_video_of_an_episode_is_annotated(tmp_path):
    av = pytest.importorskip("av")
    from occbench.eval.episode import EpisodeSpec
    from occbench.eval.runner import EpisodeWorker, RunSettings

    settings = RunSettings(
        policy="scripted",
        tasks=("scene2_bowl",),
        episodes=1,
        max_steps={"scene2_bowl": 8},
        video=True,
    )
    worker = EpisodeWorker(settings, str(tmp_path))
    try:
        record = worker.run(EpisodeSpec("scene2_bowl", 0, 0, 0, 8))
    finally:
        worker.close()
    assert record.steps == 8 and not record.success
    path = Path(tmp_path) / "scene2_bowl_000.mp4"
    with av.open(str(path)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 8 + 20
    assert frames[0].shape[1] == video.MIN_WIDTH
    band = frames[-1][LABEL_H + TILE // 2]
    assert has_colour(band[None], RED, tol=40) > 0.5 * len(band)  # FAILED, drawn on the end
    band0 = frames[0][LABEL_H + TILE // 2]
    assert has_colour(band0[None], RED, tol=40) < 0.1 * len(band0)
