"""The leaderboard accepts complete runs under the current protocol and refuses the rest."""

import json
import re

import pytest

from occbench import catalog
from occbench.eval import leaderboard
from occbench.eval.episode import EpisodeRecord
from occbench.eval.integrity import goal_atoms
from occbench.eval.runner import RUN_FILE, RunSettings, append_record, resolve_max_steps
from occbench.eval.score import manifest
from occbench.eval.summary import write_outputs

TASKS = tuple(catalog.task_files("occlusion-lite"))


def fake_run(path, *, wins=25, drop=None, tamper=None, episodes=50, tasks=TASKS):
    """A run folder as `occbench score` writes it, with made-up outcomes."""
    path.mkdir()
    settings = RunSettings(
        policy="fake", tasks=tasks, episodes=episodes, max_steps=resolve_max_steps(tasks),
        isolation="process",
    )
    info = manifest(settings)
    if tamper:
        tamper(info)
    (path / RUN_FILE).write_text(json.dumps({"settings": settings.protocol(), "manifest": info}))
    records = []
    for task in tasks:
        atoms = goal_atoms(task)
        for i in range(episodes):
            if drop == (task, i):
                continue
            won = i < wins  # a failure runs to max steps
            steps = 10 if won else settings.max_steps[task]
            r = EpisodeRecord(task, i, i, i, won, steps, 0.1, dict.fromkeys(atoms, won))
            append_record(path, r)
            records.append(r)
    write_outputs(path, records, "fake", tasks, info)
    return path


def test_complete_current_run_is_added_and_built(tmp_path):
    root = tmp_path / "lb"
    sub = leaderboard.add(fake_run(tmp_path / "run"), name="Fake Policy", root=root)
    assert sub.name == "fake-policy.json"
    md, page = leaderboard.build(root)
    text = md.read_text()
    row = ("| Fake Policy | " + " | ".join(["50.0 [37-63]"] * len(TASKS)) + " | 50.0 | "
           "[episodes](submissions/fake-policy.episodes.jsonl) |")  # fmt: skip
    assert row in text.splitlines()
    assert "<details><summary>Fake Policy: manifest" in text
    assert "Fake Policy" in page.read_text() and "Avg." in page.read_text()


def test_wrong_task_hash_is_refused(tmp_path):
    def tamper(info):
        info["task_sha256"][TASKS[0]] = "deadbeef" * 8

    run = fake_run(tmp_path / "run", tamper=tamper)
    with pytest.raises(
        leaderboard.SubmissionError, match=f"task {TASKS[0]} was scored on file sha256 deadbeefdead"
    ):
        leaderboard.validate(run)


def test_incomplete_run_is_refused(tmp_path):
    run = fake_run(tmp_path / "run", drop=(TASKS[1], 7))
    with pytest.raises(
        leaderboard.SubmissionError, match=f"{TASKS[1]} is incomplete: episodes \\[7\\]"
    ):
        leaderboard.validate(run)


def test_not_a_run_is_refused(tmp_path):
    with pytest.raises(leaderboard.SubmissionError, match="not a finished occbench run"):
        leaderboard.validate(tmp_path)


def test_an_experiment_board_keeps_its_own_episode_count(tmp_path):
    root = tmp_path / "board"
    leaderboard.add(fake_run(tmp_path / "a", wins=2, episodes=5), root=root, episodes=5)
    assert json.loads((root / "board.json").read_text()) == {"episodes": 5}
    with pytest.raises(leaderboard.SubmissionError, match="a board of 5 episodes per task, not 50"):
        leaderboard.add(fake_run(tmp_path / "b"), root=root, episodes=50)
    with pytest.raises(
        leaderboard.SubmissionError, match="50 episodes per task; the protocol is 5"
    ):
        leaderboard.add(fake_run(tmp_path / "c"), root=root)
    md, _ = leaderboard.build(root)
    assert "over 5 fixed init states per task" in md.read_text()
    assert "| fake | 40.0 [" in md.read_text()
    with pytest.raises(leaderboard.SubmissionError, match="official board's protocol is 50"):
        leaderboard.board_episodes(leaderboard.leaderboard_root(), 5)


def test_the_page_charts_each_row_and_a_board_may_rank_a_subset(tmp_path):
    root = tmp_path / "board"
    root.mkdir()
    (root / "board.json").write_text(json.dumps({"episodes": 4, "tasks": list(TASKS[:2])}))
    (root / "loss_action.png").write_bytes(b"\x89PNG fake")
    run = fake_run(tmp_path / "a", wins=1, episodes=4, tasks=TASKS[:2])
    leaderboard.add(run, name="A", root=root)
    _, page = leaderboard.build(root)
    text = page.read_text()
    heights = [float(h) for h in re.findall(r"<rect x='[\d.]+' y='[\d.]+' width='[\d.]+' "
                                            r"height='([\d.]+)' fill", text)]  # fmt: skip
    big, small = heights[:2], heights[-2:]  # the section's chart (then its legend), the row's
    plot_h = 240 - 46 - 10
    assert big == pytest.approx([0.25 * plot_h] * 2, abs=0.06)
    assert small == pytest.approx([0.25 * 32] * 2, abs=0.06)
    assert text.count("class='ci'") == 4  # one whisker per bar, both charts
    assert "<img src='loss_action.png'" in text
    assert TASKS[2] not in text.split("<table>")[1]  # only the board's tasks are ranked
    assert "the official leaderboard" not in text  # a board outside the official tree


