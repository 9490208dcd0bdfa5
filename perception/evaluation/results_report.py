"""The project's results report: the paper's Tables I and III, the occlusion figure and the
depth-noise table on our rendered test split (the command is `python -m perception.results`).

Writes OUT/results.md and OUT/results/ (results.json, occlusion.png, per_object.png). Each
evaluation is a job run on its own core; its per-instance errors are kept in --work (by the
checkpoint's content), so a stopped report resumes and a rerun after new weights redoes only
what changed. The ablation's six runs are trained by `python -m perception.ablation`.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from perception.evaluation import pose_evaluation as evaluate
from perception.evaluation.pose_evaluation import EvalConfig, confidence_lines, run_methods
from perception.evaluation.verified_evaluation import ICP_VERIFIED
from perception.nn import checkpoint
from perception.segmentation.guided_settings import DEFAULT as DEFAULT_GUIDED
from perception.segmentation.mask_source import pipeline_key
from perception.shipped import SEGMENTATION as SHIPPED_SEGMENTATION
from perception.shipped import WEIGHTS
from perception.verification.verifier import VerifierConfig
from scenes import machine
from scenes.outputs import command_line

# The paper's Table III (LineMOD ADD(S), %): the ordering the ablation is compared with.
PAPER_ABLATION = {
    ("els", False): 91.4,
    ("con", False): 92.5,
    ("lrbp", False): 92.8,
    ("els", True): 96.0,
    ("con", True): 97.0,
    ("lrbp", True): 97.2,
}
ENCODINGS = ("els", "con", "lrbp")
NAMES = {"wposenet": "W-PoseNet", "densefusion": "DenseFusion"}


@dataclass(frozen=True)
class Job:
    """One evaluation: an estimator (and refiner) over the test split under one condition."""

    name: str
    checkpoint: str | None
    refiner: str | None
    icp: bool
    masks: str = "oracle"
    depth_noise: bool = False
    verify: bool = False  # the method followed by verification against the image (whole frames)

    @property
    def icp_baseline(self) -> bool:
        """ICP from coarse starts, no network: its own job, so new weights do not redo it."""
        return self.icp and self.checkpoint is None


def _digest(path: str | None) -> str | None:
    return None if path is None else checkpoint.digest(path)


def _job_key(job: Job, data: Path, split: str, iterations: int) -> str:
    ident = {
        **asdict(job),
        "checkpoint": _digest(job.checkpoint),
        "refiner": _digest(job.refiner),
        "data": str(data.resolve()),
        "split": split,
        "iterations": iterations,
        "frames": len(list((data / split).glob("*/rgb/*"))),
        "rows": 2,  # the version of what a job's rows hold: bump when that changes
    }
    if job.verify:  # verified poses depend on the verifier's settings
        ident["verifier"] = repr(VerifierConfig())
    if job.masks == "learned":  # the masks depend on the segmentation and its pipeline
        ident["segmentation"] = _digest(str(SHIPPED_SEGMENTATION))
        ident["mask_pipeline"] = pipeline_key(DEFAULT_GUIDED)  # the jobs' LearnedMasks
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


def _run_job(task: tuple) -> tuple[str, str]:
    job, data, split, iterations, path = task
    import torch

    torch.set_num_threads(1)  # one job per core
    torch.set_flush_denormal(True)
    cfg = EvalConfig(
        data=Path(data),
        split=split,
        checkpoint=Path(job.checkpoint) if job.checkpoint else None,
        refiner=Path(job.refiner) if job.refiner else None,
        iterations=iterations,
        icp=job.icp,
        coarse_icp=job.icp_baseline,
        masks=job.masks,
        depth_noise=job.depth_noise,
        progress=False,
        verify=job.verify,
    )
    if job.verify:
        from perception.evaluation.verified_evaluation import run_verified

        run = run_verified(cfg, torch.device("cpu"))
    else:
        run = run_methods(cfg, torch.device("cpu"))
    tmp = Path(path).with_suffix(".tmp")
    tmp.write_text(json.dumps(run))
    os.replace(tmp, path)
    return job.name, path


def _load_run(path: Path) -> dict:
    run = json.loads(path.read_text())
    # JSON turned the integer object ids used as keys into strings.
    run["models"] = {int(k): tuple(v) for k, v in run["models"].items()}
    run["missing"] = {int(k): v for k, v in run["missing"].items()}
    return run


def run_jobs(
    jobs: list[Job], data: Path, split: str, iterations: int, work: Path, workers: int
) -> dict[str, dict]:
    work.mkdir(parents=True, exist_ok=True)
    paths = {j.name: work / f"{j.name}_{_job_key(j, data, split, iterations)}.json" for j in jobs}
    # The coarse ICP baselines take longest: starting them first keeps every worker busy.
    todo = sorted(
        (j for j in jobs if not paths[j.name].exists()),
        key=lambda j: not j.icp_baseline,
    )
    if todo:
        from tqdm import tqdm

        tasks = [(j, str(data), split, iterations, str(paths[j.name])) for j in todo]
        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), unit="job", desc="evaluations")
        if workers <= 1 or len(todo) == 1:
            for t in tasks:
                bar.set_postfix_str(t[0].name)
                _run_job(t)
                bar.update(1)
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(min(workers, len(todo)), maxtasksperchild=1) as pool:
                for name, _ in pool.imap_unordered(_run_job, tasks):
                    bar.set_postfix_str(name)
                    bar.update(1)
        bar.close()
    return {j.name: _load_run(paths[j.name]) for j in jobs}


def _rename(run: dict, names: dict[str, str]) -> dict:
    out = dict(run)
    out["methods"] = [names.get(m, m) for m in run["methods"]]
    out["errors"] = {names.get(m, m): v for m, v in run["errors"].items()}
    out["times"] = {names.get(m, m): v for m, v in run["times"].items()}
    return out


def _combine(runs: list[dict]) -> dict:
    """Methods of several runs over the same instances, as one run."""
    merged = {**runs[0], "methods": [], "errors": {}, "times": {}, "missing_by_method": {}}
    for run in runs:
        for m in run["methods"]:
            merged["methods"].append(m)
            merged["errors"][m] = run["errors"][m]
            merged["times"][m] = run["times"][m]
            merged["missing_by_method"][m] = run["missing"]
    return merged


def _method_names(arch: str, iterations: int) -> dict[str, str]:
    n = NAMES[arch]
    return {
        arch: n,
        f"{arch} + refiner x{iterations}": f"{n} + refiner",
        f"{arch} + ICP": f"{n} + refiner + ICP",
        f"{arch} + refiner x{iterations} + verification": f"{n} + refiner + verification",
    }


VERIFIED_NAMES = {"ICP (coarse start)": "ICP", ICP_VERIFIED: "ICP + verification"}


def table_one(runs: list[dict], iterations: int) -> dict:
    """W-PoseNet, DenseFusion and ICP side by side, under one condition."""
    renamed = []
    for run in runs:
        arch = next((a for a in NAMES if any(m.startswith(a) for m in run["methods"])), None)
        names = _method_names(arch, iterations) if arch else VERIFIED_NAMES
        renamed.append(_rename(run, names))
    return _combine(renamed)


def _object_table(summary: dict, methods: list[str]) -> list[str]:
    head = "| object | " + " | ".join(methods) + " |"
    lines = [
        head,
        "|---|" + "---:|" * len(methods),
    ]
    for o in summary["objects"]:
        cells = []
        for m in methods:
            v = summary["methods"][m]["per_object"].get(o["name"])
            cells.append(f"{v['adds_auc']:.1f} / {v['add_s_auc']:.1f}" if v else "")
        sym = " (sym)" if o["symmetric"] else ""
        lines.append(f"| {o['name']}{sym} | " + " | ".join(cells) + " |")
    cells = []
    for m in methods:
        v = summary["methods"][m]["mean_over_objects"]
        cells.append(f"**{v['adds_auc']:.1f} / {v['add_s_auc']:.1f}**")
    lines.append("| **mean over objects** | " + " | ".join(cells) + " |")
    cells = []
    for m in methods:
        ms = summary["methods"][m]["ms_per_object"]
        cells.append(f"{ms:.1f}" if ms is not None else "")
    lines.append("| ms per object (1 thread) | " + " | ".join(cells) + " |")
    return lines


def _means(summary: dict, method: str) -> tuple[float, float]:
    v = summary["methods"][method]["mean_over_objects"]
    return v["adds_auc"], v["add_s_auc"]


def _verdict(summary: dict) -> list[str]:
    wr, dr = "W-PoseNet + refiner", "DenseFusion + refiner"
    if wr not in summary["methods"]:
        return []
    adds, add_s = _means(summary, wr)
    lines = [
        f"- W-PoseNet with refinement: ADD-S AUC {adds:.1f} (target 95), ADD(S) AUC "
        f"{add_s:.1f} (target 90): "
        + ("both targets met." if adds >= 95 and add_s >= 90 else "**target not met**.")
    ]
    if dr in summary["methods"]:
        d_adds, d_add_s = _means(summary, dr)
        beats = adds > d_adds and add_s > d_add_s
        lines.append(
            f"- DenseFusion with refinement: {d_adds:.1f} / {d_add_s:.1f}: W-PoseNet "
            + ("beats it on both." if beats else "**does not beat it on both**.")
        )
    return lines


def ablation_section(runs: dict[tuple[str, bool], dict]) -> tuple[list[str], dict]:
    if not runs:
        return [
            "Not run: train the six runs with `python -m perception.ablation`, then rerun "
            "this command with `--ablation`.",
        ], {}
    any_run = next(iter(runs.values()))
    objects = [o["name"] for o in any_run["objects"]]
    scores = {}
    for key, run in runs.items():
        s = evaluate.summarize(run)["methods"][run["methods"][0]]["mean_over_objects"]
        scores[key] = s
    lines = [
        f"Objects: {len(objects)} ({', '.join(objects)}).",
        "",
        "Cells are ADD-S AUC / ADD(S) AUC (%).",
        "",
        "| pair encoding | without DCM | with DCM | paper ADD(S), without / with DCM |",
        "|---|---:|---:|---:|",
    ]

    def cell(v: dict | None) -> str:
        return f"{v['adds_auc']:.1f} / {v['add_s_auc']:.1f}" if v else "not trained"

    for enc in ENCODINGS:
        lines.append(
            f"| {enc.upper()} | {cell(scores.get((enc, False)))} | "
            f"{cell(scores.get((enc, True)))} | "
            f"{PAPER_ABLATION[(enc, False)]} / {PAPER_ABLATION[(enc, True)]} |"
        )
    findings = []
    if len(scores) == 6:
        for dcm in (False, True):
            order = sorted(ENCODINGS, key=lambda e: scores[(e, dcm)]["add_s_auc"])
            paper = sorted(ENCODINGS, key=lambda e: PAPER_ABLATION[(e, dcm)])
            ours = " < ".join(e.upper() for e in order)
            setting = "with DCM" if dcm else "without DCM"
            if order == paper:
                findings.append(f"- {setting}: {ours}, the paper's ordering.")
            else:
                findings.append(
                    f"- {setting}: {ours}; **the paper's ordering "
                    f"({' < '.join(e.upper() for e in paper)}) is not reproduced**."
                )
        for enc in ENCODINGS:
            gain = scores[(enc, True)]["add_s_auc"] - scores[(enc, False)]["add_s_auc"]
            if round(gain, 1) > 0:
                verb = "raises"
            elif round(gain, 1) == 0:
                verb = "**leaves unchanged**"
            else:
                verb = "**lowers**"
            findings.append(
                f"- DCM {verb} {enc.upper()}'s "
                f"ADD(S) AUC ({gain:+.1f}; the paper: "
                f"{PAPER_ABLATION[(enc, True)] - PAPER_ABLATION[(enc, False)]:+.1f})."
            )
    return lines + [""] + findings, {f"{e}{'+dcm' if d else ''}": s for (e, d), s in scores.items()}


def _weights(folder: Path, name: str) -> str | None:
    p = folder / name
    return str(p) if p.exists() else None


def build_jobs(
    weights: Path, ablation: Path | None, learned: bool, verify: bool = True
) -> tuple[list[Job], dict]:
    wp, wr = _weights(weights, "wposenet.pt"), _weights(weights, "refiner.pt")
    dp, dr = _weights(weights, "densefusion.pt"), _weights(weights, "densefusion_refiner.pt")
    if wp is None:
        raise FileNotFoundError(
            f"no W-PoseNet weights at {weights / 'wposenet.pt'}: train them "
            "(python -m perception.train) and export them (python -m perception.export_weights)"
        )
    conditions = [("oracle", "oracle", False), ("noise", "oracle", True)]
    if learned:
        conditions.insert(1, ("learned", "learned", False))
    jobs, table = [], {}
    for cond, masks, noise in conditions:
        table[cond] = [f"wposenet_{cond}"]
        jobs.append(Job(f"wposenet_{cond}", wp, wr, True, masks, noise))
        if dp is not None:
            table[cond].append(f"densefusion_{cond}")
            jobs.append(Job(f"densefusion_{cond}", dp, dr, False, masks, noise))
        table[cond].append(f"icp_{cond}")
        jobs.append(Job(f"icp_{cond}", None, None, True, masks, noise))
        if verify:  # verification after the network and refiner, and after ICP alone
            table[cond] += [f"wposenet_verify_{cond}", f"icp_verify_{cond}"]
            jobs.append(Job(f"wposenet_verify_{cond}", wp, wr, False, masks, noise, True))
            jobs.append(Job(f"icp_verify_{cond}", None, None, True, masks, noise, True))
    abl = {}
    if ablation is not None:
        for enc in ENCODINGS:
            for dcm in (False, True):
                ck = ablation / f"{enc}{'_dcm' if dcm else ''}" / "best.pt"
                if ck.exists():
                    name = f"ablation_{enc}{'_dcm' if dcm else ''}"
                    jobs.append(Job(name, str(ck), None, False))
                    abl[(enc, dcm)] = name
    return jobs, {"table": table, "ablation": abl}


def _budget(checkpoints: list[str]) -> str:
    """The ablation runs' training budget, read from their checkpoints."""
    seen = set()
    for path in checkpoints:
        ck = checkpoint.load(path)
        seen.add((ck["train"]["steps"], ck["train"]["batch"]))
    budgets = ", ".join(f"{steps} steps of batch {batch}" for steps, batch in sorted(seen))
    return f"Budget: {budgets} per variant" + (
        " (**the runs' budgets differ**)." if len(seen) > 1 else "; checkpoint chosen on val."
    )


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _card(path: str | None) -> str:
    if path is None:
        return "not shipped"
    import torch

    ck = torch.load(path, map_location="cpu", weights_only=True)
    return f"step {ck.get('step')}, {Path(path).name}"


