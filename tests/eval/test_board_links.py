"""The boards link each row to its episodes and videos, keep their links to the other boards
when built with ``--root`` elsewhere, and draw their charts whole (issue 27.6)."""

import math
import re
import shutil
from html.parser import HTMLParser
from itertools import pairwise
from pathlib import Path
from urllib.parse import unquote

import fake_runs
import pytest

from occbench import catalog
from occbench.cli import main
from occbench.eval import leaderboard
from occbench.eval.chart import SLANT, svg_bars, text_width

TASKS = tuple(catalog.task_files("occlusion-lite"))
BOARDS = ("", "looks/occlusion", "experiments/tiny-cpu", "experiments/act-scene2-cpu")
"""The committed boards, under leaderboard/."""


def fake_run(path, *, wins=3, episodes=5, videos=()):
    """A run folder as `occbench score` writes it (``videos``: the names of its mp4s)."""
    return fake_runs.fake_run(path, TASKS, wins=wins, episodes=episodes, videos=videos)


class Links(HTMLParser):
    """Every ``href`` and ``src`` of a page."""

    def __init__(self):
        super().__init__()
        self.targets = []

    def handle_starttag(self, tag, attrs):
        self.targets += [v for k, v in attrs if k in ("href", "src") and v]


def html_links(page: Path) -> list[str]:
    parser = Links()
    parser.feed(page.read_text())
    return parser.targets


def md_links(page: Path) -> list[str]:
    return re.findall(r"\]\(([^)\s]+)\)", page.read_text())


def assert_resolve(page: Path, targets: list[str]) -> None:
    """Each target is relative (works from the folder and on GitHub) and exists there."""
    assert targets
    for target in targets:
        assert "://" not in target and not target.startswith("/"), (page, target)
        path = page.parent / unquote(target.split("#")[0])
        assert path.exists(), f"{page}: {target} does not exist"


def test_each_row_links_its_episodes_and_its_videos(tmp_path):
    root = tmp_path / "board"
    clips = ("scene1_bowl_000.mp4", "scene2_bowl_001.mp4")
    leaderboard.add(fake_run(tmp_path / "a", videos=clips), name="With videos", root=root,
                    episodes=5)  # fmt: skip
    leaderboard.add(fake_run(tmp_path / "b", wins=1), name="Without", root=root)
    kept = root / "submissions" / "with-videos.videos"
    assert sorted(p.name for p in kept.iterdir()) == list(clips)  # add keeps the run's videos
    assert (kept / clips[1]).read_bytes() == b"mp4 " + clips[1].encode()
    assert not (root / "submissions" / "without.videos").exists()
    md, page = leaderboard.build(root)
    rows = {line.split(" | ")[0][2:]: line for line in md.read_text().splitlines()
            if line.startswith("| ") and "Policy" not in line}  # fmt: skip
    assert rows["With videos"].endswith(
        " | [episodes](submissions/with-videos.episodes.jsonl), "
        "[videos (2)](submissions/with-videos.videos/) |"
    )
    assert rows["Without"].endswith(" | [episodes](submissions/without.episodes.jsonl) |")
    assert_resolve(md, md_links(md))
    hrefs = html_links(page)
    assert "submissions/with-videos.videos/scene2_bowl_001.mp4" in hrefs
    assert "submissions/without.episodes.jsonl" in hrefs
    assert_resolve(page, hrefs)


def test_replacing_a_row_replaces_its_videos(tmp_path):
    root = tmp_path / "board"
    leaderboard.add(fake_run(tmp_path / "a", videos=("old_000.mp4",)), name="R", root=root,
                    episodes=5)  # fmt: skip
    leaderboard.add(fake_run(tmp_path / "b", videos=("new_000.mp4",)), name="R", root=root,
                    replace=True)  # fmt: skip
    assert [p.name for p in (root / "submissions" / "r.videos").iterdir()] == ["new_000.mp4"]
    leaderboard.add(fake_run(tmp_path / "c"), name="R", root=root, replace=True)
    assert not (root / "submissions" / "r.videos").exists()  # a stale clip is not kept
    assert sorted(p.name for p in (root / "submissions").iterdir()) == [
        "r.episodes.jsonl", "r.json"
    ]  # fmt: skip


