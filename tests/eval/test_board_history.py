"""A board whose rows were scored on task files, models or init states that are not today's
is labelled history on its page (``history.note``, computed at ``leaderboard build``)."""

from __future__ import annotations

import html
import json

from occbench import catalog
from occbench.eval import history, leaderboard
from occbench.eval.score import model_hash

TASKS = ["scene2_bowl", "scene8_moka"]


def _row(name: str, **stale: str) -> dict:
    """A board row scored on today's suite, but for the manifest keys in ``stale``
    (``key=task``), which name another hash."""
    manifest = {
        "task_sha256": {t: catalog.task_info(t).problem.sha256 for t in TASKS},
        "model_hash": {t: model_hash(t) for t in TASKS},
        "init_state_sha256": {t: catalog.init_state_sha256(t) for t in TASKS},
    }
    for key, task in stale.items():
        manifest[key][task] = "0" * 64
    cell = {"success_rate": 0.2, "ci95": [0.05, 0.5], "episodes": 5}
    return {"name": name, "average": 0.2, "tasks": {t: cell for t in TASKS}, "manifest": manifest}


def _board(tmp_path, *rows: dict):
    root = tmp_path / "board"
    (root / "submissions").mkdir(parents=True)
    (root / "board.json").write_text(json.dumps({"episodes": 5, "tasks": TASKS}))
    for i, row in enumerate(rows):
        (root / "submissions" / f"r{i}.json").write_text(json.dumps(row))
    return root


def test_a_board_on_todays_suite_has_no_history_label(tmp_path):
    root = _board(tmp_path, _row("fresh"))
    assert history.changed(_row("fresh"), TASKS) == {}
    md, page = leaderboard.build(root)
    assert "History" not in md.read_text() and "class='history'" not in page.read_text()


def test_a_row_on_changed_files_labels_its_board_history(tmp_path):
    old = _row("old ACT", task_sha256="scene2_bowl", init_state_sha256="scene8_moka")
    assert history.changed(old, TASKS) == {"scene2_bowl": ["task file"],
                                           "scene8_moka": ["init states"]}  # fmt: skip
    changed_model = _row("other model", model_hash="scene8_moka")
    assert history.changed(changed_model, TASKS) == {"scene8_moka": ["model"]}
    root = _board(tmp_path, _row("fresh"), old)
    md, page = leaderboard.build(root)
    want = ("History: scored on task files, models or init states that are not today's, so "
            "these numbers do not describe the tasks as they ship now. Changed since: old ACT "
            "(scene2_bowl: task file; scene8_moka: init states).")  # fmt: skip
    lines = md.read_text().splitlines()
    assert lines[4] == f"**{want}**"  # under the title and the intro, above the tables
    assert f"<p class='history'><b>{html.escape(want)}</b></p>" in page.read_text()


def test_a_task_that_no_longer_ships_is_history():
    row = _row("gone")
    assert history.changed(row, ["scene99_gone"]) == {"scene99_gone": ["no longer ships"]}
    assert history.note([row], ["scene99_gone"]).endswith("gone (scene99_gone: no longer ships).")
