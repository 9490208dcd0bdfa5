"""Grasp success over many seeded episodes, for several pose sources side by side (the command
is `python -m grasp_demo.evaluate`).

Episode k uses scene seed S + k for every pose source, so all sources face the same
scenes. The headline is clearance: the share of the objects on the table at the start that
end up picked (lifted and held). Beside it: success per attempted object at the first attempt
and within the episode's attempts (a failure is followed by the next plan), success per
executed attempt, objects without any feasible grasp, and objects not perceived. Writes
grasp_results.md, .json and a PNG plot.
"""

from __future__ import annotations

import json
import os
import re
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_demo.episodes.episode import EpisodeConfig
from grasp_demo.episodes.second_look import MEAN_MARGIN, SecondLookConfig
from grasp_demo.episodes.worker import episodes_as_they_finish
from perception.verification.multiview import mean_margin
from perception.verification.verifier import VerifierConfig

OUTPUTS = ("grasp_results.md", "grasp_results.json", "grasp_success.png")
# Each episode as it finishes, so that a stopped evaluation resumes (not a report: no refusal)
JOURNAL = "episodes.jsonl"


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class EvaluationConfig:
    """Which episodes: `episodes` seeds from `seed` on, each under every pose source."""

    episodes: int = 20
    seed: int = 0
    pose_sources: tuple[str, ...] = ("oracle",)
    scene: str = "ycb_table"
    n_objects: int = 5
    placement: str = "drop"
    robot: str = "embedded"
    hand: str = "franka"
    hand_camera: bool = True
    sleep: bool = True  # objects at rest sleep in the physics (EpisodeConfig's)
    frame_priors: bool = True  # verification from each object's last one (EpisodeConfig's)
    grasp_experience: str = "default"  # the candidates' earlier trials (EpisodeConfig's)
    second_look: bool = False  # the verified sources' episodes look again where ambiguous
    # ... and run once without the look as well, on the same seeds (rows side by side)
    compare_look: bool = False
    look_margin: float | None = None  # the margin over the views (None: mean_margin's)
    looks: int = SecondLookConfig.looks  # the hand camera's views at most, per ambiguous pose
    masks: str = "learned"
    models: Path | None = None  # object models in the YCB-Video layout (default: embedded)
    checkpoint: Path | None = None
    refiner: Path | None = None
    max_attempts: int = 3
    workers: int | None = 1  # local processes or Ray actors (None: one a core or cluster CPU)
    ray: str | None = None  # a Ray cluster's address, or scenes.cluster.LOCAL to start one
    progress: bool = True

    def episode_configs(self) -> list[EpisodeConfig]:
        """Every episode to run: each seed under every pose source, a verified source's with
        the look where `second_look` (and also without it where `compare_look`)."""
        return [
            EpisodeConfig(
                scene=self.scene,
                seed=self.seed + k,
                pose_source=source,
                n_objects=self.n_objects,
                placement=self.placement,
                robot=self.robot,
                hand=self.hand,
                hand_camera=self.hand_camera,
                sleep=self.sleep,
                frame_priors=self.frame_priors,
                grasp_experience=self.grasp_experience,
                second_look=look,
                look=SecondLookConfig(margin=self.look_margin, looks=self.looks),
                checkpoint=self.checkpoint,
                refiner=self.refiner,
                masks=self.masks,
                models=self.models,
                max_attempts=self.max_attempts,
            )
            for source in self.pose_sources
            for look in self._looks(source)
            for k in range(self.episodes)
        ]

    def _looks(self, source: str) -> tuple[bool, ...]:
        if not (self.second_look and "verify" in source):
            return (False,)
        return (False, True) if self.compare_look else (True,)


def label(config: dict) -> str:
    """An episode's row in the report: its pose source, and whether it took second looks."""
    return config["pose_source"] + (" + second look" if config.get("second_look") else "")


def _key(config: dict) -> str:
    return json.dumps(config, sort_keys=True)


