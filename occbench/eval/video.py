"""Score videos that explain themselves: an episode's cameras with what happened drawn on them.

Each frame shows the agent view, the wrist and any ring camera the policy reads, side
by side and labelled; under them the instruction, the step, the sub-goals (each
marked with the step it turned true) and, on the last second, the outcome. A policy
that re-selects its view (UniviewVLA's ``views`` key in the episode record: one
``{"step", "view", "entropies"}`` per re-selection) also gets the view in use and the
per-view entropies of its last selection as a small bar chart, the lowest in colour.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occbench.atomic import atomic_path
from occbench.protocol import CONTROL_HZ

FPS = CONTROL_HZ
TILE = 192  # pixels per camera tile
LABEL_H = 18
LINE_H = 17
MIN_WIDTH = 576  # room for the text panel with only two cameras
OUTCOME_HOLD_S = 1.0  # the last frame, with the outcome, is held this long
BASE_CAMERAS = ("agentview", "wrist")
GREEN, RED, ORANGE, GREY, INK = (
    (30, 150, 60),
    (200, 40, 40),
    (220, 130, 20),
    (120, 120, 120),
    (0, 0, 0),
)
SELECTED = (40, 110, 230)


@dataclass(frozen=True)
class VideoFrame:
    """What one control step of an episode looked like.

    Attributes:
        step: the control step (1 for the state after the first action).
        images: camera name -> (H, W, 3) uint8, agent view and wrist first.
        subgoals: each goal atom and whether it holds at this step.
    """

    step: int
    images: Mapping[str, np.ndarray]
    subgoals: Mapping[str, bool] = field(default_factory=dict)


def video_cameras(cameras: Sequence[str]) -> tuple[str, ...]:
    """Agent view, wrist, then the ring cameras among ``cameras`` (those the policy reads)."""
    ring = tuple(c for c in cameras if c not in BASE_CAMERAS)
    return (*BASE_CAMERAS, *ring)


def capture(
    env: Any, observation: Mapping[str, Any], info: Mapping[str, Any], step: int
) -> VideoFrame:
    """The step's frame: images the policy was given are reused, the others rendered."""
    from occbench.protocol import subgoals

    cams = video_cameras(env.cameras)
    missing = [c for c in cams if c not in observation]
    images = dict(env.render_cameras(missing)) if missing else {}
    images.update({c: observation[c] for c in cams if c in observation})
    return VideoFrame(step, {c: images[c] for c in cams}, subgoals(dict(info)))


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def _wrap(text: str, width_chars: int) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width_chars) or [""]


def selection_at(views: Sequence[Mapping[str, Any]], step: int) -> Mapping[str, Any] | None:
    """The last view re-selection made at or before ``step`` (None before the first)."""
    made = [v for v in views if int(v.get("step", 0)) <= step]
    return made[-1] if made else None


def outcome_text(
    record: Mapping[str, Any], max_steps: int | None
) -> tuple[str, tuple[int, int, int]]:
    """The outcome line and its colour, from an episode record."""
    if record.get("error"):
        return f"ERROR: {str(record['error'])[:80]}", ORANGE
    if record.get("success"):
        return f"SUCCESS in {record.get('steps')} steps", GREEN
    limit = f" (max steps {max_steps})" if max_steps else ""
    return f"FAILED after {record.get('steps')} steps{limit}", RED


