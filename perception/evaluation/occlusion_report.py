"""The paper's occlusion figure from evaluations already run: ADD(S) < 2 cm and ADD(S) AUC
against the invisible surface percentage, one line per chosen method, read from each
evaluation's instances.jsonl (`perception.evaluate --out DIR`)."""

from __future__ import annotations

import json
from pathlib import Path

from perception.evaluation.pose_evaluation import occlusion_curve, occlusion_lines, occlusion_plot

OUTPUTS = ("occlusion.md", "occlusion.json", "occlusion.png")


def read_rows(folders: list[Path]) -> dict[str, list[dict]]:
    """Every method's per-instance rows in the evaluations' folders, by method (the first
    folder that holds a method gives its rows)."""
    rows: dict[str, list[dict]] = {}
    for folder in folders:
        path = Path(folder) / "instances.jsonl"
        if not path.exists():
            raise FileNotFoundError(
                f"{path} does not exist: run python -m perception.evaluate --out {folder} first"
            )
        mine: dict[str, list[dict]] = {}
        for line in path.read_text().splitlines():
            row = json.loads(line)
            mine.setdefault(row.pop("method"), []).append(row)
        for method, found in mine.items():
            rows.setdefault(method, found)
    return rows


def choose(rows: dict[str, list[dict]], methods: list[str] | None) -> dict[str, list[dict]]:
    """The methods asked for, in that order (all where None); an unknown one is named."""
    if not methods:
        return rows
    unknown = [m for m in methods if m not in rows]
    if unknown:
        raise ValueError(
            f"no method {', '.join(map(repr, unknown))} in these evaluations; they hold "
            f"{', '.join(map(repr, rows))}"
        )
    return {m: rows[m] for m in methods}


def write(rows: dict[str, list[dict]], out: Path, title: str) -> str:
    """occlusion.md, .json and .png in `out`; returns the markdown."""
    out.mkdir(parents=True, exist_ok=True)
    curves = {m: occlusion_curve(r) for m, r in rows.items()}
    md = "\n".join([f"# {title}", *occlusion_lines({"occlusion": curves})]) + "\n"
    (out / "occlusion.md").write_text(md)
    (out / "occlusion.json").write_text(json.dumps({"title": title, "curves": curves}, indent=1))
    occlusion_plot({"methods": list(rows), "errors": rows}, out / "occlusion.png", title)
    return md
