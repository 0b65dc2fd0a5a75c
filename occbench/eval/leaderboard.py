"""The leaderboard: validated run summaries in, a Markdown table and an HTML page out.

``add`` accepts a run only if it is complete (every planned episode recorded), was
made on the suite's current task files (sha256) and models, and under the suite's
protocol (episodes per task, warm-up, max steps); anything else is refused with
the reason. ``build`` renders every stored submission with its intervals and the
manifest behind it.

Looks are kept apart, a board per look: ``leaderboard/`` ranks ``occlusion-lite`` (the
built-in objects; bare task ids), ``leaderboard/looks/<suite>/`` another look
(``looks/occlusion/``: LIBERO's world), its ``board.json`` naming the suite. ``add``
without a root files a run on the board of its tasks' suite; a board refuses a run of
another look (its task ids, and under them its models, are not the board's).
"""

from __future__ import annotations

import html
import json
import re
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occbench import catalog
from occbench.atomic import write_atomic
from occbench.eval import history, integrity
from occbench.eval.board_files import (
    BOARD_FILE,
    LOOKS_DIR,
    ROW_EPISODES,
    ROW_VIDEOS,
    RowFiles,
    board_above,
    experiments_below,
    href,
    looks_below,
    row_files,
)
from occbench.eval.chart import svg_bars
from occbench.eval.integrity import SubmissionError, read_records
from occbench.eval.runner import EPISODES_FILE, RUN_FILE
from occbench.eval.summary import rate_cell, sections, summarize
from occbench.protocol import CONTROL_HZ, SEED, WARMUP_STEPS

PROTOCOL_EPISODES = 50
DEFAULT_SUITE = "occlusion-lite"
"""The suite (look) the official board ranks."""
NOTES_FILE = "run.md"
"""A board's own notes (how its runs were made), appended to its ``README.md`` by ``build``."""
ROW_FILE = "_file"
"""The key under which ``submissions`` hands on each row's own ``.json`` (not stored)."""


@dataclass(frozen=True)
class AddConfig:
    """``occbench leaderboard add``: a validated run becomes a row, then the pages are built.

    Attributes:
        run_dir: the run folder (``occbench score --out``).
        name: the row's label (default: the policy name).
        root: another board's folder (default: the official board of the run's suite).
        episodes: episodes per task of a new board under --root (the official board's is
            50).
        replace: replace the row of the same name.
    """

    run_dir: Path = field(metadata={"positional": True, "metavar": "RUN_DIR"})
    name: str | None = None
    root: Path | None = None
    episodes: int | None = None
    replace: bool = False


@dataclass(frozen=True)
class BuildConfig:
    """``occbench leaderboard build``: the Markdown board and the HTML page from the rows.

    Attributes:
        root: another board's folder (default: the official leaderboard/).
    """

    root: Path | None = None


def leaderboard_root() -> Path:
    """``leaderboard/`` of the source tree."""
    return Path(__file__).resolve().parents[2] / "leaderboard"


def look_root(suite: str) -> Path:
    """The board of a suite: ``leaderboard/`` for occlusion-lite, ``leaderboard/looks/<suite>/``."""
    if suite == DEFAULT_SUITE:
        return leaderboard_root()
    return leaderboard_root() / LOOKS_DIR / suite


def board_seed(root: Path | None = None) -> int | None:
    """The seed a board requires: the protocol's on the official board and its looks, any
    seed (None) on another board (an experiment's)."""
    here = (root or leaderboard_root()).resolve()
    official = leaderboard_root().resolve()
    return SEED if here == official or here.parent == official / LOOKS_DIR else None