def read_journal(journal: Path, jobs: list[EpisodeConfig]) -> dict[str, dict]:
    """The episodes a stopped evaluation finished, by configuration. Refuses a journal that
    holds an episode of another evaluation; a last line cut short by the stop is dropped."""
    wanted = {_key(job.plain()) for job in jobs}
    done: dict[str, dict] = {}
    lines = journal.read_text().splitlines() if journal.exists() else []
    for n, line in enumerate(lines):
        try:
            ep = json.loads(line)
        except json.JSONDecodeError as e:
            if n == len(lines) - 1:
                break
            raise ValueError(
                f"{journal}: line {n + 1} is not JSON; delete the file or pass --force"
            ) from e
        key = _key(ep["config"])
        if key not in wanted:
            c = ep["config"]
            raise ValueError(
                f"{journal} holds an episode of another evaluation (pose source "
                f"{c['pose_source']!r}, seed {c['seed']}, hand {c['hand']!r}, placement "
                f"{c['placement']!r}, masks {c['masks']!r}); pass --force to start over or choose "
                "another output folder"
            )
        done[key] = ep
    return done


def drop_cut_line(journal: Path) -> None:
    """Truncate the journal after its last whole line: a stop in the middle of a write leaves
    a line cut short, which the episodes appended next would otherwise be glued onto."""
    if not journal.exists():
        return
    data = journal.read_bytes()
    keep = data.rfind(b"\n") + 1  # 0 where not even one line is whole
    if keep < len(data):
        with journal.open("r+b") as f:
            f.truncate(keep)
            os.fsync(f.fileno())


def run_episodes(cfg: EvaluationConfig, journal: Path | None = None) -> list[dict]:
    """Every episode's summary, in parallel processes or on Ray actors (`episode_worker`),
    sorted by pose source and seed. With a `journal` (a JSON-lines file) each finished episode
    is appended to it as it ends, once, and the episodes it already holds are not run again: a
    stopped evaluation resumes where it stopped."""
    from tqdm import tqdm

    jobs = cfg.episode_configs()
    keys = [_key(job.plain()) for job in jobs]
    done = read_journal(journal, jobs) if journal is not None else {}
    if journal is not None:
        drop_cut_line(journal)
    todo = [job for job, key in zip(jobs, keys, strict=True) if key not in done]
    if done and cfg.progress:
        print(f"resuming: {len(done)} of {len(jobs)} episodes already in {journal}")
    bar = tqdm(
        total=len(jobs),
        initial=len(done),
        unit="episode",
        desc="episodes",
        disable=not cfg.progress,
    )
    log = None

    def finished(ep: dict) -> None:
        nonlocal log
        key = _key(ep["config"])
        if key in done:  # a retried job cannot come back twice; if it did, it is not logged twice
            return
        done[key] = ep
        if journal is not None and log is None:  # opened at the first episode: a cluster that
            journal.parent.mkdir(parents=True, exist_ok=True)  # could not be joined leaves none
            log = journal.open("a")
        if log is not None:
            log.write(json.dumps(ep) + "\n")
            log.flush()
            os.fsync(log.fileno())
        bar.update(1)

    try:
        for ep in episodes_as_they_finish(todo, cfg.workers, cfg.ray):
            finished(ep)
    finally:
        bar.close()
        if log is not None:
            log.close()
    return [done[key] for key in keys]


def _rate(successes: int, n: int) -> dict:
    lo, hi = wilson_interval(successes, n)
    return {"n": n, "successes": successes, "rate": successes / n if n else None, "ci95": [lo, hi]}


def _distances_as_n(text: str) -> str:
    """`text` up to its first ";" (what later attempts found), its distances written as N, so
    that failures of one kind count together."""
    return re.sub(r"\d+(\.\d+)? (mm|cm)", r"N \2", text.split(";")[0])


def _why(pick: dict) -> str:
    # Group by kind: drop the counts in brackets and the distances.
    return f"{pick['outcome']}: {_distances_as_n(pick['reason'].split(' (')[0])}"


def _attempt_why(name: str, outcome: str) -> str:
    """ "object: outcome: reason" of one failed attempt, grouped by kind."""
    return f"{name}: {_distances_as_n(outcome)}"


