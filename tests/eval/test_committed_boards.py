"""The committed boards rank today's suite: every row was scored on the task files, models,
init states and max steps the suite ships now, so a layout change that is not re-scored
fails here instead of leaving a stale number on the board."""

from __future__ import annotations

import pytest

from occbench import catalog
from occbench.eval import leaderboard
from occbench.eval.score import model_hash

LOOKS = ("occlusion-lite", "occlusion")


@pytest.mark.parametrize("suite", LOOKS)
def test_each_looks_board_has_the_scripted_expert_at_90_percent_or_more(suite):
    rows = {sub["name"]: sub for sub in leaderboard.submissions(leaderboard.look_root(suite))}
    expert = rows["Scripted expert (privileged)"]
    assert sorted(expert["tasks"]) == sorted(catalog.task_files(suite))
    for task, row in expert["tasks"].items():
        assert row["episodes"] == leaderboard.PROTOCOL_EPISODES, task
        assert row["success_rate"] >= 0.9, task


@pytest.mark.parametrize("suite", LOOKS)
def test_every_committed_row_was_scored_on_todays_suite(suite):
    assert leaderboard.board_suite(leaderboard.look_root(suite)) == suite
    rows = leaderboard.submissions(leaderboard.look_root(suite))
    assert rows, f"{suite}: no committed rows"
    for sub in rows:
        manifest = sub["manifest"]
        for task in catalog.task_files(suite):
            info = catalog.task_info(task)
            where = f"{sub['name']}: {task}"
            assert manifest["task_sha256"][task] == info.problem.sha256, where
            assert manifest["model_hash"][task] == model_hash(task), where
            assert manifest["init_state_sha256"][task] == catalog.init_state_sha256(task), where
            assert manifest["protocol"]["max_steps"][task] == info.max_steps, where


@pytest.mark.parametrize("suite", LOOKS)
def test_every_committed_rows_episodes_pass_the_record_checks(suite, tmp_path):
    """The checks of a run's own files (issue 28) hold for the runs the boards were made of."""
    import shutil

    from occbench.eval import integrity

    folder = leaderboard.look_root(suite) / "submissions"
    rows = sorted(folder.glob("*.episodes.jsonl"))
    assert rows, f"{suite}: no committed episodes"
    for path in rows:
        sub = leaderboard.submissions(leaderboard.look_root(suite))
        manifest = next(s["manifest"] for s in sub if path.name.startswith(
            leaderboard.slug(s["name"]) + "."))  # fmt: skip
        run = tmp_path / path.stem
        run.mkdir()
        shutil.copy(path, run / "episodes.jsonl")
        proto = manifest["protocol"]
        settings = {"episodes": proto["episodes_per_task"], "seed": proto["seed"],
                    "max_steps": proto["max_steps"]}  # fmt: skip
        records = integrity.read_records(run)
        assert len(records) == leaderboard.PROTOCOL_EPISODES * len(catalog.task_files(suite))
        integrity.check_records(run, records, settings, list(catalog.task_files(suite)))
        integrity.check_policy(run, manifest)