def board_doc(root: Path | None = None) -> dict[str, Any]:
    """A board's ``board.json`` (``{}`` without one), refused in one line if malformed:
    ``episodes`` a whole number in range, ``suite`` a name, ``tasks`` a list of task ids."""
    path = (root or leaderboard_root()) / BOARD_FILE
    if not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SubmissionError(f"{path} is not readable JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise SubmissionError(f"{path} is not a JSON object")
    if "episodes" in doc:
        check_episodes(doc["episodes"], f"{path}: episodes")
    if doc.get("suite") is not None and not isinstance(doc["suite"], str):
        raise SubmissionError(f"{path}: suite is {doc['suite']!r}, not a suite's name")
    tasks = doc.get("tasks")
    if tasks is not None and not (isinstance(tasks, list) and
                                  all(isinstance(t, str) for t in tasks)):  # fmt: skip
        raise SubmissionError(f"{path}: tasks is {tasks!r}, not a list of task ids")
    return doc


def check_episodes(episodes: object, what: str = "--episodes") -> int:
    """Episodes per task of a board: a whole number from 1 to the most a run may have."""
    from occbench.eval.score import MAX_EPISODES

    if not isinstance(episodes, int) or isinstance(episodes, bool) or not (
        1 <= episodes <= MAX_EPISODES
    ):
        raise SubmissionError(
            f"{what} is {episodes!r}; episodes per task are a whole number from 1 to "
            f"{MAX_EPISODES}"
        )
    return episodes


def board_suite(root: Path | None = None) -> str:
    """The suite a board ranks: its ``board.json``'s ``suite``, a look board's folder name,
    else occlusion-lite."""
    root = root or leaderboard_root()
    named = board_doc(root).get("suite")
    if named:
        return str(named)
    if root.resolve().parent == (leaderboard_root() / LOOKS_DIR).resolve():
        return root.name
    return DEFAULT_SUITE


def run_suite(run_dir: str | Path) -> str:
    """The suite of a run's tasks (``occlusion`` for ``occlusion/<stem>``); the default if
    they are of several suites or of none (the board then refuses the run in words)."""
    try:
        run = json.loads((Path(run_dir) / RUN_FILE).read_text())
        tasks = run["settings"]["tasks"]
    except (OSError, ValueError, KeyError, TypeError):
        return DEFAULT_SUITE  # validate() says what is wrong with the folder
    names = set()
    for task in tasks if isinstance(tasks, list) else ():
        found = catalog.find_task(str(task)) if isinstance(task, str) else None
        names.add(found[0].name if found is not None else None)
    return names.pop() if len(names) == 1 and None not in names else DEFAULT_SUITE


def board_episodes(root: Path | None = None, episodes: int | None = None) -> int:
    """Episodes per task of a board: the official one's 50, or what its ``board.json`` says.

    A board other than the official one (an experiment's) may be made with another
    count (``episodes``); ``add`` records it at the first row, and it holds from then on.
    """
    root = root or leaderboard_root()
    if episodes is not None:
        check_episodes(episodes)
    doc = board_doc(root)
    if "episodes" in doc:
        fixed = doc["episodes"]
        if episodes is not None and episodes != fixed:
            raise SubmissionError(f"{root} is a board of {fixed} episodes per task, not {episodes}")
        return int(fixed)
    if episodes is not None and episodes != PROTOCOL_EPISODES:
        if root.resolve() == leaderboard_root().resolve():
            raise SubmissionError(f"the official board's protocol is {PROTOCOL_EPISODES} episodes")
        return episodes
    return PROTOCOL_EPISODES


def _object(value: Any) -> dict[str, Any]:
    """``value`` if it is a JSON object, else an empty one (its keys then read as missing)."""
    return value if isinstance(value, dict) else {}


def _same(a: Any, b: Any) -> bool:
    """Equal numbers (floats to 1e-9) or equal values."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        try:
            return abs(float(a) - float(b)) <= 1e-9
        except OverflowError:  # a 400-digit integer
            return False
    return a == b


RECOMPUTED = ("episodes", "successes", "success_rate", "ci95", "errors")
"""The keys of a task's summary that its records decide."""


def _differs(fresh: dict[str, Any], claimed: dict[str, Any], tasks: list[str]) -> tuple | None:
    """``(task, key, claimed, recomputed)`` of the first number that disagrees (task None:
    the average), or None."""
    cells = _object(claimed.get("tasks"))
    for task in tasks:
        for key in RECOMPUTED:
            mine, theirs = fresh["tasks"][task][key], _object(cells.get(task)).get(key)
            if not _same(mine, theirs):
                return task, key, theirs, mine
    if not _same(fresh["average"], claimed.get("average")):
        return None, "average", claimed.get("average"), fresh["average"]
    return None


def recompute(run_dir: Path, summary: dict[str, Any], tasks: list[str]) -> dict[str, Any]:
    """The run's summary recomputed from its ``episodes.jsonl``; refuses one that disagrees."""
    records = read_records(run_dir)
    fresh = summarize(records, summary.get("policy", "?"), tasks, summary.get("manifest", {}))
    found = _differs(fresh, summary, tasks)
    if found and found[0] is not None:
        task, key, theirs, mine = found
        raise SubmissionError(
            f"{run_dir}: summary.json says {task} {key} = {theirs}, but its "
            f"episodes.jsonl gives {mine}: the summary was not made from these episodes"
        )
    if found:
        raise SubmissionError(
            f"{run_dir}: summary.json's average {found[2]} is not the episodes' {found[3]}"
        )
    return fresh


def board_tasks(root: Path | None = None, suite: str | None = None) -> list[str]:
    """The tasks a board ranks: the suite's (default: the board's), or the subset its
    ``board.json`` names."""
    root = root or leaderboard_root()
    suite = suite or board_suite(root)
    tasks = list(catalog.task_files(suite))
    chosen = board_doc(root).get("tasks")
    if chosen:
        unknown = [x for x in chosen if x not in tasks]
        if unknown:
            raise SubmissionError(
                f"{root / BOARD_FILE}: tasks {unknown} are not in the {suite} suite"
            )
        return list(chosen)
    return tasks


def validate(
    run_dir: str | Path,
    suite: str = DEFAULT_SUITE,
    episodes: int = PROTOCOL_EPISODES,
    tasks: list[str] | None = None,
    seed: int | None = SEED,
) -> dict[str, Any]:
    """The run's summary, recomputed from its episodes, if it may enter the leaderboard.

    Refused (``SubmissionError``): a folder that is not a finished run; another task
    set; another episode count, warm-up or control rate; a seed other than ``seed``
    (None: any); a task file, model or init-state file other than the suite's; other
    max steps; missing episodes; a ``run.json`` or records that disagree among
    themselves (``integrity``); and a ``summary.json`` that its ``episodes.jsonl``
    does not reproduce.
    """
    from occbench.eval.score import model_hash

    run_dir = Path(run_dir)
    unfinished = f"{run_dir}: not a finished occbench run (no {{}})"
    summary = integrity.read_json_object(
        run_dir / "summary.json", str(run_dir), unfinished.format("summary.json")
    )
    run = integrity.read_json_object(run_dir / RUN_FILE, str(run_dir), unfinished.format(RUN_FILE))
    settings, manifest = run.get("settings"), run.get("manifest")
    if not isinstance(settings, dict) or not isinstance(manifest, dict) or not manifest:
        raise SubmissionError(f"{run_dir}: {RUN_FILE} has no settings or no manifest")
    if summary.get("manifest") != manifest:
        raise SubmissionError(f"{run_dir}: summary.json's manifest is not the run's ({RUN_FILE})")
    if summary.get("policy") != settings.get("policy"):
        raise SubmissionError(
            f"{run_dir}: summary.json's policy {summary.get('policy')!r} is not the run's "
            f"{settings.get('policy')!r} ({RUN_FILE})"
        )
    tasks = list(tasks or catalog.task_files(suite))
    ran = settings.get("tasks", [])
    if not isinstance(ran, list) or not all(isinstance(t, str) for t in ran):
        raise SubmissionError(f"{run_dir}: {RUN_FILE}'s settings list no tasks ({ran!r})")
    claimed = summary.get("tasks", {})
    if not isinstance(claimed, dict):
        raise SubmissionError(f"{run_dir}: summary.json's tasks is not an object of tasks")
    for task, entry in claimed.items():
        if not isinstance(entry, dict):
            raise SubmissionError(
                f"{run_dir}: summary.json's entry for {task} is {entry!r}, not an object"
            )
    if sorted(ran) != sorted(tasks) or sorted(claimed) != sorted(tasks):
        raise SubmissionError(
            f"{run_dir}: the run covers {sorted(ran)}, the {suite} suite is {tasks}"
        )
    protocol = _object(manifest.get("protocol"))
    if settings.get("episodes") != episodes:
        raise SubmissionError(
            f"{run_dir}: {settings.get('episodes')} episodes per task; the protocol is {episodes}"
        )
    if protocol.get("warmup_steps") != WARMUP_STEPS:
        raise SubmissionError(
            f"{run_dir}: warm-up {protocol.get('warmup_steps')}, protocol {WARMUP_STEPS}"
        )
    if protocol.get("control_hz") != CONTROL_HZ:
        raise SubmissionError(
            f"{run_dir}: control rate {protocol.get('control_hz')} Hz, protocol {CONTROL_HZ} Hz"
        )
    if seed is not None and settings.get("seed") != seed:
        raise SubmissionError(
            f"{run_dir}: scored with --seed {settings.get('seed')}; this board's protocol "
            f"seed is {seed}"
        )
    records = read_records(run_dir)
    files, models, states = (_object(manifest.get(k)) for k in
                             ("task_sha256", "model_hash", "init_state_sha256"))  # fmt: skip
    steps = _object(settings.get("max_steps"))
    for task in tasks:
        info = catalog.task_info(task)
        if files.get(task) != info.problem.sha256:
            raise SubmissionError(
                f"{run_dir}: task {task} was scored on file sha256 {str(files.get(task))[:12]}, "
                f"the suite's is {info.problem.sha256[:12]}"
            )
        want = model_hash(task)
        if models.get(task) != want:
            raise SubmissionError(
                f"{run_dir}: task {task} was scored on model {str(models.get(task))[:12]}, "
                f"the suite's is {want[:12]}"
            )
        want = catalog.init_state_sha256(task)
        if states.get(task) != want:
            raise SubmissionError(
                f"{run_dir}: task {task} was scored from init states "
                f"{str(states.get(task))[:12]}, the suite's are {str(want)[:12]}"
            )
        if steps.get(task) != info.max_steps:
            raise SubmissionError(
                f"{run_dir}: {task} ran with max_steps {steps.get(task)}, "
                f"the suite's is {info.max_steps}"
            )
    integrity.check_settings(run_dir, settings, manifest)
    integrity.check_policy(run_dir, manifest)
    integrity.check_isolation(run_dir, manifest)
    integrity.check_records(run_dir, records, settings, tasks)
    for task in tasks:
        done = {r.episode for r in records if r.task == task}
        if done != set(range(episodes)):
            missing = sorted(set(range(episodes)) - done)
            raise SubmissionError(
                f"{run_dir}: {task} is incomplete: episodes {missing[:5]}... missing; "
                f"finish it with `occbench score ... --resume --out {run_dir}`"
            )
    return recompute(run_dir, summary, tasks)


MAX_NAME = 200
"""Characters a row name may have."""
_NOT_TEXT = ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")
"""Unicode categories a row name may not hold: controls and line breaks (which could forge
a row), and invisible format characters (zero-width spaces, bidi overrides: a name that
looks like another row's), surrogates, private use and unassigned code points."""


def check_name(name: str, flag: str = "--name") -> str:
    """A row name as given, or refused: empty, over ``MAX_NAME`` characters, or not one
    line of visible text (``_NOT_TEXT``)."""
    if not name.strip():
        raise SubmissionError(f"{flag}: a row name cannot be empty")
    if len(name) > MAX_NAME:
        raise SubmissionError(
            f"{flag} is {len(name)} characters long; a row name has at most {MAX_NAME}"
        )
    for char in name:
        if unicodedata.category(char) in _NOT_TEXT:
            raise SubmissionError(
                f"{flag} {name[:40]!r} holds the control character {char!r}: a row name is "
                "one line of text"
            )
    return name


_MD_SPECIAL = re.compile(r"([\\|`*~\[\]])")
"""What Markdown would read in a cell's text: pipes (a new cell), links and images
(brackets), code spans and emphasis. An underscore inside a word (``two_camera``) is text."""


def md_text(text: str) -> str:
    """Text for a Markdown table cell: HTML escaped, Markdown's specials backslash-escaped
    (``_MD_SPECIAL``), one line."""
    one_line = " ".join(str(text).split())
    return _MD_SPECIAL.sub(r"\\\1", html.escape(one_line, quote=False))


def html_text(text: str) -> str:
    """Text inside a Markdown HTML block (``<details>``): HTML escaped, one line (Markdown
    is not read there, so its escapes would show)."""
    return html.escape(" ".join(str(text).split()), quote=False)


def slug(label: str) -> str:
    """A row's file name stem."""
    return re.sub(r"[^a-z0-9_.-]+", "-", label.lower()).strip("-") or "run"


def add(
    run_dir: str | Path,
    name: str | None = None,
    root: Path | None = None,
    episodes: int | None = None,
    replace: bool = False,
) -> Path:
    """Validate a run and store it as a row (``episodes``: see board_episodes).

    The row keeps the recomputed summary and a copy of the episodes it came from. A
    row of the same name is only replaced with ``replace``. Without ``root``, the run
    goes to the board of its tasks' suite (``look_root``).
    """
    if name:
        check_name(name)
    new_board: dict[str, Any] = {}  # board.json of a new board, written with its first row
    if root is None:
        suite = run_suite(run_dir)
        root = look_root(suite)
        if suite != DEFAULT_SUITE and not (root / BOARD_FILE).is_file():
            new_board = {"episodes": PROTOCOL_EPISODES, "suite": suite}
    suite = board_suite(root)
    count = board_episodes(root, episodes)
    if not (root / BOARD_FILE).is_file() and count != PROTOCOL_EPISODES:
        new_board = {"episodes": count}
    summary = validate(
        run_dir, suite, episodes=count, tasks=board_tasks(root, suite), seed=board_seed(root)
    )
    sub = root / "submissions"
    label = name or check_name(str(summary["policy"]), "the policy name (the default --name)")
    path = sub / f"{slug(label)}.json"
    if path.exists() and not replace:
        raise SubmissionError(
            f"{path}: the board already has a row named {label!r}; pass --replace to replace "
            "it, or --name for another row"
        )
    summary["privileged"] = bool(summary["manifest"].get("policy", {}).get("privileged", False))
    if new_board:
        write_atomic(root / BOARD_FILE, json.dumps(new_board) + "\n")
    _keep_videos(Path(run_dir), path.with_name(path.stem + ROW_VIDEOS))
    write_atomic(path.with_name(path.stem + ROW_EPISODES),
                 (Path(run_dir) / EPISODES_FILE).read_bytes())  # fmt: skip
    write_atomic(path, json.dumps({"name": label, **summary}, indent=2, default=str) + "\n")
    return path


def _keep_videos(run_dir: Path, dest: Path) -> None:
    """The run's score videos (``videos/*.mp4``, from ``score --video``) copied to the row's
    ``dest`` folder, in place of the ones a replaced row kept (none: the folder is removed)."""
    import shutil

    clips = sorted((run_dir / "videos").glob("*.mp4"))
    part = dest.with_name(f".{dest.name}.part")
    if part.exists():
        shutil.rmtree(part)
    if clips:
        part.mkdir(parents=True)
        for clip in clips:
            shutil.copyfile(clip, part / clip.name)
    if dest.exists():
        shutil.rmtree(dest)
    if clips:
        part.rename(dest)  # the row's videos appear all at once


def submissions(root: Path | None = None, tasks: list[str] | None = None) -> list[dict[str, Any]]:
    """Every stored submission, best average first; refuses one that cannot be shown.

    Each must be a row ``add`` wrote: a name, an average, the manifest, and for each of
    ``tasks`` (default: the board's) a rate with its interval. Each row carries its own
    file's path under ``ROW_FILE`` (what its links are found beside).
    """
    root = root or leaderboard_root()
    tasks = board_tasks(root) if tasks is None else tasks
    folder = root / "submissions"
    paths = sorted(folder.glob("*.json")) if folder.is_dir() else []
    official = board_seed(root) is not None
    subs = [_check_row_episodes(p, _read_row(p, tasks), tasks, official) for p in paths]
    for sub, p in zip(subs, paths, strict=True):
        sub[ROW_FILE] = p
    return sorted(subs, key=lambda s: -s["average"])



def _check_row_episodes(
    path: Path, row: dict[str, Any], tasks: list[str], official: bool
) -> dict[str, Any]:
    """The row, refused if its numbers are not what its stored episodes give (it was edited
    after ``add``), or, on an official board, if it keeps no episodes to recompute from."""
    copy = path.with_name(path.stem + ROW_EPISODES)
    if not copy.is_file():
        if official:
            raise SubmissionError(
                f"{path}: the row keeps no episodes ({copy.name}); an official board shows "
                "only rows recomputed from their episodes"
            )
        return row  # an experiment board's rows from before add kept a copy
    records = integrity.read_record_file(copy, str(copy))
    found = _differs(summarize(records, str(row.get("policy")), tasks, {}), row, tasks)
    if found:
        task, key, theirs, mine = found
        what = f"{task} {key}" if task else key
        raise SubmissionError(
            f"{path}: {what} is {theirs}, but its episodes ({copy.name}) give {mine}: the row "
            "was edited after it was added"
        )
    return row


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value <= 1


def _read_row(path: Path, tasks: list[str]) -> dict[str, Any]:
    try:
        row = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SubmissionError(f"{path}: not a readable row ({exc})") from None
    if not isinstance(row, dict):
        raise SubmissionError(f"{path}: not a row (a JSON object)")
    if not isinstance(row.get("name"), str):
        raise SubmissionError(f"{path}: the row has no name")
    check_name(row["name"], f"{path}: name")
    if not _number(row.get("average")):
        raise SubmissionError(f"{path}: average is {row.get('average')!r}, not a rate in [0, 1]")
    if not isinstance(row.get("manifest"), dict) or not isinstance(row.get("tasks"), dict):
        raise SubmissionError(f"{path}: the row has no manifest or no tasks")
    for task in tasks:
        cell = row["tasks"].get(task)
        ci = cell.get("ci95") if isinstance(cell, dict) else None
        if not (
            isinstance(cell, dict)
            and _number(cell.get("success_rate"))
            and isinstance(ci, list)
            and len(ci) == 2
            and all(_number(x) for x in ci)
        ):
            raise SubmissionError(f"{path}: {task} has no success rate and 95% interval")
    return row


def markdown(
    subs: list[dict[str, Any]],
    tasks: list[str],
    episodes: int = PROTOCOL_EPISODES,
    suite: str = DEFAULT_SUITE,
    label: str = "",
    root: Path | None = None,
) -> str:
    """The leaderboard tables in Markdown (vision, then privileged), each row's manifest below;
    ``label`` (``history.note``) is shown in bold under the title when set. Links (each row's
    episodes and videos, the other boards) are relative to ``root``, the board's folder."""
    root = root or leaderboard_root()
    lines = [
        f"# occbench leaderboard: {suite} suite",
        "",
        f"Success rate (%) over {episodes} fixed init states per task, with 95% Wilson "
        "intervals. Built by `occbench leaderboard build`; add a run with "
        "`occbench leaderboard add RUN_DIR`. Every row is recomputed from its episodes.",
    ]
    lines += md_board_links(root)
    if label:
        lines += ["", f"**{md_text(label)}**"]
    for title, note, rows in sections(subs):
        lines += ["", f"## {title}", ""]
        if note:
            lines += [note, ""]
        lines += [
            "| Policy | " + " | ".join(md_text(t) for t in tasks) + " | Avg. | Files |",
            "|---|" + "---:|" * (len(tasks) + 1) + "---|",
        ]
        for s in rows:
            cells = [rate_cell(s["tasks"][t]) for t in tasks]
            files = md_row_links(_row_files(root, s))
            row = [md_text(s["name"]), *cells, f"{100 * s['average']:.1f}", files]
            lines.append("| " + " | ".join(row) + " |")
    lines.append("")
    for s in subs:
        m = s["manifest"]
        lines.append(f"<details><summary>{html_text(s['name'])}: manifest</summary>\n")
        lines.append("```json")
        lines.append(json.dumps(m, indent=2, default=str))
        lines.append("```\n</details>\n")
    return "\n".join(lines)


def _row_files(root: Path, sub: dict[str, Any]) -> RowFiles:
    """A row's episodes and videos (none for a row not read from a file)."""
    row = sub.get(ROW_FILE)
    return row_files(root, row) if isinstance(row, Path) else RowFiles(None, None, ())


def md_row_links(files: RowFiles) -> str:
    """A row's files as Markdown links (the videos' folder, which GitHub lists)."""
    links = [f"[episodes]({href(files.episodes)})"] if files.episodes else []
    if files.videos_dir:
        links.append(f"[videos ({len(files.videos)})]({href(files.videos_dir)}/)")
    return ", ".join(links) or "-"


def html_row_links(files: RowFiles) -> str:
    """A row's files as HTML links (each video, folded: a folder has no page of its own)."""
    esc = html.escape
    links = [f"<a href='{esc(href(files.episodes))}'>episodes</a>"] if files.episodes else []
    if files.videos:
        clips = "<br>".join(f"<a href='{esc(href(v))}'>{esc(v.rsplit('/', 1)[-1])}</a>"
                            for v in files.videos)  # fmt: skip
        links.append(f"<details><summary>videos ({len(files.videos)})</summary>{clips}</details>")
    return "".join(links) or "-"


def _linked_boards(root: Path) -> tuple[list[str], list[str], tuple[str, Path] | None]:
    """The looks and experiment boards under ``root`` and the board above it."""
    return looks_below(root), experiments_below(root), board_above(root, leaderboard_root())


def _above_label(above: Path) -> str:
    official = above.resolve() == leaderboard_root().resolve()
    return "the official leaderboard" if official else f"the board it belongs to ({above.name})"


def board_links(root: Path) -> str:
    """Links to the other looks and the experiment boards under the board, and back to the
    board it belongs to (HTML), relative to where it is (``board_files``)."""
    esc = html.escape
    looks, boards, above = _linked_boards(root)
    out = ""
    if looks:
        items = "".join(f"<li><a href='{esc(href(f'{LOOKS_DIR}/{b}/index.html'))}'>{esc(b)}"
                        "</a></li>" for b in looks)  # fmt: skip
        out += f"<h2>Other looks of the suite</h2><ul>{items}</ul>"
    if boards:
        items = "".join(f"<li><a href='{esc(href(f'experiments/{b}/index.html'))}'>{esc(b)}</a>"
                        "</li>" for b in boards)  # fmt: skip
        out += f"<h2>Experiment boards</h2><ul>{items}</ul>"
    if above:
        out += f"<p><a href='{above[0]}/index.html'>&larr; {esc(_above_label(above[1]))}</a></p>"
    return out


def md_board_links(root: Path) -> list[str]:
    """The same links in Markdown, to the boards' ``README.md`` (lines; none without)."""
    looks, boards, above = _linked_boards(root)
    lines = []
    if looks:
        items = ", ".join(f"[{md_text(b)}]({href(f'{LOOKS_DIR}/{b}/README.md')})" for b in looks)
        lines.append(f"Other looks of the suite: {items}.")
    if boards:
        items = ", ".join(f"[{md_text(b)}]({href(f'experiments/{b}/README.md')})" for b in boards)
        lines.append(f"Experiment boards: {items}.")
    if above:
        lines.append(f"[&larr; {md_text(_above_label(above[1]))}]({above[0]}/README.md)")
    return ["", "  \n".join(lines)] if lines else []


def figures(root: Path) -> str:
    """The board's own pictures (loss curves, previews) as an HTML gallery."""
    pngs = sorted(p for p in root.glob("*.png"))
    if not pngs:
        return ""
    items = "".join(f"<figure><img src='{html.escape(p.name)}' alt='{html.escape(p.stem)}'>"
                    f"<figcaption>{html.escape(p.stem.replace('_', ' '))}</figcaption></figure>"
                    for p in pngs)  # fmt: skip
    return f"<h2>Training and data</h2><div class='gallery'>{items}</div>"


def html_page(
    subs: list[dict[str, Any]],
    tasks: list[str],
    episodes: int = PROTOCOL_EPISODES,
    root: Path | None = None,
    suite: str = DEFAULT_SUITE,
    label: str = "",
) -> str:
    """The tables as a standalone HTML page: a chart per section and per row, manifests folded;
    ``label`` (``history.note``) in bold under the title when set."""
    esc = html.escape
    root = root or leaderboard_root()
    head = "".join(f"<th>{esc(t)}</th>" for t in tasks)
    tables = []
    for title, note, subset in sections(subs):
        rows = []
        for s in subset:
            cells = "".join(f"<td>{esc(rate_cell(s['tasks'][t]))}</td>" for t in tasks)
            manifest = esc(json.dumps(s["manifest"], indent=2, default=str))
            rows.append(
                f"<tr><td>{esc(s['name'])}</td>{cells}"
                f"<td><b>{100 * s['average']:.1f}</b></td>"
                f"<td>{svg_bars([s], tasks, width=120, height=36, labels=False)}</td>"
                f"<td class='files'>{html_row_links(_row_files(root, s))}</td></tr>"
                f"<tr><td colspan='{len(tasks) + 4}'><details><summary>manifest</summary>"
                f"<pre>{manifest}</pre></details></td></tr>"
            )
        chart = svg_bars(subset, tasks) if subset else ""
        tables.append(
            f"<h2>{esc(title)}</h2>" + (f"<p>{esc(note)}</p>" if note else "") + chart
            + f"<table><tr><th>Policy</th>{head}<th>Avg.</th><th></th><th>Files</th></tr>"
            + f"{''.join(rows)}</table>"
        )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>occbench leaderboard</title>"
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
        "td:first-child,td.files{text-align:left}.gallery{display:flex;flex-wrap:wrap;gap:12px}"
        "figure{margin:0}figure img{max-width:360px;border:1px solid #ddd}"
        "pre{text-align:left;font-size:11px}</style></head><body>"
        f"<h1>occbench leaderboard: {esc(suite)} suite</h1>"
        f"{board_links(root)}"
        + (f"<p class='history'><b>{esc(label)}</b></p>" if label else "")
        + f"<p>Success rate (%) over {episodes} "
        "fixed init states per task, 95% Wilson intervals in brackets and as whiskers. Every "
        "row is recomputed from its episodes.</p>"
        f"{''.join(tables)}{figures(root)}</body></html>\n"
    )


def build(root: Path | None = None, suite: str | None = None) -> tuple[Path, Path]:
    """Write ``README.md`` and ``index.html`` from the stored submissions (suite: the board's);
    a board's notes (``run.md``) close its ``README.md``."""
    root = root or leaderboard_root()
    if not root.is_dir():
        raise SubmissionError(f"{root}: no such board (a folder that `leaderboard add` made)")
    if not (root / BOARD_FILE).is_file() and not (root / "submissions").is_dir():
        raise SubmissionError(f"{root}: not a board (it has no {BOARD_FILE} and no submissions/)")
    suite = suite or board_suite(root)
    tasks = board_tasks(root, suite)
    subs = submissions(root, tasks)
    md, page = root / "README.md", root / "index.html"
    episodes = board_episodes(root)
    label = history.note(subs, tasks)
    notes = root / NOTES_FILE
    tail = "\n" + notes.read_text() if notes.is_file() else ""
    write_atomic(md, markdown(subs, tasks, episodes, suite, label, root) + "\n" + tail)
    write_atomic(page, html_page(subs, tasks, episodes, root, suite, label))
    return md, page
