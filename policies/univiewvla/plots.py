"""Loss curves: what a training stage did, at a glance."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def loss_curve(losses: Sequence[float], path: str | Path, title: str) -> Path:
    """Write the per-step loss and its running mean as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    y = np.asarray(losses, dtype=float)
    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=100)
    ax.plot(y, color="0.75", linewidth=0.8, label="step")
    if len(y) >= 5:
        w = max(5, len(y) // 20)
        smooth = np.convolve(y, np.ones(w) / w, mode="valid")
        ax.plot(np.arange(w - 1, len(y)), smooth, color="C0", label=f"mean of {w}")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_yscale("log" if len(y) and y.min() > 0 else "linear")
    ax.set_title(title)
    ax.legend(loc="upper right", frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
