"""From episode records to numbers: success rates with Wilson intervals, tables, a bar chart.

Scoring reads only the ``success`` flags that ``evaluate()`` produced; an episode
that ended in an error counts as a failure and is also counted under ``errors``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from occbench.atomic import write_atomic
from occbench.eval.episode import EpisodeRecord

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95% by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarize(
    records: Sequence[EpisodeRecord], policy: str, tasks: Sequence[str], manifest: dict[str, Any]
) -> dict[str, Any]:
    """The ``summary.json`` object: per task counts, rate, interval, errors; the average."""
    per_task: dict[str, Any] = {}
    for task in tasks:
        rs = [r for r in records if r.task == task]
        wins = sum(r.success for r in rs)
        lo, hi = wilson(wins, len(rs))
        per_task[task] = {
            "episodes": len(rs),
            "successes": wins,
            "success_rate": wins / len(rs) if rs else 0.0,
            "ci95": [lo, hi],
            "errors": sum(r.error is not None for r in rs),
            "clipped_actions": sum(r.clipped_actions for r in rs),
        }
    rates = [t["success_rate"] for t in per_task.values()]
    calls = latency(records)
    return {
        "policy": policy,
        "tasks": per_task,
        "average": sum(rates) / len(rates) if rates else 0.0,
        **({"latency_ms": calls} if calls else {}),
        "manifest": manifest,
    }


def latency(records: Sequence[EpisodeRecord]) -> dict[str, float] | None:
    """Round trips of a policy behind a server over the run (its records' ``latency_ms``,
    one number per call): calls, mean, median, 95th percentile, max; None if none."""
    calls = [
        float(x)
        for r in records
        for x in (r.extra.get("latency_ms") or [])
        if isinstance(x, (int, float)) and not isinstance(x, bool)
    ]
    if not calls:
        return None
    a = np.asarray(calls)
    return {
        "calls": len(calls),
        "mean": round(float(a.mean()), 3),
        "median": round(float(np.median(a)), 3),
        "p95": round(float(np.percentile(a, 95)), 3),
        "max": round(float(a.max()), 3),
    }


def rate_cell(task: dict[str, Any]) -> str:
    """A task's success rate (%) with its 95% Wilson interval: ``50.0 [37-63]``."""
    lo, hi = task["ci95"]
    return f"{100 * task['success_rate']:.1f} [{100 * lo:.0f}-{100 * hi:.0f}]"


PRIVILEGED_WHY = (
    "These policies read the simulator's state (object poses, the flattened MuJoCo state): "
    "they see through every occlusion, so their numbers are not comparable with the "
    "vision policies"
)
PRIVILEGED_NOTE = PRIVILEGED_WHY + " above."
"""The note over a board's privileged section (after its vision one)."""


def is_privileged(summary: dict[str, Any]) -> bool:
    """Whether a run's (or a board row's) policy declared privileged inputs (state, not
    only cameras)."""
    policy = summary.get("manifest", {}).get("policy", {})
    return bool(summary.get("privileged") or policy.get("privileged"))


def sections(
    summaries: Sequence[dict[str, Any]], note: str = PRIVILEGED_NOTE
) -> list[tuple[str, str, list[dict[str, Any]]]]:
    """``(title, note, rows)``: vision policies, then privileged ones (with ``note``) if any."""
    vision = [s for s in summaries if not is_privileged(s)]
    privileged = [s for s in summaries if is_privileged(s)]
    out: list[tuple[str, str, list[dict[str, Any]]]] = [("Vision policies", "", vision)]
    if privileged:
        out.append(("Privileged policies", note, privileged))
    return out


def table_rows(summaries: Sequence[dict[str, Any]], tasks: Sequence[str]) -> str:
    """The paper's Table 4 layout in Markdown: one row per policy, one column per task
    (rate and 95% Wilson interval, as the boards show them), Avg.; privileged policies in
    a table of their own under the boards' heading and note."""
    head = "| Policy | " + " | ".join(tasks) + " | Avg. |"
    rule = "|---|" + "---:|" * (len(tasks) + 1)
    blocks = []
    for title, note, rows in sections(summaries, PRIVILEGED_WHY + "."):
        if not rows:
            continue
        lines = [f"## {title}", "", note, ""] if note else []
        lines += [head, rule]
        for s in rows:
            cells = [rate_cell(s["tasks"][t]) if t in s["tasks"] else "-" for t in tasks]
            avg = f"{100 * s['average']:.1f}"
            lines.append(f"| {s['policy']} | " + " | ".join(cells) + f" | {avg} |")
        blocks.append("\n".join(lines) + "\n")
    return "\n".join(blocks) if blocks else head + "\n" + rule + "\n"


def bar_chart(summary: dict[str, Any], path: str | Path) -> Path:
    """Success rate per task with its 95% interval, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(summary["tasks"])
    rates = [100 * summary["tasks"][t]["success_rate"] for t in tasks]
    lo = [max(0.0, rates[i] - 100 * summary["tasks"][t]["ci95"][0]) for i, t in enumerate(tasks)]
    hi = [max(0.0, 100 * summary["tasks"][t]["ci95"][1] - rates[i]) for i, t in enumerate(tasks)]
    fig, ax = plt.subplots(figsize=(1.3 * len(tasks) + 2, 3.6))
    ax.bar(tasks, rates, yerr=[lo, hi], capsize=4, color="#4c72b0")
    ax.axhline(
        100 * summary["average"],
        color="#dd8452",
        ls="--",
        label=f"average {100 * summary['average']:.1f}%",
    )
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate (%)")
    n = max((summary["tasks"][t]["episodes"] for t in tasks), default=0)
    ax.set_title(f"{summary['policy']}: success with 95% Wilson intervals ({n} episodes per task)")
    # the legend stands right of the axes (inside, it hid the top of a bar), and the saved
    # picture grows to hold every label, title and legend (tight_layout squeezed a one-task
    # figure's axes to a sliver and still cut its title and tick labels off)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    plt.setp(ax.get_xticklabels(), rotation=20, ha="right")
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
    return path


def write_outputs(
    out: str | Path,
    records: Sequence[EpisodeRecord],
    policy: str,
    tasks: Sequence[str],
    manifest: dict[str, Any],
) -> dict[str, Any]:
    """``summary.json``, ``table.md`` and ``success.png`` in ``out``."""
    out = Path(out)
    summary = summarize(records, policy, tasks, manifest)
    write_atomic(out / "summary.json", json.dumps(summary, indent=2, default=str) + "\n")
    write_atomic(out / "table.md", table_rows([summary], tasks))
    bar_chart(summary, out / "success.png")
    return summary
