"""Render one frame of a scene and write its RGB, depth and segmentation as PNGs.

python -m scenes.show --scene ycb_table --seed 3 --out DIR
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from scenes import SCENE_NAMES
from scenes.arguments import seed
from scenes.errors import SceneError
from scenes.outputs import refuse_overwrite
from scenes.placement_rules import PLACEMENTS
from scenes.robot.names import ROBOTS

OUTPUTS = (
    "rgb.png",
    "depth.png",
    "depth_mm.png",
    "segmentation.png",
    "overview.png",
    "ground_truth.json",
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m scenes.show", description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="ycb_table", choices=SCENE_NAMES)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument(
        "--n-objects",
        type=int,
        default=None,
        help="objects on the table (default: 5 for drop and upright, 10 for pile and packed; "
        "at most 12 in clutter)",
    )
    p.add_argument("--robot", default="embedded", choices=ROBOTS, help="the Panda model")
    p.add_argument(
        "--models",
        type=Path,
        default=None,
        help="folder of object models in the YCB-Video layout (default: embedded)",
    )
    p.add_argument(
        "--placement",
        default="drop",
        choices=PLACEMENTS,
        help="drop: scattered apart; upright: standing apart; pile: heaped from a lifted box; "
        "packed: standing at touching distance",
    )
    p.add_argument("--noise", action="store_true", help="apply the depth noise model")
    p.add_argument("--randomize", action="store_true", help="randomise lighting, table, camera")
    p.add_argument("--out", type=Path, required=True, help="folder for the PNGs")
    p.add_argument("--force", action="store_true", help="overwrite files from an earlier run")
    return p


def _label(img: np.ndarray, text: str) -> np.ndarray:
    import cv2

    img = img.copy()
    cv2.putText(img, text, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
    return img


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    import cv2

    from scenes import DepthNoiseModel, Randomization, build_scene
    from scenes.images import colourize_depth, colourize_segmentation

    rand = Randomization.full() if args.randomize else Randomization()
    try:
        scene = build_scene(
            args.scene,
            seed=args.seed,
            models=args.models,
            n_objects=args.n_objects,
            robot=args.robot,
            randomization=rand,
            placement=args.placement,
        )
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with scene:
        noise = DepthNoiseModel() if args.noise else None
        frame = scene.render(noise=noise, rng=np.random.default_rng(args.seed), amodal=True)
    args.out.mkdir(parents=True, exist_ok=True)
    rgb = frame.rgb
    on_objects = frame.depth[(frame.segmentation > 0) & (frame.depth > 0)]
    near, far = (
        (on_objects.min() - 0.05, on_objects.max() + 0.15) if on_objects.size else (None, None)
    )
    depth_rgb = colourize_depth(frame.depth, near, far)
    seg_rgb = colourize_segmentation(frame.segmentation)
    cv2.imwrite(str(args.out / "rgb.png"), rgb[..., ::-1])
    cv2.imwrite(str(args.out / "depth.png"), depth_rgb[..., ::-1])
    cv2.imwrite(str(args.out / "depth_mm.png"), np.round(frame.depth * 1000).astype(np.uint16))
    cv2.imwrite(str(args.out / "segmentation.png"), seg_rgb[..., ::-1])
    overview = np.hstack(
        [_label(rgb, "RGB"), _label(depth_rgb, "depth"), _label(seg_rgb, "segmentation")]
    )
    cv2.imwrite(str(args.out / "overview.png"), overview[..., ::-1])
    gt = {
        "scene": args.scene,
        "seed": args.seed,
        "robot": args.robot,
        "cam_K": frame.K.tolist(),
        "camera_to_world": frame.camera_to_world.tolist(),
        "objects": [
            {
                "name": o.name,
                "obj_id": o.obj_id,
                "model_to_world": o.model_to_world.tolist(),
                "model_to_camera": o.model_to_camera.tolist(),
                "px_count_visible": o.px_count_visible,
                "visib_fract": o.visib_fract,
                "invisib_surface": o.invisib_surface,
                "bbox_visible": list(o.bbox_visible),
            }
            for o in frame.objects
        ],
    }
    (args.out / "ground_truth.json").write_text(json.dumps(gt, indent=1))
    print(f"{args.scene} seed {args.seed}: {len(frame.objects)} objects, robot {args.robot}")
    print(
        f"{'object':24s} {'id':>3s} {'x':>7s} {'y':>7s} {'z':>7s} {'dist':>6s} {'visible':>8s} "
        f"{'hidden':>7s}"
    )
    for o in frame.objects:
        x, y, z = o.model_to_world[:3, 3]
        dist = np.linalg.norm(o.model_to_camera[:3, 3])
        print(
            f"{o.name:24s} {o.obj_id:3d} {x:7.3f} {y:7.3f} {z:7.3f} {dist:6.3f} "
            f"{100 * (o.visib_fract or 0):7.1f}% {100 * (o.invisib_surface or 0):6.1f}%"
        )
    print("visible: the share of its unoccluded mask seen; hidden: of the surface it shows alone")
    print(f"wrote {', '.join(OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
