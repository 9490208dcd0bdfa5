"""Gather grasp experience: each candidate's holds and slips in evaluations run with the
simulator's poses, written as a file the planner reads (`--grasp-experience FILE`).

    python -m grasp_demo.experience runs/exp_pile runs/exp_packed --out FILE

Run the evaluations on seeds that no report uses (the shipped file's: 10000 on), so that a
report's seeds stay held out.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("reports", type=Path, nargs="+", help="grasp_demo.evaluate output folders")
    p.add_argument("--out", type=Path, required=True, help="the experience file to write")
    p.add_argument(
        "--models",
        type=Path,
        default=None,
        help="the object models the evaluations ran on (default: the embedded objects)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out")
    args = p.parse_args(argv)
    journals = [r / "episodes.jsonl" for r in args.reports]
    missing = [str(j) for j in journals if not j.is_file()]
    if missing:
        p.error(f"no episodes journal in {', '.join(missing)}: pass grasp_demo.evaluate folders")
    if args.out.exists() and not args.force:
        p.error(f"{args.out} exists: pass --force to replace it, or choose another file")

    from grasp_demo.hands import make_hand
    from grasp_demo.planning.experience import GraspExperience, grasp_digest, trials
    from scenes.objects.object_set import ObjectSet

    episodes = [json.loads(line) for j in journals for line in j.read_text().splitlines() if line]
    found = trials(episodes)
    if not found:
        p.error("the journals hold no attempt with the simulator's poses (--pose-source oracle)")
    models = ObjectSet.load(args.models)
    commands = []
    for r in args.reports:
        report = r / "grasp_results.json"
        if report.is_file():
            command = json.loads(report.read_text()).get("command", str(r)).split()
            # reports from before scenes.outputs.command_line hold the module's file path
            if command and command[0].endswith("grasp_demo/evaluate.py"):
                command[:1] = ["python", "-m", "grasp_demo.evaluate"]
            commands.append(" ".join(command))
    experience = GraspExperience(source="; ".join(commands) or ", ".join(map(str, args.reports)))
    digests: dict[tuple[str, str], str] = {}
    for t in found:
        if t.name not in models.names:
            p.error(f"{t.name} is not among the models; pass --models with the evaluations' own")
        if (t.hand, t.name) not in digests:
            digests[t.hand, t.name] = grasp_digest(make_hand(t.hand).grasps(models.get(t.name)))
        experience.add(t.hand, t.name, digests[t.hand, t.name], t.candidate, t.held)
    experience.save(args.out)
    for hand, objects in sorted(experience.hands.items()):
        held = sum(sum(o.held.values()) for o in objects.values())
        n = sum(o.trials for o in objects.values())
        print(f"{hand}: {n} trials of {len(objects)} objects, {held} held")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