@dataclass(frozen=True)
class ReportConfig:
    """The results report: which split, where it goes, which weights and ablation runs."""

    data: Path
    out: Path = Path("docs")
    split: str = "test"
    work: Path = Path("eval/results_jobs")  # finished evaluation jobs, reused by content
    ablation: Path | None = None  # folder of the ablation's six runs
    workers: int = 1
    iterations: int = 2  # refinement iterations
    weights: Path = WEIGHTS
    verify: bool = True  # add the verified methods (the slowest jobs)


TITLES = {
    "oracle": "Table I analogue: oracle masks (the renderer's)",
    "learned": "Table I analogue: learned masks (the shipped segmentation network, "
    "outlines refined by the guided filter)",
    "noise": "Table I analogue: oracle masks, depth through the sensor noise model",
}


def _rendered_by(data: Path, split: str) -> str:
    """The command that rendered the split, from the generation record beside it."""
    record = data / f"generation_{split}.json"
    if not record.exists():
        return "`python -m perception.splits --out data/synth` renders one"
    gen = json.loads(record.read_text())
    models = f" --models {gen['models']}" if gen.get("models") else ""
    return (
        f"rendered by `python -m perception.generate --out {data} --split {split} "
        f"--seed {gen['seed']} --frames {gen['frames']}{models}`"
    )


