"""Export the embedded object set in the YCB-Video model layout.

python -m scenes.export_models --out DIR [--objects 025_mug 024_bowl]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scenes.errors import SceneError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m scenes.export_models", description=__doc__.splitlines()[0]
    )
    p.add_argument("--out", type=Path, required=True, help="writes OUT/models/<name>/...")
    p.add_argument("--objects", nargs="*", default=None, help="a subset (default: all 21)")
    p.add_argument("--force", action="store_true", help="overwrite existing model folders")
    args = p.parse_args(argv)
    from scenes.objects.object_set import ObjectSet
    from scenes.objects.ycb_layout import write_models

    objects = ObjectSet.embedded()
    try:
        names = args.objects or objects.names
        models = [objects.get(n) for n in names]
        root = write_models(models, args.out, overwrite=args.force)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {len(models)} models to {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
