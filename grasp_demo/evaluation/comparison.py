"""Several grasp evaluations side by side: clearance with its Wilson interval for every row
(placement, hand, pose source) of each `grasp_results.json`, as a table and a bar chart
(`python -m grasp_demo.compare`)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

OUTPUTS = ("comparison.md", "comparison.json", "comparison.png")


@dataclass(frozen=True)
class Row:
    evaluation: str  # the name given to its report
    placement: str
    hand: str
    pose_source: str  # the report's row label (a second look is part of it)
    episodes: int
    clearance: float
    ci95: tuple[float, float]
    per_attempt: float | None  # None in reports from before it was kept


def rows(name: str, report: Path) -> list[Row]:
    """One Row per pose source of the report at `report` (a grasp_results.json)."""
    saved = json.loads(Path(report).read_text())
    config = saved["episodes"][0]["config"] if saved.get("episodes") else {}
    out = []
    for source, r in saved["results"].items():
        c = r["overall"]["clearance"]
        out.append(
            Row(
                name,
                config.get("placement", "drop"),
                config.get("hand", "franka"),
                source,
                r["episodes"],
                c["rate"],
                tuple(c["ci95"]),
                r["overall"].get("per_attempt", {}).get("rate"),
            )
        )
    return out


def markdown(table: list[Row]) -> str:
    lines = [
        "| evaluation | placement | hand | pose source | episodes | clearance (95% CI) "
        "| per attempt |",
        "|---|---|---|---|---:|---|---:|",
    ]
    for r in table:
        lines.append(
            f"| {r.evaluation} | {r.placement} | {r.hand} | {r.pose_source} | {r.episodes} | "
            f"{100 * r.clearance:.1f}% [{100 * r.ci95[0]:.1f}, {100 * r.ci95[1]:.1f}] | "
            + (f"{100 * r.per_attempt:.1f}% |" if r.per_attempt is not None else "- |")
        )
    return "\n".join(lines) + "\n"


def plot(table: list[Row], path: Path, title: str = "Clearance per hand and pose source") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = list(dict.fromkeys(r.evaluation for r in table))
    sources = list(dict.fromkeys(r.pose_source for r in table))
    width = 0.8 / max(1, len(sources))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(groups)), 4.2))
    for k, source in enumerate(sources):
        xs, ys, lo, hi = [], [], [], []
        for g, group in enumerate(groups):
            for r in table:
                if r.evaluation == group and r.pose_source == source:
                    xs.append(g + (k - (len(sources) - 1) / 2) * width)
                    ys.append(100 * r.clearance)
                    lo.append(100 * (r.clearance - r.ci95[0]))
                    hi.append(100 * (r.ci95[1] - r.clearance))
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=source)
    ax.set_xticks(range(len(groups)), groups, fontsize=8)
    ax.set_ylabel("clearance (%), 95% Wilson interval")
    ax.set_ylim(0, 100)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=len(sources))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