def compose(
    frame: VideoFrame,
    *,
    instruction: str,
    max_steps: int | None = None,
    turned_true: Mapping[str, int] | None = None,
    outcome: tuple[str, tuple[int, int, int]] | None = None,
    selection: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """One annotated video frame, (H, W, 3) uint8."""
    from PIL import Image, ImageDraw

    cams = list(frame.images)
    width = max(MIN_WIDTH, TILE * len(cams))
    turned_true = turned_true or {}
    text_lines = _wrap(f'"{instruction}"', width // 8)
    goal_lines = len(frame.subgoals)
    chart_lines = len(selection.get("entropies", {})) + 1 if selection else 0
    panel_h = LINE_H * (len(text_lines) + 1 + max(goal_lines, chart_lines)) + 12
    canvas = Image.new("RGB", (width, LABEL_H + TILE + panel_h), "white")
    draw = ImageDraw.Draw(canvas)
    small, body, big = _font(12), _font(13), _font(20)
    chosen = str(selection.get("view")) if selection else None
    for i, cam in enumerate(cams):
        x = i * TILE
        tile = Image.fromarray(np.ascontiguousarray(frame.images[cam])).resize(
            (TILE, TILE), Image.BILINEAR
        )
        canvas.paste(tile, (x, LABEL_H))
        draw.text((x + 4, 2), cam, fill=SELECTED if cam == chosen else INK, font=small)
        if cam == chosen:
            draw.rectangle(
                (x, LABEL_H, x + TILE - 1, LABEL_H + TILE - 1), outline=SELECTED, width=3
            )
    y = LABEL_H + TILE + 6
    for line in text_lines:
        draw.text((6, y), line, fill=INK, font=body)
        y += LINE_H
    steps = f"step {frame.step}" + (f" / {max_steps}" if max_steps else "")
    draw.text((6, y), steps, fill=INK, font=body)
    if selection:
        draw.text(
            (width // 2, y),
            f"view: {chosen} (chosen at step {selection.get('step')})",
            fill=SELECTED,
            font=body,
        )
    y += LINE_H
    goals_y = y
    for name, ok in frame.subgoals.items():
        mark = (
            f"[x] {name}  (step {turned_true[name]})"
            if ok and name in turned_true
            else (f"[x] {name}" if ok else f"[ ] {name}")
        )
        draw.text((6, y), mark, fill=GREEN if ok else GREY, font=body)
        y += LINE_H
    if selection:
        _entropy_chart(draw, selection, width // 2, goals_y, width - width // 2 - 8, small)
    if outcome is not None:
        text, colour = outcome
        band = (0, LABEL_H + TILE // 2 - 18, width, LABEL_H + TILE // 2 + 18)
        draw.rectangle(band, fill=colour)
        draw.text((10, band[1] + 7), text, fill="white", font=big)
    return np.asarray(canvas)


def _entropy_chart(
    draw: Any, selection: Mapping[str, Any], x: int, y: int, w: int, font: Any
) -> None:
    """Per-view mean action-token entropies as horizontal bars; the chosen view's in colour."""
    entropies = {str(k): float(v) for k, v in dict(selection.get("entropies", {})).items()}
    if not entropies:
        return
    draw.text((x, y), "action-token entropy per view", fill=INK, font=font)
    top = max(entropies.values()) or 1.0
    chosen = str(selection.get("view"))
    best = chosen if chosen in entropies else min(entropies, key=lambda k: entropies[k])
    label_w, bar_max = 70, max(20, w - 70 - 46)
    for i, (view, h) in enumerate(entropies.items()):
        yy = y + LINE_H * (i + 1)
        colour = SELECTED if view == best else GREY
        draw.text((x, yy), view, fill=colour, font=font)
        length = int(bar_max * h / top)
        draw.rectangle(
            (x + label_w, yy + 3, x + label_w + max(length, 1), yy + LINE_H - 4), fill=colour
        )
        draw.text((x + label_w + length + 4, yy), f"{h:.2f}", fill=colour, font=font)


def annotate(
    frames: Sequence[VideoFrame],
    record: Mapping[str, Any],
    *,
    instruction: str,
    max_steps: int | None = None,
    fps: int = FPS,
) -> list[np.ndarray]:
    """Every frame annotated; the last one, with the outcome, held ``OUTCOME_HOLD_S``."""
    views = list(record.get("views") or [])
    out: list[np.ndarray] = []
    seen: dict[str, int] = {}
    for frame in frames:
        # a sub-goal's step is when it last turned true up to this frame
        for name, ok in frame.subgoals.items():
            if ok:
                seen.setdefault(name, frame.step)
            else:
                seen.pop(name, None)
        out.append(
            compose(
                frame,
                instruction=instruction,
                max_steps=max_steps,
                turned_true=dict(seen),
                selection=selection_at(views, frame.step) if views else None,
            )
        )
    if frames:
        last = frames[-1]
        final = compose(
            last,
            instruction=instruction,
            max_steps=max_steps,
            turned_true=dict(seen),
            outcome=outcome_text(record, max_steps),
            selection=selection_at(views, last.step) if views else None,
        )
        out.extend([final] * max(1, int(round(OUTCOME_HOLD_S * fps))))
    return out


def write_episode_video(
    path: str | Path,
    frames: Sequence[VideoFrame],
    record: Mapping[str, Any],
    *,
    instruction: str,
    max_steps: int | None = None,
    fps: int = FPS,
) -> Path:
    """An episode's annotated mp4 (see ``annotate``)."""
    images = annotate(frames, record, instruction=instruction, max_steps=max_steps, fps=fps)
    return write_mp4(path, images, fps=fps)


def write_mp4(path: str | Path, frames: Sequence[np.ndarray], fps: int = FPS) -> Path:
    """Write RGB uint8 frames (all the same size) as an H.264 mp4 (PyAV), atomically."""
    import av

    path = Path(path)
    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp, av.open(str(tmp), mode="w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = w + (w % 2), h + (h % 2)
        stream.pix_fmt = "yuv420p"
        for frame in frames:
            img = np.ascontiguousarray(frame)
            if img.shape[0] % 2 or img.shape[1] % 2:
                img = np.pad(img, ((0, img.shape[0] % 2), (0, img.shape[1] % 2), (0, 0)))
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path
