"""Turn a training checkpoint into shippable weights: the network, its configuration, its object
set and how it was trained, without the optimiser state.

    python -m perception.export_weights --checkpoint runs/seg/best.pt \
        --out perception/weights/segmentation.pt
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.export_weights", description=__doc__.splitlines()[0]
    )
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--force", action="store_true", help="replace existing weights")
    p.add_argument("--half", action="store_true", help="half-precision weights (half the size)")
    args = p.parse_args(argv)
    if args.out.exists() and not args.force:
        print(f"error: {args.out} exists; pass --force to replace it", file=sys.stderr)
        return 2
    from perception.nn import checkpoint

    try:
        written = checkpoint.export(args.checkpoint, args.out, half=args.half)
    except checkpoint.CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    size = args.out.stat().st_size / 1e6
    print(
        f"wrote {args.out} ({size:.1f} MB, {written['architecture']}, step {written.get('step')})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