def _header(cfg: ReportConfig) -> list[str]:
    n_frames = len(list((cfg.data / cfg.split).glob("*/rgb/*")))
    return [
        "# Results: W-PoseNet on rendered ycb_table scenes",
        "",
        f"Regenerated by `python -m perception.results --data {cfg.data} --out {cfg.out}"
        + (f" --ablation {cfg.ablation}" if cfg.ablation else "")
        + f"` from the weights in `{_shown(cfg.weights)}` (model card beside them) on the "
        f"held-out `{cfg.split}` split ({n_frames} frames, seeds never used in training; "
        f"{_rendered_by(cfg.data, cfg.split)}). Cells are "
        "**ADD-S AUC / ADD(S) AUC** (%, thresholds 0-10 cm, as in the paper's Table I); "
        "instances at least 10% visible; one too sparse to estimate counts as a failure. "
        "ICP is point-to-plane ICP from 24 coarse orientations at the cloud's centroid; "
        "'+ refiner + ICP' runs ICP from the refined pose; '+ verification' ends with "
        "verification against the image (docs/verification.md). Times are per object on one "
        f"thread of {machine.describe()}.",
        "",
    ]


def _tables(runs: dict, plan: dict, iterations: int, payload: dict) -> tuple[list[str], tuple]:
    """The Table I analogues, and the oracle-mask run and summary for the figures."""
    lines, oracle_run = [], None
    for cond, names in plan["table"].items():
        run = table_one([runs[n] for n in names], iterations)
        summary = evaluate.summarize(run)
        methods = list(run["methods"])
        lines += [f"## {TITLES[cond]}", ""] + _object_table(summary, methods) + [""]
        if cond == "oracle":
            lines += _verdict(summary) + [""]
            oracle_run = (run, summary)
        confidence = confidence_lines(summary)
        if confidence:
            lines += [
                "How often the verified poses' confidence flag is right (a pose is confident when "
                "its score beats the best rival pose's by more than the margin):",
                *confidence,
                "",
            ]
        payload["tables"][cond] = {
            m: {
                "mean_over_objects": summary["methods"][m]["mean_over_objects"],
                "per_object": summary["methods"][m]["per_object"],
                "ms_per_object": summary["methods"][m]["ms_per_object"],
                **(
                    {"confidence": summary["methods"][m]["confidence"]}
                    if "confidence" in summary["methods"][m]
                    else {}
                ),
            }
            for m in methods
        }
    return lines, oracle_run


