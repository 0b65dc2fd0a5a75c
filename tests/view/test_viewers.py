"""The task and dataset pages: the expert steps, the cue is measured, scrubbing is exact."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


@pytest.fixture(scope="module")
def task_viewer():
    from occbench.view.task import TaskViewer

    viewer = TaskViewer("scene2_bowl", port=8610)
    yield viewer
    viewer.close()


def test_task_page_draws_the_scene_and_measures_the_cue(task_viewer):
    v = task_viewer
    names = v.drawing.node_names
    for obj in ("akita_black_bowl_1", "plate_1", "plate_2", "wooden_cabinet_1"):
        assert any(f"/scene/{obj}" in n for n in names), obj
    assert any(n.startswith("/scene/robot0_link") for n in names)
    assert v.cue == "plate_1"
    assert set(v.rig.frusta) >= {"agentview", "ring_120", "overhead", "robot0_eye_in_hand"}
    fractions = v.rig.fractions
    # the certificate's claim for this task: hidden from the agent view, seen by the ring
    assert fractions["agentview"] <= 0.35
    assert max(fractions[c] for c in fractions if c.startswith("ring_")) >= 0.70
    assert "plate_1" in v.visibility_md.content


def test_task_page_steps_the_expert_and_moves_only_what_moved(task_viewer):
    v = task_viewer
    v.reset()
    hand = v.drawing.body_handles[v.env.model.body("robot0_link7").id]
    before = np.array(hand.position)
    sent = v.drawing.sent_updates
    for _ in range(10):
        v.step()
    assert v.step_count == 10
    assert "step **10**" in v.goals_md.content
    assert np.linalg.norm(np.array(hand.position) - before) > 0.01  # the hand moved
    assert np.allclose(hand.position, v.env.data.xpos[v.env.model.body("robot0_link7").id])
    per_step = (v.drawing.sent_updates - sent) / 10
    assert per_step <= len(v.drawing.moving)  # never the static bodies


def test_task_page_init_state_slider(task_viewer):
    v = task_viewer
    bowl = v.env.model.body("akita_black_bowl_1_main").id
    v.init_slider.value = 0
    v.reset()
    first = v.env.data.xpos[bowl].copy()
    v.init_slider.value = 3
    v.run_pending()
    v.reset()
    assert not np.allclose(first, v.env.data.xpos[bowl])  # another init state, another bowl pose
    assert v.step_count == 0


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from lerobot_tiny import collect_dataset

    return collect_dataset(tmp_path_factory.mktemp("view") / "data", episodes=1, max_steps=16)


def test_dataset_page_scrubs_stored_states_exactly(dataset):
    from occbench.view.dataset import DatasetViewer

    v = DatasetViewer(dataset, port=8620)
    try:
        assert len(v.states) == 16
        assert {k: len(f) for k, f in v.videos.items()} == {
            "observation.images.agentview": 16,
            "observation.images.wrist": 16,
        }
        for frame in (5, 15, 0):
            v.show_frame(frame)
            assert np.array_equal(v.env.get_state(), v.states[frame])
            for b, handle in v.drawing.body_handles.items():
                if b in set(v.drawing.moving.tolist()):
                    assert np.allclose(handle.position, v.env.data.xpos[b])
        sent = v.drawing.sent_updates
        v.show_frame(0)
        assert v.drawing.sent_updates == sent  # same frame again: nothing moved, nothing sent
        assert "16 frames" in v.record_md.content
    finally:
        v.close()


def test_view_command_refuses_a_folder_that_is_not_a_dataset(tmp_path, capsys):
    from occbench.cli import main

    assert main(["view", str(tmp_path)]) == 2
    assert "not a LeRobot dataset" in capsys.readouterr().err


def test_view_command_refuses_an_init_state_the_task_lacks(capsys):
    from occbench.cli import main

    assert main(["view", "scene2_bowl", "--init", "77", "--port", "8630"]) == 2
    assert "--init 77: scene2_bowl has init states 0..49" in capsys.readouterr().err


@pytest.mark.parametrize("port", ["99999", "-1", "0"])
def test_view_command_refuses_a_port_out_of_range_before_any_work(capsys, monkeypatch, port):
    from occbench.cli import main
    from occbench.view import command

    opened = []
    monkeypatch.setattr(command, "open_viewer", lambda *a, **k: opened.append(a))
    assert main(["view", "scene2_bowl", "--port", port]) == 2
    err = capsys.readouterr().err
    assert f"--port must be between 1 and 65535, got {port}" in err and "Traceback" not in err
    assert opened == []  # refused before the task was built or a server started
