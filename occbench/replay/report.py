"""A replay's report for people: one line per episode that needs a word, then the totals."""

from __future__ import annotations

from occbench.replay.run import ReplaySummary


def format_report(summary: ReplaySummary, verbose: bool = False) -> str:
    """Failed episodes with their reasons (every episode when ``verbose``), then a total."""
    lines = []
    for r in summary.results:
        if r["status"] != "ok":
            lines.append(f"episode {r['episode']}: FAILED: {r.get('reason', 'unknown')}")
        elif verbose:
            how = "resumed" if r.get("resumed") else "verified" if "render_s" in r else "ok"
            lines.append(f"episode {r['episode']}: ok, {r['frames']} frames ({how})")
    ok = [r for r in summary.results if r["status"] == "ok"]
    frames = sum(r["frames"] for r in ok)
    where = f"into {summary.out}" if summary.out else "nothing written"
    lines.append(
        f"replayed {len(ok)} of {len(summary.results)} episodes ({frames} frames) {where}"
        + (f"; {len(summary.failed)} left out" if summary.failed else "")
    )
    return "\n".join(lines)
