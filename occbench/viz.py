"""Pictures people would rather look at than read: camera contact sheets."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

LABEL_H = 14


def contact_sheet(
    rows: Sequence[tuple[str, Sequence[tuple[str, np.ndarray]]]], path: str | Path, scale: int = 1
) -> Path:
    """Write a grid of images: one row per ``(row_label, [(caption, HxWx3 uint8), ...])``."""
    if not rows:
        raise ValueError("contact_sheet needs at least one row")
    h, w = rows[0][1][0][1].shape[:2]
    h, w = h * scale, w * scale
    ncol = max(len(images) for _, images in rows)
    sheet = Image.new("RGB", (ncol * w, len(rows) * (h + 2 * LABEL_H)), "white")
    draw = ImageDraw.Draw(sheet)
    for r, (row_label, images) in enumerate(rows):
        y = r * (h + 2 * LABEL_H)
        draw.text((2, y + 1), row_label, fill="black")
        for c, (caption, img) in enumerate(images):
            tile = Image.fromarray(np.ascontiguousarray(img)).resize((w, h), Image.NEAREST)
            sheet.paste(tile, (c * w, y + LABEL_H))
            draw.text((c * w + 2, y + LABEL_H + h + 1), caption, fill="black")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path