@pytest.mark.parametrize("board", BOARDS)
def test_every_link_of_the_committed_boards_resolves(board):
    folder = leaderboard.leaderboard_root() / board
    assert_resolve(folder / "README.md", md_links(folder / "README.md"))
    assert_resolve(folder / "index.html", html_links(folder / "index.html"))


def test_the_committed_boards_link_each_row_to_its_files():
    root = leaderboard.leaderboard_root()
    lite = html_links(root / "index.html")
    for row in ("scripted-expert-privileged", "cue-blind-expert-privileged"):
        assert f"submissions/{row}.episodes.jsonl" in lite
    act = root / "experiments" / "act-scene2-cpu"
    act_links = html_links(act / "index.html")
    stem = "submissions/act-lerobot-64px-one-cpu-core-fine-tuned-on-this-layout"
    assert f"{stem}.episodes.jsonl" in act_links
    assert [x for x in act_links if x.endswith(".mp4")] == [
        f"{stem}.videos/{n}" for n in ("fail_000.mp4", "fail_003.mp4", "success_002.mp4")
    ]
    assert f"({stem}.videos/)" in (act / "README.md").read_text()


def test_a_board_built_with_root_elsewhere_links_its_looks_and_experiments(tmp_path, capsys):
    """A copy of leaderboard/ (with a look and an experiment board under it), built through
    the CLI with --root: each page links the others, relative to where it is."""
    copy = tmp_path / "copy"
    shutil.copytree(leaderboard.leaderboard_root(), copy)
    for board in BOARDS:
        assert main(["leaderboard", "build", "--root", str(copy / board)]) == 0
    capsys.readouterr()
    top = html_links(copy / "index.html")
    assert "looks/occlusion/index.html" in top
    assert {"experiments/tiny-cpu/index.html", "experiments/act-scene2-cpu/index.html"} <= set(top)
    assert "looks/occlusion/README.md" in md_links(copy / "README.md")
    for board in BOARDS[1:]:
        page = copy / board / "index.html"
        assert "../../index.html" in html_links(page)
        assert "the board it belongs to (copy)" in page.read_text()  # not the official one
        assert "../../README.md" in md_links(copy / board / "README.md")
    for board in BOARDS:
        assert_resolve(copy / board / "index.html", html_links(copy / board / "index.html"))
        assert_resolve(copy / board / "README.md", md_links(copy / board / "README.md"))
    # the copy's pages are the committed ones but for the back link's words
    for board in BOARDS:
        for name in ("README.md", "index.html"):
            mine = (copy / board / name).read_text()
            theirs = (leaderboard.leaderboard_root() / board / name).read_text()
            assert mine.replace("the board it belongs to (copy)", "the official leaderboard") \
                == theirs, (board, name)  # fmt: skip


def test_a_board_outside_any_other_links_no_board(tmp_path):
    root = tmp_path / "alone"
    leaderboard.add(fake_run(tmp_path / "a"), name="A", root=root, episodes=5)
    md, page = leaderboard.build(root)
    assert "index.html" not in " ".join(html_links(page))
    assert "README.md" not in " ".join(md_links(md))
    # a look or experiment folder without a board in it is not linked either
    (root / "experiments" / "empty").mkdir(parents=True)
    md, page = leaderboard.build(root)
    assert "experiments/" not in page.read_text() and "experiments/" not in md.read_text()


# -- charts: every label and legend entry lies inside the picture -------------------------


