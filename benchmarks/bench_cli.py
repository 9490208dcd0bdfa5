"""How long every command takes to answer `--help` and an argument error, as whole processes
(`python -m MODULE ...`, the interpreter's start included), before anything heavy loads.

    python benchmarks/bench_cli.py [--repeats 5] [--out benchmarks/results/cli.json]
        [--before COMMIT]

Every module of scenes, perception and grasp_demo with a `__main__` block is a command. Each is
run `--repeats` times with `--help` and with `--no-such-flag` (argparse's error, exit status 2),
alternately; the table gives the median and the slowest. With `--before COMMIT` the same is
measured in a worktree of that commit too, interleaved, for a before-and-after table.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from report import cpu_name, write_json

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("scenes", "perception", "grasp_demo")
LIMIT_S = 1.0  # what issue 47 asks of every command on the 2-core machine


def commands(root: Path = ROOT) -> list[str]:
    """Every module of the project that runs as `python -m MODULE`."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            if 'if __name__ == "__main__":' in path.read_text():
                found.append(".".join(path.relative_to(root).with_suffix("").parts))
    return found


def seconds(root: Path, module: str, flag: str) -> float:
    env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", module, flag], cwd=root, env=env, capture_output=True, timeout=120
    )
    elapsed = time.perf_counter() - start
    expected = 0 if flag == "--help" else 2
    if done.returncode != expected:
        raise RuntimeError(f"{module} {flag}: exit status {done.returncode}, not {expected}")
    return elapsed


def measure(roots: dict[str, Path], repeats: int) -> dict:
    """{label: {module: {flag: [seconds...]}}}, the labels' runs interleaved."""
    mods = {label: commands(root) for label, root in roots.items()}
    out: dict = {
        label: {m: {"--help": [], "--no-such-flag": []} for m in ms} for label, ms in mods.items()
    }
    for _ in range(repeats):
        for module in sorted(set().union(*mods.values())):
            for flag in ("--help", "--no-such-flag"):
                for label, root in roots.items():
                    if module in mods[label]:
                        out[label][module][flag].append(seconds(root, module, flag))
    return out


def summarise(times: dict) -> dict:
    return {
        label: {
            m: {
                flag: {"median_s": statistics.median(v), "max_s": max(v), "n": len(v)}
                for flag, v in flags.items()
            }
            for m, flags in mods.items()
        }
        for label, mods in times.items()
    }


def table(summary: dict) -> str:
    labels = list(summary)
    head = "| command | " + " | ".join(
        f"{label}: --help | {label}: argument error" for label in labels
    )
    lines = [head + " |", "|---|" + "---:|---:|" * len(labels)]
    for m in sorted(set().union(*(s.keys() for s in summary.values()))):
        cells = []
        for label in labels:
            row = summary[label].get(m)
            for flag in ("--help", "--no-such-flag"):
                cells.append(
                    f"{row[flag]['median_s']:.2f} s (max {row[flag]['max_s']:.2f})" if row else "-"
                )
        lines.append(f"| `{m}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--before", help="also measure this commit (a temporary git worktree)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/cli.json")
    args = p.parse_args()
    roots = {"now": ROOT}
    with tempfile.TemporaryDirectory() as tmp:
        if args.before:
            before = Path(tmp) / "before"
            subprocess.run(
                ["git", "worktree", "add", "--detach", str(before), args.before],
                cwd=ROOT,
                check=True,
                capture_output=True,
            )
            roots = {args.before: before, "now": ROOT}
        try:
            summary = summarise(measure(roots, args.repeats))
        finally:
            if args.before:
                subprocess.run(["git", "worktree", "remove", "--force", str(before)], cwd=ROOT)
    print(table(summary))
    now = summary["now"]
    slowest = max(max(f["max_s"] for f in flags.values()) for flags in now.values())
    medians = [f["median_s"] for flags in now.values() for f in flags.values()]
    print(
        f"\nnow: {len(now)} commands; median of the medians {statistics.median(medians):.2f} s, "
        f"slowest run {slowest:.2f} s (asked: under {LIMIT_S:.0f} s)"
    )
    write_json(
        args.out,
        {
            "benchmark": "cli",
            "machine": {"cpu": cpu_name(), "cores": os.cpu_count()},
            "python": sys.version.split()[0],
            "repeats": args.repeats,
            "commands": summary,
            "limit_s": LIMIT_S,
            "slowest_s": slowest,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
