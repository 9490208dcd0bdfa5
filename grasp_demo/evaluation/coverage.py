"""Grasp coverage: for every object on seeded tables, whether a hand has a plan for it at its true
pose (candidates clear of the table and of the other objects, reachable by the arm from home),
without executing anything; per object and hand, and for either hand (a cell with both). The
command is `python -m grasp_demo.coverage`."""

from __future__ import annotations

import sys
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from grasp_demo.hands import HANDS, make_hand
from grasp_demo.planning.planner import GraspPlanner, Obstacle
from scenes import build_scene
from scenes.scene import Scene

OUTPUTS = ("coverage.md", "coverage.json", "coverage.png")


@dataclass(frozen=True)
class CoverageConfig:
    scenes: int = 50
    seed: int = 3000
    n_objects: int = 5
    hands: tuple[str, ...] = ("franka", "suction")
    placement: str = "drop"
    models: Path | None = None
    robot: str = "embedded"


@dataclass
class CoverageResult:
    config: dict
    # outcomes[hand][object] -> list of "ok" or the reason's kind, one per time it was on a table
    outcomes: dict[str, dict[str, list[str]]] = field(default_factory=dict)
    either: dict[str, list[bool]] = field(default_factory=dict)


def reason_kind(reason: str) -> str:
    """The kind of a planner's reason: no candidate at all, none clear, or none reachable."""
    if reason.startswith("no feasible grasp"):
        return "no candidate"
    if reason.startswith("no collision-free grasp"):
        return "blocked"
    return "unreachable"


def plannable(scene: Scene, hand_name: str) -> dict[str, str]:
    """ "ok" or the kind of reason, for every object on the table, planned from home."""
    hand = make_hand(hand_name)
    planner = GraspPlanner(scene.model, scene.table_top_z, hand=hand)
    poses = {o.name: scene.object_pose(o.name) for o in scene.objects}
    out = {}
    for o in scene.objects:
        if poses[o.name][2, 3] < scene.table_top_z - 0.05:
            continue  # fell off the table while the scene settled
        obstacles = [
            Obstacle(
                p.name,
                p.model.points @ poses[p.name][:3, :3].T + poses[p.name][:3, 3],
                p.names.body,
                poses[p.name],
            )
            for p in scene.objects
            if p.name != o.name
        ]
        plan, reason = planner.plan(
            hand.grasps(o.model),
            poses[o.name],
            obstacles,
            scene.data.qpos.copy(),
            obj=o.model,
            body=o.names.body,
        )
        out[o.name] = "ok" if plan is not None else reason_kind(reason)
    return out


def run(cfg: CoverageConfig, progress: bool = True) -> CoverageResult:
    unknown = set(cfg.hands) - set(HANDS)
    if unknown:
        raise ValueError(f"unknown hands {sorted(unknown)}; choose from {', '.join(HANDS)}")
    plain = {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()}
    result = CoverageResult(plain)
    result.outcomes = {h: {} for h in cfg.hands}
    for k in range(cfg.scenes):
        seed = cfg.seed + k
        per_hand = {}
        for hand in cfg.hands:
            scene = build_scene(
                "ycb_table",
                seed=seed,
                models=cfg.models,
                n_objects=cfg.n_objects,
                placement=cfg.placement,
                robot=cfg.robot,
                hand=hand,
            )
            with scene:
                per_hand[hand] = plannable(scene, hand)
            for name, outcome in per_hand[hand].items():
                result.outcomes[hand].setdefault(name, []).append(outcome)
        for name in set.intersection(*(set(p) for p in per_hand.values())):
            result.either.setdefault(name, []).append(
                any(p[name] == "ok" for p in per_hand.values())
            )
        if progress:
            print(f"scene {k + 1}/{cfg.scenes} (seed {seed})", file=sys.stderr, flush=True)
    return result


def summary(result: CoverageResult) -> dict:
    """Per hand and object: the share with a plan, and the counts of each reason."""
    out = {}
    for hand, objects in result.outcomes.items():
        rows = {}
        for name in sorted(objects):
            c = Counter(objects[name])
            rows[name] = {"n": len(objects[name]), "ok": c["ok"], "reasons": dict(c)}
        total = sum(r["n"] for r in rows.values())
        out[hand] = {
            "objects": rows,
            "coverage": sum(r["ok"] for r in rows.values()) / max(1, total),
            "n": total,
        }
    either = {n: (sum(v), len(v)) for n, v in sorted(result.either.items())}
    total = sum(n for _, n in either.values())
    out["either"] = {
        "objects": {n: {"n": t, "ok": ok} for n, (ok, t) in either.items()},
        "coverage": sum(ok for ok, _ in either.values()) / max(1, total),
        "n": total,
    }
    return out


def markdown(result: CoverageResult, s: dict) -> str:
    cfg = result.config
    hands = [h for h in s if h != "either"]
    cols = hands + (["either"] if len(hands) > 1 else [])
    lines = [
        f"# Grasp coverage on ycb_table: {cfg['scenes']} scenes from seed {cfg['seed']}, "
        f"placement {cfg['placement']}, models {cfg['models'] or 'embedded'}",
        "",
        "The share of the objects on the table for which the hand has a plan at the object's "
        "true pose: a candidate clear of the table and of the other objects, that the arm "
        "reaches from home (pre-grasp, grasp, lift); nothing is executed. In brackets: no "
        "candidate on the model at all / none clear / none reachable.",
        "",
        "| object | " + " | ".join(cols) + " |",
        "|---|" + "---:|" * len(cols),
    ]
    objects = sorted({n for h in hands for n in s[h]["objects"]})
    for name in objects:
        cells = []
        for h in cols:
            r = s[h]["objects"].get(name)
            if r is None:
                cells.append("")
                continue
            cell = f"{100 * r['ok'] / r['n']:.0f}% ({r['ok']}/{r['n']})"
            if h != "either":
                why = r["reasons"]
                cell += (
                    f" [{why.get('no candidate', 0)}/{why.get('blocked', 0)}/"
                    f"{why.get('unreachable', 0)}]"
                )
            cells.append(cell)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append(
        "| **all** | "
        + " | ".join(f"**{100 * s[h]['coverage']:.1f}%** ({s[h]['n']})" for h in cols)
        + " |"
    )
    return "\n".join(lines) + "\n"


def plot(s: dict, path: Path) -> None:
    import matplotlib

    from perception.training.curves import save_figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [h for h in s if h != "either"] + (["either"] if len(s) > 2 else [])
    objects = sorted({n for h in cols for n in s[h]["objects"]})
    fig, ax = plt.subplots(figsize=(10, 4.5))
    width = 0.8 / len(cols)
    for i, h in enumerate(cols):
        share = [
            100 * s[h]["objects"][n]["ok"] / s[h]["objects"][n]["n"] if n in s[h]["objects"] else 0
            for n in objects
        ]
        ax.bar(np.arange(len(objects)) + i * width, share, width, label=h)
    ax.set_xticks(np.arange(len(objects)) + 0.4 - width / 2)
    ax.set_xticklabels([n.split("_", 1)[-1] for n in objects], rotation=60, ha="right")
    ax.set_ylabel("objects with a plan (%)")
    ax.set_ylim(0, 105)
    ax.legend(loc="lower center", ncol=len(cols), bbox_to_anchor=(0.5, 1.0), frameon=False)
    ax.set_title("Grasp coverage per object and hand", pad=28)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