def drawn_boxes(svg: str) -> list[tuple[str, float, float, float, float]]:
    """``(text, x0, y0, x1, y1)`` of each text of one of our charts, from the same font
    measure (DejaVu Sans), turned as its ``transform`` says."""
    boxes = []
    pattern = (r"<text x='([\d.]+)' y='([\d.]+)' font-size='10'(?: text-anchor='(\w+)')?"
               r"(?: transform='rotate\(-(\d+) [\d.]+ [\d.]+\)')?>([^<]*)</text>")  # fmt: skip
    for x, y, anchor, turn, text in re.findall(pattern, svg):
        x, y, w = float(x), float(y), text_width(text)
        start = {"end": -w, "middle": -w / 2}.get(anchor, 0.0)
        up, down = 10 * 0.76, 10 * 0.24  # ascent and descent of a 10 px face
        corners = [(start, -up), (start + w, -up), (start, down), (start + w, down)]
        a = math.radians(float(turn or 0))
        pts = [(x + u * math.cos(a) + v * math.sin(a), y - u * math.sin(a) + v * math.cos(a))
               for u, v in corners]  # fmt: skip
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        boxes.append((text, min(xs), min(ys), max(xs), max(ys)))
    return boxes


def size(svg: str) -> tuple[int, int]:
    w, h = re.match(r"<svg [^>]*width='(\d+)' height='(\d+)'", svg).groups()
    return int(w), int(h)


@pytest.mark.parametrize("tasks", [TASKS, tuple(catalog.task_files("occlusion"))])
def test_chart_labels_and_a_long_legend_are_drawn_inside_the_picture(tasks):
    names = [f"Policy number {i} with a long descriptive name (privileged)" for i in range(7)]
    subs = [{"name": n, "tasks": {t: {"success_rate": 0.5, "ci95": [0.3, 0.7]} for t in tasks}}
            for n in names]  # fmt: skip
    svg = svg_bars(subs, list(tasks))
    width, height = size(svg)
    boxes = drawn_boxes(svg)
    assert sorted(b[0] for b in boxes) == sorted([*names, *tasks, "0", "25", "50", "75", "100"])
    for text, x0, y0, x1, y1 in boxes:
        assert 0 <= x0 and x1 <= width and 0 <= y0 and y1 <= height, (text, (x0, x1), width)
    legend = sorted((b for b in boxes if b[0] in names), key=lambda b: (b[2], b[1]))
    for a, b in pairwise(legend):  # entries on one line do not run into each other
        assert a[2] != b[2] or a[3] + 10 <= b[1], (a, b)
    labels = [b for b in boxes if b[0] in tasks]
    slanted = tasks[0].startswith("occlusion/")  # LIBERO's names do not fit side by side
    assert (f"rotate(-{SLANT} " in svg) == slanted
    anchors = [float(x) for x in re.findall(r"<text x='([\d.]+)'[^>]*rotate", svg)]
    for a, b in pairwise(labels):
        assert a[3] <= b[1] or slanted, (a, b)  # upright: side by side
    for a, b in pairwise(anchors):  # slanted: parallel lines a line's height apart
        assert (b - a) * math.sin(math.radians(SLANT)) >= 12


def test_a_name_wider_than_the_chart_widens_it_instead_of_being_cut():
    name = "x" * 200
    svg = svg_bars([{"name": name, "tasks": {}}], list(TASKS))
    width, _ = size(svg)
    (box,) = [b for b in drawn_boxes(svg) if b[0] == name]
    assert width > 760 and box[3] <= width


def test_a_one_task_pictures_title_and_labels_are_not_cut(tmp_path):
    """``success.png`` of a run of one task with a long name: nothing drawn touches the
    picture's edge (a cut title or tick label would)."""
    import matplotlib.image

    from occbench.eval.summary import bar_chart

    task = "out/first_success/oldtask/scene2_bowl.bddl"
    summary = {"policy": "lerobot", "average": 0.7,
               "tasks": {task: {"success_rate": 0.7, "ci95": [0.56, 0.81], "episodes": 50}}}
    image = matplotlib.image.imread(bar_chart(summary, tmp_path / "s.png"))[..., :3]
    frame = [image[:4], image[-4:], image[:, :4], image[:, -4:]]
    assert all((edge > 0.99).all() for edge in frame)  # white all round
    assert (image < 0.5).any()  # and something is drawn
