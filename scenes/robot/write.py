"""Writes the embedded Panda as an MJCF file: `python -m scenes.robot.write --out DIR`."""

from __future__ import annotations

import argparse
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m scenes.robot.write", description=__doc__)
    parser.add_argument("--out", type=Path, required=True, help="folder for panda.xml")
    parser.add_argument("--force", action="store_true", help="overwrite an existing panda.xml")
    args = parser.parse_args(argv)
    path = args.out / "panda.xml"
    if path.exists() and not args.force:
        parser.error(f"{path} exists; pass --force to overwrite it")
    from scenes.robot.panda import build_panda_spec

    args.out.mkdir(parents=True, exist_ok=True)
    spec = build_panda_spec()
    spec.compile()  # to_xml needs a compiled spec
    path.write_text(spec.to_xml())
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
