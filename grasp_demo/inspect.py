"""Read a grasping recording back with rerun's own API and say what it holds.

python -m grasp_demo.inspect FILE.rrd
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class RecordingContents:
    entities: dict[str, dict[str, int]] = field(default_factory=dict)  # path -> timeline -> rows
    static: set[str] = field(default_factory=set)
    summary: dict | None = None

    def frames(self, entity: str, timeline: str = "step") -> int:
        return self.entities.get(entity, {}).get(timeline, 0)


def read_recording(path: Path) -> RecordingContents:
    import rerun.chunk as rc

    if not Path(path).exists():
        raise FileNotFoundError(f"{path} does not exist")
    out = RecordingContents()
    for chunk in rc.RrdReader(str(path)).stream():
        entity = chunk.entity_path
        if entity.startswith("/__"):
            continue  # rerun's own properties
        if chunk.is_static:
            out.static.add(entity)
            if entity == "/episode/summary_json":
                batch = chunk.to_record_batch()
                text = batch.column("TextDocument:text").to_pylist()[-1]
                out.summary = json.loads(text[0] if isinstance(text, list) else text)
            continue
        per = out.entities.setdefault(entity, {})
        for timeline in chunk.timeline_names:
            per[timeline] = per.get(timeline, 0) + chunk.num_rows
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m grasp_demo.inspect", description=__doc__.splitlines()[0]
    )
    p.add_argument("recording", type=Path)
    args = p.parse_args(argv)
    try:
        rec = read_recording(args.recording)
    except (FileNotFoundError, OSError, ValueError) as exc:
        print(f"error: cannot read {args.recording}: {exc}", file=sys.stderr)
        return 2
    print(f"{args.recording}: {len(rec.entities)} entities over time, {len(rec.static)} static")
    print(f"{'entity':48s} {'sim_time':>9s} {'step':>7s}")
    for entity in sorted(rec.entities):
        t = rec.entities[entity]
        print(f"{entity:48s} {t.get('sim_time', 0):9d} {t.get('step', 0):7d}")
    for entity in sorted(rec.static):
        print(f"{entity:48s} {'static':>9s}")
    if rec.summary:
        print("\nper object:")
        for pick in rec.summary["picks"]:
            print(f"  {pick['object']:24s} {pick['outcome']:12s} {pick['reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
