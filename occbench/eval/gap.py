"""The occlusion gap: one learner's success on a task with and without the cue in sight.

Per task and look, three scored runs of the same recipe (issue 30):

- ``two``: agent view + wrist on the task;
- ``three``: the same plus the task's best fixed ring view (``suite.json``'s ``best_view``);
- ``twin``: agent view + wrist on the task's unoccluded twin (``tasks/twins/``).

The **occlusion gap** is Twin minus Two-Camera success, the **third view's recovery**
Three- minus Two-Camera. Each difference is tested on the paired episodes (the same
init index in both runs) with the exact McNemar test: of the ``b + c`` pairs whose
outcomes differ, ``b`` favour the first arm; under no difference ``b`` is
Binomial(b + c, 1/2), and the two-sided p value is ``min(1, 2 P[X <= min(b, c)])``.
Success rates carry 95% Wilson intervals (``occbench.eval.summary.wilson``).

Runs are read from their folders (``episodes.jsonl``, ``run.json``); arms whose
init indices differ, or Two/Three runs scored on different task files or init states,
are refused with one line. ``bench/gap.py`` lays runs out as ``run_dir`` says, which is
where ``tools/gap_table.py`` finds them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occbench.eval.errors import GapError
from occbench.eval.summary import wilson

ARMS = ("two", "three", "twin")
ARM_NAMES = {"two": "Two-Camera", "three": "Three-Camera", "twin": "Twin (Two-Camera, unoccluded)"}
COMPARISONS = {"occlusion_gap": ("twin", "two"), "third_view_recovery": ("three", "two")}
"""Name -> (arm, baseline): the difference is arm minus baseline."""


def run_dir(root: Path, look: str, stem: str, arm: str) -> Path:
    """Where ``bench/gap.py`` scores one arm: ``ROOT/<look>/<stem>/<arm>/score``."""
    return Path(root) / look / stem / arm / "score"


@dataclass(frozen=True)
class Arm:
    """One scored run of one task: success per init index, and what it was scored on."""

    run: str
    task: str
    outcomes: dict[int, bool]
    task_sha256: str | None = None
    init_state_sha256: str | None = None

    @property
    def successes(self) -> int:
        """Successful episodes."""
        return sum(self.outcomes.values())

    def rate(self) -> dict[str, Any]:
        """Success, episodes, rate and its 95% Wilson interval."""
        n, k = len(self.outcomes), self.successes
        lo, hi = wilson(k, n)
        return {"successes": k, "episodes": n, "rate": k / n if n else 0.0, "ci95": [lo, hi]}


def read_arm(run: Path) -> Arm:
    """A finished run's outcomes per init index (its one task); refused if it has other."""
    run = Path(run)
    path = run / "episodes.jsonl"
    if not path.is_file():
        raise GapError(f"{run}: no episodes.jsonl (not scored yet?)")
    outcomes: dict[int, bool] = {}
    tasks = set()
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            index, success, task = int(rec["init_index"]), bool(rec["success"]), rec["task"]
        except (ValueError, KeyError, TypeError) as exc:
            raise GapError(f"{path}:{n}: not an episode record ({exc})") from None
        if index in outcomes:
            raise GapError(f"{path}:{n}: init index {index} scored twice")
        outcomes[index] = success
        tasks.add(task)
    if len(tasks) != 1:
        raise GapError(f"{path}: one task per run expected, found {sorted(tasks) or 'none'}")
    (task,) = tasks
    manifest = {}
    if (run / "run.json").is_file():
        manifest = json.loads((run / "run.json").read_text()).get("manifest", {})
    return Arm(
        str(run), task, outcomes,
        manifest.get("task_sha256", {}).get(task), manifest.get("init_state_sha256", {}).get(task),
    )  # fmt: skip


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p value of ``b`` and ``c`` discordant pairs."""
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be >= 0, got b={b}, c={c}")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2**n
    return min(1.0, 2 * tail)


def compare(arm: Arm, base: Arm) -> dict[str, Any]:
    """``arm`` minus ``base`` on their paired episodes, with the exact McNemar test."""
    if set(arm.outcomes) != set(base.outcomes):
        only = sorted(set(arm.outcomes) ^ set(base.outcomes))
        raise GapError(
            f"{arm.run} and {base.run}: not the same init indices (differ at {only[:5]}); "
            "score both on the same episodes"
        )
    b = sum(arm.outcomes[i] and not base.outcomes[i] for i in arm.outcomes)
    c = sum(base.outcomes[i] and not arm.outcomes[i] for i in arm.outcomes)
    n = len(arm.outcomes)
    return {
        "difference": (arm.successes - base.successes) / n if n else 0.0,
        "pairs": n,
        "b": b,
        "c": c,
        "p_value": mcnemar_exact(b, c),
        "test": "exact McNemar, two-sided",
    }


def _same_task(two: Arm, three: Arm) -> None:
    for what in ("task_sha256", "init_state_sha256"):
        x, y = getattr(two, what), getattr(three, what)
        if x and y and x != y:
            raise GapError(
                f"{two.run} and {three.run}: scored on other {what} ({x[:12]}, {y[:12]})"
            )


def task_gap(arms: Mapping[str, Arm]) -> dict[str, Any]:
    """One task's row: each arm's rate, and every comparison whose two arms are there."""
    if "two" in arms and "three" in arms:
        _same_task(arms["two"], arms["three"])
    row: dict[str, Any] = {
        "arms": {
            a: {"run": arms[a].run, "task": arms[a].task, **arms[a].rate()}
            for a in ARMS
            if a in arms
        },  # fmt: skip
    }
    for name, (arm, base) in COMPARISONS.items():
        if arm in arms and base in arms:
            row[name] = compare(arms[arm], arms[base])
    return row


def gap_table(runs: Mapping[tuple[str, str], Mapping[str, Path]]) -> dict[str, Any]:
    """``{(look, task): {arm: run folder}}`` -> the gap document (``rows`` per look and task)."""
    rows = []
    for (look, task), folders in sorted(runs.items()):
        arms = {a: read_arm(Path(p)) for a, p in folders.items() if a in ARMS}
        rows.append({"look": look, "task": task, **task_gap(arms)})
    return {"comparisons": {k: f"{a} - {b}" for k, (a, b) in COMPARISONS.items()}, "rows": rows}


def find_runs(root: Path) -> dict[tuple[str, str], dict[str, Path]]:
    """The finished runs under ``root`` laid out as ``run_dir`` says."""
    found: dict[tuple[str, str], dict[str, Path]] = {}
    for episodes in sorted(Path(root).glob("*/*/*/score/episodes.jsonl")):
        arm = episodes.parent.parent.name
        if arm in ARMS and (episodes.parent / "summary.json").is_file():
            look, stem = episodes.parents[3].name, episodes.parents[2].name
            found.setdefault((look, stem), {})[arm] = episodes.parent
    return found


def _pct(rate: dict[str, Any] | None) -> str:
    if rate is None:
        return "-"
    lo, hi = rate["ci95"]
    return f"{100 * rate['rate']:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] ({rate['episodes']})"


def _diff(cmp: dict[str, Any] | None) -> str:
    if cmp is None:
        return "-"
    pts = f"{100 * cmp['difference']:+.0f} pts"
    return f"{pts} (b={cmp['b']}, c={cmp['c']}, p={cmp['p_value']:.3g})"


def to_markdown(doc: dict[str, Any]) -> str:
    """The gap table: rates with 95% Wilson intervals, differences with McNemar p values."""
    lines = [
        "| look | task | Two-Camera | Three-Camera | Twin | occlusion gap (Twin - Two) "
        "| third-view recovery (Three - Two) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in doc["rows"]:
        arms = row["arms"]
        cells = [_pct(arms.get(a)) for a in ARMS]
        gaps = [_diff(row.get(k)) for k in COMPARISONS]
        lines.append(f"| {row['look']} | {row['task']} | " + " | ".join(cells + gaps) + " |")
    lines.append("")
    lines.append(
        "Success with 95% Wilson intervals (episodes); differences in percentage points over "
        "the paired episodes (same init index): b pairs favour the first arm, c the second; "
        "p: exact two-sided McNemar."
    )
    return "\n".join(lines) + "\n"