def _occlusion_section(oracle_run: tuple, fig_dir: Path, payload: dict) -> list[str]:
    run, summary = oracle_run
    evaluate.occlusion_plot(run, fig_dir / "occlusion.png", "oracle masks")
    evaluate.per_object_plot(summary, fig_dir / "per_object.png", "oracle masks")
    payload["occlusion"] = {m: evaluate.occlusion_curve(run["errors"][m]) for m in run["methods"]}
    return [
        "## Accuracy against occlusion",
        "",
        "![ADD(S) < 2 cm against the invisible share of the surface](results/occlusion.png)",
        "",
        "![ADD(S) AUC per object](results/per_object.png)",
        "",
    ]


def _ablation_lines(runs: dict, plan: dict, jobs: list[Job], payload: dict) -> list[str]:
    abl_lines, payload["ablation"] = ablation_section(
        {k: runs[v] for k, v in plan["ablation"].items()}
    )
    if plan["ablation"]:
        names = set(plan["ablation"].values())
        abl_lines = [_budget([j.checkpoint for j in jobs if j.name in names]), ""] + abl_lines
    return [
        "## Table III analogue: the ablation",
        "",
        "Six W-PoseNet variants (element-wise sum, concatenation and LRBP pair encodings, "
        "each without and with the DCM loss), each trained by `python -m perception.ablation` "
        "on the same reduced budget, the same data and seed; no refinement. The paper's "
        "numbers are its LineMOD ADD(S) accuracy, a different measure on other data: compare "
        "orderings, not values. One seed per variant: differences of a point or two may be "
        "noise.",
        "",
        *abl_lines,
        "",
    ]