def _object_row(picks: list[dict], errors: list[float]) -> dict:
    c = Counter(p["outcome"] for p in picks)
    attempted = [p for p in picks if _moved_the_arm(p)]
    first = sum(p.get("first_attempt", p["outcome"]) == "success" for p in attempted)
    return {
        "on_table": len(picks),
        "clearance": _rate(c["success"], len(picks)),
        "attempted": len(attempted),
        "first_attempt": _rate(first, len(attempted)),
        "within_attempts": _rate(c["success"], len(attempted)),
        "per_attempt": _attempt_rate(attempted),
        "no_grasp": c["no grasp"],
        "not_perceived": c["not perceived"],
        "left_the_table": c["left the table"],
        "mean_pose_error_mm": 1000 * float(np.mean(errors)) if errors else None,
        # after a tool change: which hand picked them
        "picked_by": dict(
            Counter(p.get("hand", "franka") for p in picks if p["outcome"] == "success")
        ),
    }


def aggregate(episodes: list[dict]) -> dict:
    by_source: dict[str, list[dict]] = defaultdict(list)
    for ep in episodes:
        by_source[label(ep["config"])].append(ep)
    out = {}
    for source, eps in by_source.items():
        per_obj: dict[str, list[dict]] = defaultdict(list)
        errors: dict[str, list[float]] = defaultdict(list)
        reasons: Counter = Counter()
        attempt_failures: Counter = Counter()
        for ep in eps:
            for p in ep["picks"]:
                per_obj[p["object"]].append(p)
                for earlier in p.get("earlier", []):
                    attempt_failures[_attempt_why(p["object"], earlier)] += 1
                if p["outcome"] == "failed":
                    attempt_failures[_attempt_why(p["object"], f"failed: {p['reason']}")] += 1
                if _moved_the_arm(p) and p["pose_error"] is not None:
                    errors[p["object"]].append(p["pose_error"])
                if p["outcome"] != "success":
                    reasons[_why(p)] += 1
        every = [p for ep in eps for p in ep["picks"]]
        out[source] = _clutter_rows(eps, every) | {
            "episodes": len(eps),
            "per_object": {o: _object_row(ps, errors[o]) for o, ps in sorted(per_obj.items())},
            "overall": _object_row(every, [e for v in errors.values() for e in v]),
            "failure_reasons": dict(reasons.most_common()),
            "failed_attempts": dict(attempt_failures.most_common()),
            "seconds_per_episode": float(np.mean([e["wall_seconds"] for e in eps])),
            # verified sources: the targets whose pose was still ambiguous when planned, and
            # what the second looks cost
            "ambiguous_when_planned": _rate(
                sum(p.get("confident") is False for p in every),
                sum(p.get("confident") is not None for p in every),
            ),
            "second_looks": sum(bool(p.get("look")) for p in every),
            # journals from before the margin over the views: the one view's, whatever their number
            "look_margin": eps[0]["config"].get("look_margin", ONE_VIEW_MARGIN),
            "after_a_look": confidence_after_look(every),
            "look_seconds_per_episode": float(
                np.mean([sum(p.get("look_seconds", 0.0) for p in e["picks"]) for e in eps])
            ),
        }
    return out


def _clutter_rows(eps: list[dict], every: list[dict]) -> dict:
    """Clutter removal's own rows, where episodes record why they stopped: the objects knocked
    off the table and pushed out of reach (over those placed; each counted against the pick
    that moved it), and how often each hand stopped for each reason."""
    if not any(e.get("stopped") for e in eps):
        return {}
    placed = sum(len(e["picks"]) for e in eps)
    stops: Counter = Counter()
    for e in eps:
        stops.update(e.get("stopped", []))
    return {
        "knocked_off": _rate(sum(len(p.get("knocked_off", [])) for p in every), placed),
        "out_of_reach": _rate(sum(len(p.get("out_of_reach", [])) for p in every), placed),
        "stopped": dict(stops.most_common()),
    }


def _moved_the_arm(pick: dict) -> bool:
    """Whether a pick was attempted: one that found no plan or did not see its object was not."""
    return pick["outcome"] in ("success", "failed")


def _attempt_rate(attempted: list[dict]) -> dict:
    """Successes over the attempts of attempted picks: a pick's `attempts` counts those that
    moved the arm."""
    return _rate(
        sum(p["outcome"] == "success" for p in attempted),
        sum(p.get("attempts", 1) for p in attempted),
    )


