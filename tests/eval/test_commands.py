"""Commands a user types, through the CLI (issue 18.4): score --video, leaderboard add/build."""

import json
import math
from html.parser import HTMLParser

import fake_runs
import numpy as np
import pytest

from occbench import catalog
from occbench.cli import main
from occbench.eval.runner import RUN_FILE

TASK = "scene2_bowl"
TASKS = tuple(catalog.task_files("occlusion-lite"))


def test_score_video_writes_a_decodable_mp4_per_episode(tmp_path, capsys):
    av = pytest.importorskip("av")
    from occbench.eval.video import MIN_WIDTH

    out = tmp_path / "run"
    argv = ["score", "--policy", "noop", "--tasks", TASK, "--episodes", "2", "--max-steps", "5",
            "--video", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    videos = sorted((out / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == [f"{TASK}_000.mp4", f"{TASK}_001.mp4"]
    for v in videos:
        with av.open(str(v)) as container:
            stream = container.streams.video[0]
            frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
            assert float(stream.average_rate) == 20.0  # the control rate: real time
        assert len(frames) == 5 + 20  # one per step, then the outcome held for a second
        assert frames[0].shape[1] == MIN_WIDTH and frames[0].std() > 5
        assert not np.array_equal(frames[0], frames[-1])  # the outcome is drawn at the end
    # the video does not change the run's protocol: a run without it resumes into the same
    settings = json.loads((out / RUN_FILE).read_text())["settings"]
    assert "video" not in settings


def fake_run(path, wins):
    """A complete occlusion-suite run with ``wins`` successes per task out of 50."""
    return fake_runs.fake_run(path, TASKS, wins=wins, episodes=50)


def wilson_cell(k, n, z=1.959963984540054):
    """The board's cell, computed here from the textbook formula."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return f"{100 * p:.1f} [{100 * max(0, centre - half):.0f}-{100 * min(1, centre + half):.0f}]"


class Cells(HTMLParser):
    """The text of every table cell, by row."""

    def __init__(self):
        super().__init__()
        self.rows, self.cell, self.open = [], None, []

    def handle_starttag(self, tag, attrs):
        self.open.append(tag)
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self.cell = ""

    def handle_endtag(self, tag):
        if self.open and self.open[-1] == tag:
            self.open.pop()
        if tag in ("td", "th") and self.cell is not None:
            self.rows[-1].append(self.cell.strip())
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell += data


def test_leaderboard_add_and_build_through_the_cli(tmp_path, capsys):
    root = tmp_path / "board"
    assert main(["leaderboard", "add", str(fake_run(tmp_path / "a", 20)), "--name", "Alpha",
                 "--root", str(root)]) == 0  # fmt: skip
    assert main(["leaderboard", "add", str(fake_run(tmp_path / "b", 45)), "--name", "Beta",
                 "--root", str(root)]) == 0  # fmt: skip
    assert main(["leaderboard", "build", "--root", str(root)]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in (root / "submissions").iterdir()) == [
        "alpha.episodes.jsonl", "alpha.json", "beta.episodes.jsonl", "beta.json"
    ]  # fmt: skip
    md = (root / "README.md").read_text().splitlines()
    head = "| Policy | " + " | ".join(TASKS) + " | Avg. | Files |"
    rows = [line for line in md if line.startswith("| ")]
    assert rows[0] == head
    # best average first, each cell the rate and its Wilson interval as computed here
    files = "[episodes](submissions/{}.episodes.jsonl)"
    assert rows[1] == ("| Beta | " + " | ".join([wilson_cell(45, 50)] * 6) + " | 90.0 | "
                       + files.format("beta") + " |")  # fmt: skip
    assert rows[2] == ("| Alpha | " + " | ".join([wilson_cell(20, 50)] * 6) + " | 40.0 | "
                       + files.format("alpha") + " |")  # fmt: skip
    assert wilson_cell(20, 50) == "40.0 [28-54]"  # the formula itself, checked once by hand
    assert "over 50 fixed init states per task" in "\n".join(md)
    # the HTML page: the same table, cell for cell, and each row's manifest
    page = (root / "index.html").read_text()
    parser = Cells()
    parser.feed(page)
    n = len(TASKS) + 2  # policy, tasks, average (a chart cell may follow)
    table = [r[:n] for r in parser.rows if r and not r[0].startswith("manifest")]
    assert table[0] == ["Policy", *TASKS, "Avg."]
    assert table[1] == ["Beta", *[wilson_cell(45, 50)] * 6, "90.0"]
    assert table[2] == ["Alpha", *[wilson_cell(20, 50)] * 6, "40.0"]
    assert page.count("<summary>manifest</summary>") == 2
    assert "&quot;warmup_steps&quot;: 10" in page  # the manifest, escaped, not raw JSON
    assert page.startswith("<!doctype html>") and page.rstrip().endswith("</html>")