def report(cfg: ReportConfig) -> str:
    """Evaluate (or reuse) every job, write OUT/results.md and OUT/results/; the markdown."""
    # Learned masks come from the shipped segmentation network, whichever pose weights.
    learned = (WEIGHTS / "segmentation.pt").exists()
    jobs, plan = build_jobs(cfg.weights, cfg.ablation, learned, cfg.verify)
    runs = run_jobs(jobs, cfg.data, cfg.split, cfg.iterations, cfg.work, cfg.workers)
    fig_dir = cfg.out / "results"
    fig_dir.mkdir(parents=True, exist_ok=True)
    payload: dict = {"command": command_line(), "tables": {}}
    tables, oracle_run = _tables(runs, plan, cfg.iterations, payload)
    lines = _header(cfg) + tables
    if oracle_run is not None:
        lines += _occlusion_section(oracle_run, fig_dir, payload)
    lines += _ablation_lines(runs, plan, jobs, payload)
    payload["weights"] = {
        k: _card(_weights(cfg.weights, k))
        for k in ("wposenet.pt", "refiner.pt", "densefusion.pt", "densefusion_refiner.pt")
    }
    (fig_dir / "results.json").write_text(json.dumps(payload, indent=1))
    md = "\n".join(lines) + "\n"
    (cfg.out / "results.md").write_text(md)
    return md