def paired_attempts(episodes: list[dict]) -> list[dict]:
    """Success per attempt of every two rows run on the same seeds, on the objects both
    attempted in the same episode, and what each attempted that the other did not.

    A row that attempts objects the other leaves on the table (a second look's resolved
    poses) attempts harder ones, and its per-attempt rate falls without any grasp getting worse:
    on the objects both attempted the comparison is free of that selection."""
    rows: dict[str, dict[tuple[int, str], dict]] = defaultdict(dict)  # attempted picks
    seeds: dict[str, set[int]] = defaultdict(set)
    for ep in episodes:
        name, seed = label(ep["config"]), ep["config"]["seed"]
        seeds[name].add(seed)
        for p in filter(_moved_the_arm, ep["picks"]):
            rows[name][(seed, p["object"])] = p
    names = list(seeds)  # in the order the rows first appear
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if seeds[a] != seeds[b]:
                continue
            both = sorted(rows[a].keys() & rows[b].keys())
            entry = {"rows": [a, b], "objects": len(both)}
            for name, other in ((a, b), (b, a)):
                alone = [rows[name][k] for k in sorted(rows[name].keys() - rows[other].keys())]
                entry[name] = {
                    "per_attempt": _attempt_rate([rows[name][k] for k in both]),
                    "alone": _attempt_rate(alone) | {"objects": len(alone)},
                }
            out.append(entry)
    return out


# The verifier's margin, which a second look keeps unless told otherwise
ONE_VIEW_MARGIN = VerifierConfig.margin
# Two-view confidence margins the report tries (choose on validation)
LOOK_MARGINS = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3)


def confidence_after_look(
    picks: list[dict], margins: tuple[float, ...] = LOOK_MARGINS, within: float = 0.02
) -> dict[str, dict]:
    """What each margin over the views (of their mean score) would make of the targets looked at
    again: how many it flags confident (the margin above it and the model explaining the mask)
    of those looked at, and how many of those are within `within` ADD(S) of the truth, each
    with its Wilson interval; the row MEAN_MARGIN: each pose's margin against `mean_margin` of
    its number of views. The pose chosen does not depend on the margin, so one run gives every
    row (though where a look stops does)."""
    looked = [
        p
        for p in picks
        if p.get("look", "").startswith("looked")
        and p.get("explains") is not None
        and p["pose_error"] is not None
    ]

    def row(needed) -> dict:
        sure = [
            p for p in looked if p["explains"] and (p["margin"] is None or p["margin"] > needed(p))
        ]
        right = sum(p["pose_error"] < within for p in sure)
        return {"confident": _rate(len(sure), len(looked)), "right": _rate(right, len(sure))}

    rows = {f"{m:g}": row(lambda p, m=m: m) for m in margins}
    rows[MEAN_MARGIN] = row(lambda p: mean_margin(ONE_VIEW_MARGIN, views_of(p)))
    return rows


def views_of(pick: dict) -> int:
    """The views a pick's pose was verified against; for episodes from before it was recorded,
    one and the views its look names ("looked from a view 0.80 apart, then a view ...")."""
    return pick["views"] if "views" in pick else 1 + pick.get("look", "").count(" a view ")


def smallest_margin(rows: dict[str, dict], bound: float = 0.98) -> float | None:
    """The smallest margin of `confidence_after_look` whose confident poses are within 2 cm
    with a 95% Wilson lower bound of at least `bound` (the rule the one view's margin was
    chosen by); None if none is."""
    good = [
        float(m)
        for m, r in rows.items()
        if m != MEAN_MARGIN and r["right"]["n"] and r["right"]["ci95"][0] >= bound
    ]
    return min(good) if good else None


def _cell(r: dict) -> str:
    if not r["n"]:
        return "-"
    return f"{100 * r['rate']:.0f}% ({r['successes']}/{r['n']})"


def _interval(r: dict) -> str:
    if not r["n"]:
        return "-"
    lo, hi = r["ci95"]
    return (
        f"**{100 * r['rate']:.1f}%** [{100 * lo:.1f}, {100 * hi:.1f}] ({r['successes']}/{r['n']})"
    )


