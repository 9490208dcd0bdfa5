"""A training run's curves as a PNG: the training loss and the validation scores by step."""

from __future__ import annotations

import os
from pathlib import Path


def plot_run(
    history: list[dict],
    path: Path,
    scores: list[tuple[str, str, str]],
    loss_label: str,
    scale: float = 1.0,
    score_label: str = "%",
) -> None:
    """`scores`: (history key, matplotlib style, legend label) per validation score, drawn times
    `scale` on a 0-100 axis. Written atomically (a viewer never sees half a PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train = [h for h in history if h["kind"] == "train"]
    val = [h for h in history if h["kind"] == "val"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    if train:
        a.plot([h["step"] for h in train], [h["loss"] for h in train], lw=1)
    a.set(xlabel="step", ylabel=loss_label, yscale="log", title="loss")
    if val:
        for key, style, label in scores:
            b.plot([h["step"] for h in val], [scale * h[key] for h in val], style, label=label)
        b.legend()
    b.set(xlabel="step", ylabel=score_label, title="validation", ylim=(0, 100))
    save_figure(fig, path, dpi=100)


def save_figure(fig, path: Path, dpi: int = 110) -> None:
    """Write a matplotlib figure atomically (a viewer never sees half a PNG) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)