def test_the_official_page_links_its_experiment_boards():
    page = leaderboard.html_page([], list(TASKS), 50, leaderboard.leaderboard_root())
    assert "href='experiments/tiny-cpu/index.html'" in page
    sub = leaderboard.leaderboard_root() / "experiments" / "tiny-cpu"
    assert "href='../../index.html'" in leaderboard.html_page([], list(TASKS), 5, sub)


# -- a row name is one line of text, escaped in the Markdown (issue 28) -----------------

FORGED = "Mine | 1.0 |\n| Forged | " + " | ".join(["100.0 [93-100]"] * len(TASKS)) + " | 100.0"


def test_a_name_that_would_forge_a_row_is_refused_in_one_line(tmp_path, capsys):
    from occbench.cli import main

    root = tmp_path / "board"
    run = fake_run(tmp_path / "run")
    assert main(["leaderboard", "add", str(run), "--name", FORGED, "--root", str(root)]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert err == ["--name 'Mine | 1.0 |\\n| Forged | 100.0 [93-100] |' holds the control "
                   "character '\\n': a row name is one line of text"]  # fmt: skip
    assert not root.exists()


@pytest.mark.parametrize(
    "char",
    ["\r", "\x1b", "\x00", "\t", "\u2028", "\u2029", "\u202e",
     "\u200b", "\ufeff", "\u00ad", "\u2060", "\ue000"],  # fmt: skip
)
def test_every_control_character_in_a_name_is_refused(tmp_path, char):
    with pytest.raises(leaderboard.SubmissionError, match="holds the control character"):
        leaderboard.add(tmp_path / "no-run-needed", name=f"A{char}B", root=tmp_path / "board")
    assert not (tmp_path / "board").exists()


def test_a_name_over_200_characters_is_refused(tmp_path):
    run = fake_run(tmp_path / "run")
    with pytest.raises(
        leaderboard.SubmissionError,
        match="^--name is 201 characters long; a row name has at most 200$",
    ):
        leaderboard.add(run, name="x" * 201, root=tmp_path / "board")
    row = leaderboard.add(run, name="x" * 200, root=tmp_path / "board")
    assert json.loads(row.read_text())["name"] == "x" * 200


def test_pipes_and_html_in_a_name_are_escaped_in_the_markdown(tmp_path):
    root = tmp_path / "board"
    name = "<b>A</b> | 100.0 \\| B"
    leaderboard.add(fake_run(tmp_path / "run"), name=name, root=root)
    md, page = leaderboard.build(root)
    rows = [line for line in md.read_text().splitlines() if line.startswith("| ")]
    assert len(rows) == 2  # the head and the one row
    escaped = "&lt;b&gt;A&lt;/b&gt; \\| 100.0 \\\\\\| B"
    files = f"[episodes](submissions/{leaderboard.slug(name)}.episodes.jsonl)"
    cells = " | ".join(["50.0 [37-63]"] * len(TASKS))
    assert rows[1] == f"| {escaped} | {cells} | 50.0 | {files} |"
    cells = re.split(r"(?<!\\)\|", rows[1])[1:-1]  # GFM splits a row at pipes not escaped
    assert len(cells) == len(TASKS) + 3
    # the summary line is an HTML block: Markdown escapes would show there, HTML's only
    summary = "<details><summary>&lt;b&gt;A&lt;/b&gt; | 100.0 \\| B: manifest</summary>"
    assert summary in md.read_text()
    assert "&lt;b&gt;A&lt;/b&gt; | 100.0 \\| B</td>" in page.read_text()  # HTML: escaped once


def test_links_images_and_code_in_a_name_are_shown_as_text_in_the_markdown(tmp_path):
    root = tmp_path / "board"
    name = "![x](http://e.example/p.png) [top](http://e.example) `a` *b* ~c~ two_camera"
    leaderboard.add(fake_run(tmp_path / "run"), name=name, root=root)
    md, _ = leaderboard.build(root)
    rows = [line for line in md.read_text().splitlines() if line.startswith("| ")]
    cell = rows[1].split(" | ")[0][2:]
    assert cell == ("!\\[x\\](http://e.example/p.png) \\[top\\](http://e.example) \\`a\\` "
                    "\\*b\\* \\~c\\~ two_camera")  # fmt: skip
    assert f"<details><summary>{name}: manifest</summary>" in md.read_text()


def test_a_policy_name_is_checked_as_the_default_row_name(tmp_path):
    run = fake_run(tmp_path / "run")
    summary = json.loads((run / "summary.json").read_text())
    summary["policy"] = "fake\n| Forged"
    (run / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(leaderboard.SubmissionError, match="summary.json's policy 'fake\\\\n"):
        leaderboard.validate(run)
    doc = json.loads((run / RUN_FILE).read_text())
    doc["settings"]["policy"] = doc["manifest"]["policy"]["name"] = summary["policy"]
    summary["manifest"] = doc["manifest"]
    (run / RUN_FILE).write_text(json.dumps(doc))
    (run / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(
        leaderboard.SubmissionError,
        match="^" + re.escape("the policy name (the default --name) 'fake\\n| Forged' holds the"),
    ):
        leaderboard.add(run, root=tmp_path / "board")
    assert not (tmp_path / "board" / "submissions").exists()
