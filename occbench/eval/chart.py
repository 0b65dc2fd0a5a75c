"""A board's bar chart as inline SVG: success per task, one bar per row, 95% intervals as
whiskers, the task names under the bars and a legend of the rows below.

Everything drawn lies inside the picture: text is measured (DejaVu Sans, the widest of the
common sans-serif faces, through matplotlib), task names that would run into each other
are slanted and the left margin grows to hold them, and the legend flows onto as many
lines as its full names need (the picture grows to hold them, wider only for a name longer
than the chart).
"""

from __future__ import annotations

import html
import math
from functools import lru_cache
from typing import Any

COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3")
FONT_SIZE = 10
SLANT = 20
"""Degrees the task names turn when they do not fit under their bars side by side."""
LEGEND_LINE = 14
"""Pixels from one legend line to the next."""
SWATCH = 14
"""A legend entry's colour square and the space after it (px)."""
GAP = 16
"""Space between two legend entries on a line (px)."""


@lru_cache(maxsize=4096)
def text_width(text: str, size: int = FONT_SIZE) -> float:
    """How wide ``text`` is drawn at ``size`` px in DejaVu Sans (px)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    prop = FontProperties(family="DejaVu Sans", size=size)
    return float(TextToPath().get_text_width_height_descent(text, prop, ismath=False)[0])


def legend_lines(names: list[str], x0: float, right: float) -> list[list[tuple[int, float]]]:
    """``(row index, x)`` of each legend entry, line by line: entries flow from ``x0`` and
    a new line starts where the next one would pass ``right``."""
    lines: list[list[tuple[int, float]]] = [[]]
    x = x0
    for j, name in enumerate(names):
        w = SWATCH + text_width(name)
        if lines[-1] and x + w > right:
            lines.append([])
            x = x0
        lines[-1].append((j, x))
        x += w + GAP
    return lines


def _task_layout(tasks: list[str], width: int, left: float) -> tuple[float, bool]:
    """The left margin and whether task names are slanted: upright while each fits under
    its group, else slanted, the margin grown so that the first ones do not leave the
    picture on the left."""
    widths = [text_width(t) for t in tasks]
    group = (width - left - 4) / max(1, len(tasks))
    if max(widths, default=0.0) <= 0.95 * group:
        return left, False
    along, up = math.cos(math.radians(SLANT)), math.sin(math.radians(SLANT))
    for _ in range(8):  # the margin narrows the groups, which moves the names: settle it
        group = (width - left - 4) / max(1, len(tasks))
        # a slanted name reaches left by its length's run and its letters' height's lean
        need = max(w * along + FONT_SIZE * up + 2 - (i + 0.5) * group
                   for i, w in enumerate(widths))  # fmt: skip
        if need <= left:
            break
        left = math.ceil(need)
    return left, True


def svg_bars(subs: list[dict[str, Any]], tasks: list[str], width: int = 760, height: int = 240,
             labels: bool = True) -> str:  # fmt: skip
    """An inline SVG bar chart: success per task (one bar per row), 95% intervals as whiskers.

    ``height`` is that of a chart whose names fit on one line each; slanted names and a
    legend of several lines make it taller (the plot keeps its height).
    """
    esc = html.escape
    left, bottom, top = (36, 46, 10) if labels else (2, 2, 2)
    plot_h = height - bottom - top
    slanted = False
    names = [s["name"] for s in subs]
    if labels:
        widest = max((SWATCH + text_width(n) for n in names), default=0.0)
        width = max(width, math.ceil(left + widest + 4))
        left, slanted = _task_layout(tasks, width, left)
    plot_w = width - left - 4
    base = top + plot_h  # the plot's floor
    if slanted:
        rise = math.sin(math.radians(SLANT))
        drop = max(text_width(t) for t in tasks) * rise + FONT_SIZE * math.cos(math.radians(SLANT))
        band = math.ceil(12 + drop + 6)  # from the floor to the legend's first line
    else:
        band = 28
    lines = legend_lines(names, left, width - 4) if labels else []
    if labels:
        height = base + band + LEGEND_LINE * (len(lines) - 1) + 18
    group = plot_w / max(1, len(tasks))
    bar = 0.8 * group / max(1, len(subs))
    y = lambda v: top + plot_h * (1.0 - v)  # noqa: E731
    parts = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{width}' height='{height}' "
             f"role='img' class='chart'>"]  # fmt: skip
    if labels:
        for tick in (0.0, 0.25, 0.5, 0.75, 1.0):
            parts.append(f"<line x1='{left}' x2='{width - 4}' y1='{y(tick):.1f}' "
                         f"y2='{y(tick):.1f}' stroke='#ddd'/><text x='{left - 4}' "
                         f"y='{y(tick) + 4:.1f}' font-size='10' text-anchor='end'>"
                         f"{int(100 * tick)}</text>")  # fmt: skip
    for i, task in enumerate(tasks):
        x0 = left + i * group + 0.1 * group
        for j, s in enumerate(subs):
            cell = s["tasks"].get(task)
            if cell is None:
                continue
            lo, hi = cell["ci95"]
            x = x0 + j * bar
            c = COLOURS[j % len(COLOURS)]
            rate = cell["success_rate"]
            parts.append(f"<rect x='{x:.1f}' y='{y(rate):.1f}' width='{bar * 0.9:.1f}' "
                         f"height='{plot_h * rate:.1f}' fill='{c}'><title>{esc(s['name'])} "
                         f"{esc(task)}: {100 * rate:.1f}% [{100 * lo:.0f}-{100 * hi:.0f}]"
                         "</title></rect>")  # fmt: skip
            mid = x + bar * 0.45
            parts.append(f"<line class='ci' x1='{mid:.1f}' x2='{mid:.1f}' y1='{y(lo):.1f}' "
                         f"y2='{y(hi):.1f}' stroke='#222'/>")  # fmt: skip
        if labels and slanted:
            cx, cy = left + (i + 0.5) * group, base + 12
            parts.append(
                f"<text x='{cx:.1f}' y='{cy}' font-size='10' text-anchor='end' "
                f"transform='rotate(-{SLANT} {cx:.1f} {cy})'>{esc(task)}</text>"
            )
        elif labels:
            parts.append(f"<text x='{left + (i + 0.5) * group:.1f}' y='{base + 14}' "
                         f"font-size='10' text-anchor='middle'>{esc(task)}</text>")  # fmt: skip
    for k, line in enumerate(lines):
        ry = base + band + LEGEND_LINE * k
        for j, x in line:
            c = COLOURS[j % len(COLOURS)]
            parts.append(f"<rect x='{x:.0f}' y='{ry}' width='10' height='10' fill='{c}'/>"
                         f"<text x='{x + SWATCH:.0f}' y='{ry + 9}' font-size='10'>"
                         f"{esc(names[j])}</text>")  # fmt: skip
    parts.append("</svg>")
    return "".join(parts)
