"""Where one object's segmentation errors lie: how far from its true outline, which class took
its pixels, and what a perfect map at the network's resolution would score.

    python -m perception.segmentation.errors --data DIR --object 037_scissors [--split test]
        [--frames 60] [--checkpoint W] [--out FILE.json [--force]]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.errors import PerceptionError
from perception.segmentation import guided_settings
from scenes.outputs import refuse_overwrite


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.segmentation.errors", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--object", required=True, help="object name, such as 037_scissors")
    p.add_argument("--frames", type=int, default=60, help="frames showing the object")
    p.add_argument("--min-pixels", type=int, default=500, help="skip frames where it is smaller")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped weights")
    p.add_argument("--out", type=Path, default=None, help="also write the numbers as JSON")
    p.add_argument("--force", action="store_true", help="replace an earlier --out file")
    guided_settings.add_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.out and refuse_overwrite(args.out.parent, (args.out.name,), args.force):
        return 2
    from perception.data.bop import atomic_write_json
    from perception.segmentation.error_analysis import ErrorAnalysisConfig, analyse, describe

    cfg = ErrorAnalysisConfig(
        data=args.data,
        object=args.object,
        split=args.split,
        frames=args.frames,
        min_pixels=args.min_pixels,
        checkpoint=args.checkpoint,
        guided=guided_settings.from_options(
            args.no_guided_filter, args.guided_radius, args.guided_eps
        ),
    )
    try:
        result = analyse(cfg)
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(describe(result))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