def _look_margins(r: dict, src: str) -> list[str]:
    """The report's table of what each two-view margin would flag confident."""
    lines = [
        "",
        f"What a margin over the views would flag confident of the targets looked at "
        f"again ({src}; the margin used: {r['look_margin']}; the one view's is "
        f"{ONE_VIEW_MARGIN:g}; {MEAN_MARGIN}: the one view's over the square root of the views "
        "each pose was verified against), and how many of those are within 2 cm ADD(S):",
        "",
        "| margin | confident of looked at | within 2 cm (95% CI) |",
        "|---:|---|---|",
    ]
    for m, row in r["after_a_look"].items():
        lines.append(f"| {m} | {_cell(row['confident'])} | {_interval(row['right'])} |")
    chosen = smallest_margin(r["after_a_look"])
    return lines + [
        "",
        "The smallest whose 95% lower bound is 98% or more: "
        + ("none" if chosen is None else f"{chosen:g}")
        + " (choose it on validation seeds, report on others).",
    ]


def _paired(paired: list[dict]) -> list[str]:
    """The report's table of `paired_attempts`."""
    if not paired:
        return []
    lines = [
        "",
        "Per attempt on the objects both rows attempted in the same episode (free of which "
        "objects each dares), and on those only one of them attempted:",
        "",
        "| rows | objects both attempted | per attempt: first | per attempt: second | "
        "attempted by the first alone | by the second alone |",
        "|---|---:|---|---|---|---|",
    ]
    for e in paired:
        a, b = e["rows"]
        alone = [
            f"{e[r]['alone']['objects']} object{'s' * (e[r]['alone']['objects'] != 1)}, "
            f"{_cell(e[r]['alone'])} of attempts"
            for r in (a, b)
        ]
        lines.append(
            f"| {a} / {b} | {e['objects']} | {_interval(e[a]['per_attempt'])} | "
            f"{_interval(e[b]['per_attempt'])} | {alone[0]} | {alone[1]} |"
        )
    return lines


def _clutter_table(results: dict) -> list[str]:
    """The clutter-removal protocol's table: what the picks moved, and why each hand stopped."""
    rows = [s for s in results if "stopped" in results[s]]
    if not rows:
        return []
    lines = [
        "",
        "Clutter removal: objects knocked off the table and pushed out of the arm's reach by a "
        "pick (over those placed, counted against the pick), and why each hand stopped (per "
        "episode):",
        "",
        "| pose source | knocked off | out of reach | stopped |",
        "|---|---|---|---|",
    ]
    for s in rows:
        r = results[s]
        why = "; ".join(f"{k}: {v}" for k, v in r["stopped"].items())
        lines.append(
            f"| {s} | {_interval(r['knocked_off'])} | {_interval(r['out_of_reach'])} | {why} |"
        )
    return lines


