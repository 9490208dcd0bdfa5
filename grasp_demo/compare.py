"""Several grasp evaluations side by side: clearance per placement, hand and pose source.

    python -m grasp_demo.compare NAME=DIR [NAME=DIR ...] --out DIR [--title TEXT] [--force]

Each DIR holds a `grasp_demo.evaluate` report (grasp_results.json); NAME labels its bars.
Writes comparison.md, comparison.json and comparison.png to --out.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from scenes.outputs import command_line, refuse_overwrite


def _named(item: str) -> tuple[str, Path]:
    name, sep, folder = item.partition("=")
    if not sep or not name or not folder:
        raise argparse.ArgumentTypeError(f"{item!r}: expected NAME=DIR, e.g. pile=grasp_eval")
    return name, Path(folder)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m grasp_demo.compare", description=__doc__)
    p.add_argument("evaluations", nargs="+", type=_named, metavar="NAME=DIR")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--title", default="Clearance per hand and pose source")
    p.add_argument("--force", action="store_true", help="replace an earlier comparison")
    args = p.parse_args(argv)
    from grasp_demo.evaluation import comparison

    missing = [str(d) for _, d in args.evaluations if not (d / "grasp_results.json").exists()]
    if missing:
        print(
            f"error: no grasp_results.json in {', '.join(missing)}: give the --out folders of "
            "grasp_demo.evaluate",
            file=sys.stderr,
        )
        return 2
    if refuse_overwrite(args.out, comparison.OUTPUTS, args.force):
        return 2
    table = [
        r for name, d in args.evaluations for r in comparison.rows(name, d / "grasp_results.json")
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    md = comparison.markdown(table)
    (args.out / "comparison.md").write_text(md)
    (args.out / "comparison.json").write_text(
        json.dumps({"command": command_line(), "rows": [asdict(r) for r in table]}, indent=1)
    )
    comparison.plot(table, args.out / "comparison.png", args.title)
    print(md)
    print(f"wrote {', '.join(comparison.OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
