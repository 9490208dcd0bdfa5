"""Render a recording in the rerun viewer, as a person would see it on opening it, to a PNG,
on a machine without a display (a virtual X screen and Mesa's software Vulkan driver).

python -m grasp_demo.screenshot FILE.rrd OUT.png [--size 1600x1000] [--scale 0.5]

Needs the Debian packages xvfb and mesa-vulkan-drivers (`apt-get install -y xvfb
mesa-vulkan-drivers`); the software OpenGL driver lacks a texture format the viewer needs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

NEEDS = "xvfb-run (Debian package xvfb) and Mesa's Vulkan driver (mesa-vulkan-drivers)"


def available() -> bool:
    """Whether this machine can render the viewer off screen."""
    vulkan = any(Path(d).glob("*lvp_icd*.json") for d in ("/usr/share/vulkan/icd.d",))
    return shutil.which("xvfb-run") is not None and vulkan and _viewer() is not None


def _viewer() -> str | None:
    here = Path(sys.executable).with_name("rerun")
    return str(here) if here.exists() else shutil.which("rerun")


def screenshot(
    recording: Path, out: Path, size: str = "1600x1000", scale: float = 1.0, timeout: float = 300
) -> Path:
    """Write the viewer's window with `recording` open to `out` (the viewer draws at scale 2, so
    a 1600x1000 window gives a 3200x2000 PNG; `scale` resizes that). Raises RuntimeError naming
    what is missing."""
    if not Path(recording).exists():
        raise FileNotFoundError(f"{recording} does not exist")
    if not available():
        raise RuntimeError(f"cannot render the viewer here: it needs {NEEDS}")
    if Path(out).exists():
        raise FileExistsError(f"{out} exists; pass another output path (nothing is overwritten)")
    width, height = (int(v) for v in size.lower().split("x"))
    env = dict(os.environ, WGPU_BACKEND="vulkan")
    with tempfile.TemporaryDirectory() as tmp:
        part = Path(tmp) / "screenshot.png"
        cmd = [
            "xvfb-run", "-a", "-s", f"-screen 0 {width}x{height}x24",
            _viewer(), str(recording), "--screenshot-to", str(part),
            "--window-size", f"{width}x{height}",
        ]  # fmt: skip
        run = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        if run.returncode != 0 or not part.exists():
            raise RuntimeError(f"the viewer failed ({run.returncode}): {run.stderr[-2000:]}")
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        if scale != 1.0:
            import cv2

            image = cv2.imread(str(part))
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            cv2.imwrite(str(part), image)
        shutil.move(part, out)
    return Path(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m grasp_demo.screenshot", description=__doc__.splitlines()[0]
    )
    p.add_argument("recording", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--size", default="1600x1000", help="the viewer's window, WIDTHxHEIGHT")
    p.add_argument("--scale", type=float, default=1.0, help="resize the picture (0.5: half)")
    args = p.parse_args(argv)
    try:
        screenshot(args.recording, args.out, args.size, args.scale)
    except (FileNotFoundError, FileExistsError, RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
