"""The leaderboard: validated run summaries in, a Markdown table and an HTML page out.

``add`` accepts a run only if it is complete (every planned episode recorded), was
made on the suite's current task files (sha256) and models, and under the suite's
protocol (episodes per task, warm-up, max steps); anything else is refused with
the reason. ``build`` renders every stored submission with its intervals and the
manifest behind it.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Any

from occbench import catalog
from occbench.errors import OccbenchError
from occbench.eval.runner import RUN_FILE, read_records
from occbench.protocol import WARMUP_STEPS

PROTOCOL_EPISODES = 50
BOARD_FILE = "board.json"


class SubmissionError(OccbenchError, ValueError):
    """A run the leaderboard refuses, with the reason."""


def leaderboard_root() -> Path:
    """``leaderboard/`` of the source tree."""
    return Path(__file__).resolve().parents[2] / "leaderboard"


def board_episodes(root: Path | None = None, episodes: int | None = None) -> int:
    """Episodes per task of a board: the official one's 50, or what its ``board.json`` says.

    A board other than the official one (an experiment's) may be made with another
    count (``episodes``); it is recorded at the first ``add`` and holds from then on.
    """
    root = root or leaderboard_root()
    path = root / BOARD_FILE
    if path.is_file():
        fixed = int(json.loads(path.read_text())["episodes"])
        if episodes is not None and episodes != fixed:
            raise SubmissionError(f"{root} is a board of {fixed} episodes per task, not {episodes}")
        return fixed
    if episodes is not None and episodes != PROTOCOL_EPISODES:
        if root.resolve() == leaderboard_root().resolve():
            raise SubmissionError(f"the official board's protocol is {PROTOCOL_EPISODES} episodes")
        root.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"episodes": episodes}) + "\n")
        return episodes
    return PROTOCOL_EPISODES


def validate(
    run_dir: str | Path, suite: str = "occlusion", episodes: int = PROTOCOL_EPISODES
) -> dict[str, Any]:
    """The run's summary if it may enter the leaderboard; SubmissionError otherwise."""
    run_dir = Path(run_dir)
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
        settings = json.loads((run_dir / RUN_FILE).read_text())["settings"]
    except (OSError, json.JSONDecodeError, KeyError) as exc:
        raise SubmissionError(f"{run_dir}: not a finished occbench run ({exc})") from None
    tasks = list(catalog.task_files(suite))
    if sorted(summary["tasks"]) != sorted(tasks):
        raise SubmissionError(
            f"{run_dir}: the run covers {sorted(summary['tasks'])}, the {suite} suite is {tasks}"
        )
    manifest = summary["manifest"]
    protocol = manifest.get("protocol", {})
    if settings["episodes"] != episodes:
        raise SubmissionError(
            f"{run_dir}: {settings['episodes']} episodes per task; the protocol is {episodes}"
        )
    if protocol.get("warmup_steps") != WARMUP_STEPS:
        raise SubmissionError(
            f"{run_dir}: warm-up {protocol.get('warmup_steps')}, protocol {WARMUP_STEPS}"
        )
    records = read_records(run_dir)
    for task in tasks:
        info = catalog.task_info(task)
        if manifest["task_sha256"].get(task) != info.problem.sha256:
            raise SubmissionError(
                f"{run_dir}: task {task} was scored on file sha256 "
                f"{str(manifest['task_sha256'].get(task))[:12]}, "
                f"the suite's is {info.problem.sha256[:12]}"
            )
        if settings["max_steps"].get(task) != info.max_steps:
            raise SubmissionError(
                f"{run_dir}: {task} ran with max_steps {settings['max_steps'].get(task)}, "
                f"the suite's is {info.max_steps}"
            )
        done = {r.episode for r in records if r.task == task}
        if done != set(range(episodes)):
            missing = sorted(set(range(episodes)) - done)
            raise SubmissionError(
                f"{run_dir}: {task} is incomplete: episodes {missing[:5]}... missing; "
                f"finish it with `occbench score ... --resume --out {run_dir}`"
            )
    return summary


def add(
    run_dir: str | Path,
    name: str | None = None,
    root: Path | None = None,
    episodes: int | None = None,
) -> Path:
    """Validate a run and store its summary as a submission (``episodes``: see board_episodes)."""
    root = root or leaderboard_root()
    summary = validate(run_dir, episodes=board_episodes(root, episodes))
    sub = root / "submissions"
    sub.mkdir(parents=True, exist_ok=True)
    label = name or summary["policy"]
    slug = re.sub(r"[^a-z0-9_.-]+", "-", label.lower()).strip("-")
    path = sub / f"{slug}.json"
    path.write_text(json.dumps({"name": label, **summary}, indent=2, default=str) + "\n")
    return path


def submissions(root: Path | None = None) -> list[dict[str, Any]]:
    """Every stored submission, best average first."""
    root = root or leaderboard_root()
    subs = [json.loads(p.read_text()) for p in sorted((root / "submissions").glob("*.json"))]
    return sorted(subs, key=lambda s: -s["average"])


def _cell(task: dict[str, Any]) -> str:
    lo, hi = task["ci95"]
    return f"{100 * task['success_rate']:.1f} [{100 * lo:.0f}-{100 * hi:.0f}]"


def markdown(
    subs: list[dict[str, Any]], tasks: list[str], episodes: int = PROTOCOL_EPISODES
) -> str:
    """The leaderboard table in Markdown, with each row's manifest below it."""
    lines = [
        "# occbench leaderboard: occlusion suite",
        "",
        f"Success rate (%) over {episodes} fixed init states per task, with 95% Wilson "
        "intervals. Built by `occbench leaderboard build`; add a run with "
        "`occbench leaderboard add RUN_DIR`.",
        "",
        "| Policy | " + " | ".join(tasks) + " | Avg. |",
        "|---|" + "---:|" * (len(tasks) + 1),
    ]
    for s in subs:
        cells = [_cell(s["tasks"][t]) for t in tasks]
        lines.append(f"| {s['name']} | " + " | ".join(cells) + f" | {100 * s['average']:.1f} |")
    lines.append("")
    for s in subs:
        m = s["manifest"]
        lines.append(f"<details><summary>{s['name']}: manifest</summary>\n")
        lines.append("```json")
        lines.append(json.dumps(m, indent=2, default=str))
        lines.append("```\n</details>\n")
    return "\n".join(lines)


def html_page(
    subs: list[dict[str, Any]], tasks: list[str], episodes: int = PROTOCOL_EPISODES
) -> str:
    """The same table as a standalone HTML page."""
    esc = html.escape
    head = "".join(f"<th>{esc(t)}</th>" for t in tasks)
    rows = []
    for s in subs:
        cells = "".join(f"<td>{esc(_cell(s['tasks'][t]))}</td>" for t in tasks)
        manifest = esc(json.dumps(s["manifest"], indent=2, default=str))
        rows.append(
            f"<tr><td>{esc(s['name'])}</td>{cells}<td><b>{100 * s['average']:.1f}</b></td></tr>"
            f"<tr><td colspan='{len(tasks) + 2}'><details><summary>manifest</summary>"
            f"<pre>{manifest}</pre></details></td></tr>"
        )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>occbench leaderboard</title>"
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
        "td:first-child{text-align:left}"
        "pre{text-align:left;font-size:11px}</style></head><body>"
        "<h1>occbench leaderboard: occlusion suite</h1>"
        f"<p>Success rate (%) over {episodes} "
        "fixed init states per task, 95% Wilson intervals in brackets.</p>"
        f"<table><tr><th>Policy</th>{head}<th>Avg.</th></tr>{''.join(rows)}</table></body></html>\n"
    )


def build(root: Path | None = None, suite: str = "occlusion") -> tuple[Path, Path]:
    """Write ``README.md`` and ``index.html`` from the stored submissions."""
    root = root or leaderboard_root()
    tasks = list(catalog.task_files(suite))
    subs = submissions(root)
    md, page = root / "README.md", root / "index.html"
    episodes = board_episodes(root)
    md.write_text(markdown(subs, tasks, episodes) + "\n")
    page.write_text(html_page(subs, tasks, episodes))
    return md, page
