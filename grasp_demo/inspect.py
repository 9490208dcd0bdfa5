"""Read a grasping recording back with rerun's own reader and say what it holds: its entities
over time, its static meshes, the layout it opens in, and the episode's outcome.

python -m grasp_demo.inspect FILE.rrd
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m grasp_demo.inspect", description=__doc__.splitlines()[0]
    )
    p.add_argument("recording", type=Path)
    args = p.parse_args(argv)
    from grasp_demo.recording.reader import read_recording

    try:
        rec = read_recording(args.recording)
    except (FileNotFoundError, OSError, ValueError, RuntimeError) as exc:  # rerun: not a recording
        print(f"error: cannot read {args.recording}: {exc}", file=sys.stderr)
        return 2
    print(f"{args.recording}: {len(rec.entities)} entities over time, {len(rec.static)} static")
    print(f"{'entity':52s} {'sim_time':>9s} {'step':>7s}")
    for entity in sorted(rec.entities):
        t = rec.entities[entity]
        print(f"{entity:52s} {t.get('sim_time', 0):9d} {t.get('step', 0):7d}")
    textured = sum(m["textured"] for m in rec.meshes.values())
    print(f"\nmeshes: {len(rec.meshes)} static ({textured} textured)")
    for entity in sorted(rec.meshes):
        m = rec.meshes[entity]
        print(f"  {entity:50s} {m['vertices']:6d} vertices{'  textured' if m['textured'] else ''}")
    print(f"\nlayout: {', '.join(rec.views) if rec.views else 'none (the viewer chooses one)'}")
    if rec.summary:
        print("\nper object:")
        for pick in rec.summary["picks"]:
            print(f"  {pick['object']:24s} {pick['outcome']:12s} {pick['reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
