"""Markdown tables from ``occbench certify --json`` outputs (for ``leaderboard/certificate.md``).

    python tools/certificate_md.py occlusion.json libero_goal.json ... > leaderboard/certificate.md

Each input is one ``certify --json`` document; its ``tasks`` (occlusion certificates
along expert episodes; with ``--criticality``, a second table of their criticality) and
``objects`` (objects of interest at the init states) become one table each, under a
heading named after the file.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

CAMS = ("agentview", "wrist", "ring_060", "ring_120", "ring_240", "ring_300", "overhead")


def tasks_table(tasks: dict) -> list[str]:
    """Per task: each camera's episode mean (wrist: approach mean) / init-state mean, verdict."""
    head = "| task | cue | " + " | ".join(CAMS) + " | best view | verdict |"
    lines = [head, "|" + "---|" * (len(CAMS) + 4)]
    for task, c in tasks.items():
        if "checks" not in c:  # certify --criticality-only: no occlusion certificate
            continue
        ep = c.get("episode", {})
        cells = []
        for cam in CAMS:
            if cam not in ep:
                cells.append("")
                continue
            v = ep[cam]["approach_mean"] if cam == "wrist" else ep[cam]["mean"]
            cells.append(f"{v:.2f} / {ep[cam]['start_mean']:.2f}")
        failed = [k for k, v in c["checks"].items() if not v["ok"]]
        verdict = "pass" if c["passed"] else "FAIL: " + ", ".join(failed)
        best = c["best_view"]
        lines.append(
            f"| {task} | {c['critical_object']} | " + " | ".join(cells)
            + f" | {best['camera']} ({best['episode_mean']:.2f}) | {verdict} |"
        )  # fmt: skip
    return lines if len(lines) > 2 else []


def criticality_table(tasks: dict) -> list[str]:
    """Per task with a ``criticality`` object: spread, the three rates, visibility, verdict."""
    lines = [
        "| task | cue | spread (cm) | yaw range (deg) | expert | cue-blind | replay-blind "
        "| agent view | wrist (approach) | best view | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for task, c in tasks.items():
        k = c.get("criticality")
        if not k:
            continue
        checks, best = c.get("checks"), c.get("best_view")  # absent: --criticality-only
        failed = [name for name, v in k["checks"].items() if not v["ok"]]
        verdict = "critical" if k["passed"] else "NOT critical: " + ", ".join(failed)
        n = k["states"]
        seen = (
            f"{checks['agent_view_episode_mean']['value']:.2f} "
            f"| {checks['wrist_approach_mean']['value']:.2f} "
            f"| {best['camera']} ({best['episode_mean']:.2f})"
            if checks and best
            else "- | - | -"
        )
        lines.append(
            f"| {task} | {k['cue']} | {k['cue_spread_cm']:.1f} | {k['cue_spread_deg']:.1f} "
            f"| {k['successes']['expert']}/{n} | {k['successes']['cue_blind']}/{n} "
            f"| {k['successes']['replay_blind']}/{n} | {seen} | {verdict} |"
        )
    return lines if len(lines) > 2 else []


def objects_table(objects: dict) -> list[str]:
    """Per task and object of interest: agent view and wrist mean (min) at the init states."""
    lines = ["| task | object of interest | agentview | wrist |", "|---|---|---|---|"]
    for task, rep in objects.items():
        cams = rep["cameras"]
        for obj in cams.get("agentview", {}):
            a, w = cams["agentview"][obj], cams["wrist"][obj]
            lines.append(
                f"| {task} | {obj} | {a['mean']:.2f} ({a['min']:.2f}) "
                f"| {w['mean']:.2f} ({w['min']:.2f}) |"
            )
        for obj in rep.get("unmeasured", []):
            lines.append(f"| {task} | {obj} | (a table region) | |")
    return lines


def main(argv: list[str]) -> int:
    """Print the tables of every input file."""
    if not argv:
        print(__doc__.splitlines()[2].strip(), file=sys.stderr)
        return 2
    for name in argv:
        doc = json.loads(Path(name).read_text())
        print(f"### {Path(name).stem}\n")
        if doc.get("tasks"):
            occ = tasks_table(doc["tasks"])
            if occ:
                print("\n".join(occ) + "\n")
            crit = criticality_table(doc["tasks"])
            if crit:
                print("\n".join(crit) + "\n")
        if doc.get("objects"):
            print("\n".join(objects_table(doc["objects"])) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