def markdown(results: dict, title: str, paired: list[dict] | None = None) -> str:
    sources = list(results)
    lines = [
        f"# {title}",
        "",
        "Clearance: the share of the objects on the table at the start that end up picked, "
        "with 95% Wilson intervals. Per attempted object: success at the first attempt and "
        "within the attempts allowed; per attempt: the successes over every attempt that moved "
        "the arm; objects without a feasible grasp and not perceived are counted apart.",
        "",
        "| pose source | clearance | first attempt | within attempts | per attempt | no grasp | "
        "not perceived | left the table | episodes | s per episode |",
        "|---|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for s in sources:
        r, o = results[s], results[s]["overall"]
        lines.append(
            f"| {s} | {_interval(o['clearance'])} | {_interval(o['first_attempt'])} | "
            f"{_interval(o['within_attempts'])} | {_interval(o['per_attempt'])} | "
            f"{o['no_grasp']} | {o['not_perceived']} | "
            f"{o['left_the_table']} | {r['episodes']} | {r['seconds_per_episode']:.1f} |"
        )
    lines += _clutter_table(results)
    verified = [src for src in sources if results[src]["ambiguous_when_planned"]["n"]]
    if verified:
        lines += [
            "",
            "Verified poses: the targets whose pose was still ambiguous when the grasp was "
            "planned (of those perceived), the second looks taken, and their wall time:",
            "",
            "| pose source | ambiguous when planned | second looks | look s per episode |",
            "|---|---|---:|---:|",
        ]
        for src in verified:
            r = results[src]
            lines.append(
                f"| {src} | {_interval(r['ambiguous_when_planned'])} | {r['second_looks']} | "
                f"{r['look_seconds_per_episode']:.2f} |"
            )
    for src in [s for s in sources if results[s]["second_looks"]]:
        lines += _look_margins(results[src], src)
    lines += _paired(paired or [])
    if any(len(results[src]["overall"].get("picked_by", {})) > 1 for src in sources):
        lines += [
            "",
            "Picked by each hand (a tool change to the second hand for what the first left):",
            "",
        ]
        for src in sources:
            by = results[src]["overall"].get("picked_by", {})
            lines.append(f"- {src}: " + ", ".join(f"{h} {n}" for h, n in by.items()))
    lines += [
        "",
        "Clearance per object (picked / on the table; in brackets: no feasible grasp):",
        "",
        "| object | " + " | ".join(sources) + " |",
        "|---|" + "---:|" * len(sources),
    ]
    objects = sorted({o for r in results.values() for o in r["per_object"]})
    for obj in objects:
        cells = []
        for s in sources:
            r = results[s]["per_object"].get(obj)
            cells.append("-" if r is None else f"{_cell(r['clearance'])} [{r['no_grasp']}]")
        lines.append(f"| {obj} | " + " | ".join(cells) + " |")
    for s in sources:
        lines += ["", f"Why objects were not picked ({s}):", ""]
        lines += [f"- {k}: {v}" for k, v in results[s]["failure_reasons"].items()] or ["- none"]
    for s in sources:
        failed = results[s].get("failed_attempts", {})
        lines += ["", f"Failed attempts, each one, retried or not ({s}):", ""]
        lines += [f"- {k}: {v}" for k, v in failed.items()] or ["- none"]
    return "\n".join(lines) + "\n"


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objects = sorted({o for r in results.values() for o in r["per_object"]})
    fig, ax = plt.subplots(figsize=(12, 4.5))
    w = 0.8 / max(1, len(results))
    for k, (source, r) in enumerate(results.items()):
        rates, lo, hi = [], [], []
        for o in objects:
            row = r["per_object"].get(o)
            c = row["clearance"] if row else {"n": 0}
            rate = c["rate"] if c["n"] else np.nan
            rates.append(100 * rate)
            # Clipped at 0: at a rate of 1 the interval's top equals it up to rounding.
            lo.append(max(0.0, 100 * (rate - c["ci95"][0])) if c["n"] else 0)
            hi.append(max(0.0, 100 * (c["ci95"][1] - rate)) if c["n"] else 0)
        ax.bar(np.arange(len(objects)) + k * w, rates, w, yerr=[lo, hi], capsize=2, label=source)
    ax.set_xticks(
        np.arange(len(objects)) + 0.4 - w / 2, objects, rotation=60, ha="right", fontsize=8
    )
    ax.set(ylabel="picked (%)", ylim=(0, 105), title="clearance per object (95% CI)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_report(episodes: list[dict], command: str, out: Path) -> str:
    """grasp_results.md, .json and the plot in `out`; returns the markdown."""
    results = aggregate(episodes)
    first = episodes[0]["config"]
    seeds = sorted({e["config"]["seed"] for e in episodes})
    placement = first.get("placement", "drop")
    title = (
        f"Grasping on {first['scene']}"
        + (f" ({placement}, {first['n_objects']} objects)" if placement != "drop" else "")
        + f", {len(seeds)} episodes from seed {seeds[0]}, "
        f"robot {first['robot']}, hand {first.get('hand', 'franka')}, masks {first['masks']}"
    )
    out.mkdir(parents=True, exist_ok=True)
    paired = paired_attempts(episodes)
    md = markdown(results, title, paired)
    data = json.dumps(
        {"command": command, "results": results, "paired": paired, "episodes": episodes}, indent=1
    )
    for name, text in (("grasp_results.json", data), ("grasp_results.md", md)):
        tmp = out / f"{name}.tmp"
        tmp.write_text(text)
        os.replace(tmp, out / name)  # a stop never leaves half a report
    plot(results, out / "grasp_success.png")
    return md
