"""Evaluate pose estimators on a BOP split the way the paper measures: YCB-Video AUCs and more.

    python -m perception.evaluate --data DIR [--checkpoint C] [--refiner R] [--iterations 2]
        [--split test] [--icp] [--masks oracle|learned|instances|both] [--depth-noise] [--out DIR]

Without --checkpoint or --icp it evaluates the shipped W-PoseNet and refiner. Writes
results.md, results.json and PNG plots (`perception.evaluation.pose_evaluation`).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from perception.errors import PerceptionError
from perception.shipped import pose_weights
from scenes.outputs import command_line, refuse_overwrite


def _setting(item: str) -> tuple[str, str]:
    """FIELD=VALUE of --verifier, as a (field, value) pair."""
    name, sep, value = item.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"{item!r}: expected FIELD=VALUE, e.g. twins=48")
    return name.strip(), value.strip()


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.evaluate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument(
        "--checkpoint",
        type=Path,
        help="W-PoseNet or DenseFusion checkpoint (default without --icp: the shipped weights)",
    )
    p.add_argument(
        "--refiner",
        type=Path,
        help="refiner checkpoint (the shipped one with the shipped estimator)",
    )
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--icp", action="store_true", help="add the ICP baselines")
    p.add_argument(
        "--verify",
        action="store_true",
        help="add each method followed by verification against the image (with --icp: ICP + "
        "verification, which needs no network); the split's models must carry their texture",
    )
    p.add_argument(
        "--dcm",
        action="store_true",
        help="also write dcm.md/dcm.json: a W-PoseNet checkpoint's DCM error per object against "
        "the best constant",
    )
    p.add_argument(
        "--verifier",
        nargs="+",
        default=[],
        type=_setting,
        metavar="FIELD=VALUE",
        help="verifier settings other than the defaults (VerifierConfig fields, e.g. twins=48)",
    )
    p.add_argument("--max-images", type=int, help="verified methods: the first images only")
    p.add_argument("--max-instances", type=int)
    p.add_argument("--out", type=Path, default=Path("eval"))
    p.add_argument("--force", action="store_true", help="overwrite an earlier evaluation")
    p.add_argument("--cache", type=Path)
    p.add_argument(
        "--masks",
        choices=("oracle", "learned", "instances", "both"),
        default="oracle",
        help="the dataset's masks, the segmentation network's, its foreground named by the "
        "data set's models (instances), or oracle and learned side by side",
    )
    p.add_argument("--segmentation", type=Path, help="segmentation checkpoint (default: shipped)")
    p.add_argument(
        "--trained-models",
        type=Path,
        help="the BOP data root whose models the network was trained on (default: the embedded "
        "objects): its poses are of those models' frames, carried over to the data's models "
        "where they lie in others (perception.geometry.model_frames)",
    )
    p.add_argument(
        "--colour",
        choices=("as-is", "grey", "none"),
        default="as-is",
        help="a diagnostic: the networks' colour input as it is, grey, or none (geometry "
        "alone); verification still sees the image",
    )
    p.add_argument(
        "--depth-noise",
        action="store_true",
        help="pass the split's clean depth through the sensor noise model (scenes.depth_noise)",
    )
    return p


def configs(args: argparse.Namespace) -> list:
    """One EvalConfig per mask source; the shipped weights when neither a checkpoint nor
    --icp is given."""
    from perception.evaluation.pose_evaluation import EvalConfig

    checkpoint, refiner = args.checkpoint, args.refiner
    if checkpoint is None and not args.icp:
        checkpoint, shipped_refiner = pose_weights()
        refiner = refiner or shipped_refiner
    base = EvalConfig(
        data=args.data,
        split=args.split,
        checkpoint=checkpoint,
        refiner=refiner,
        iterations=args.iterations,
        icp=args.icp,
        max_instances=args.max_instances,
        segmentation=args.segmentation,
        depth_noise=args.depth_noise,
        cache=args.cache,
        verify=args.verify,
        max_images=args.max_images,
        verifier=tuple(args.verifier),
        trained_models=args.trained_models,
        colour=args.colour,
    )
    if args.verifier:
        from perception.evaluation.verified_evaluation import verifier_config

        verifier_config(base.verifier)  # an unknown setting is refused before anything runs
    kinds = ("oracle", "learned") if args.masks == "both" else (args.masks,)
    return [replace(base, masks=k) for k in kinds]


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    # What evaluation needs loads once the arguments are read (`--help` answers at once).
    import torch

    from perception.evaluation.pose_evaluation import OUTPUTS, evaluate, write_outputs

    outputs = OUTPUTS + (("dcm.md", "dcm.json") if args.dcm else ())
    if refuse_overwrite(args.out, outputs, args.force):
        return 2
    torch.set_flush_denormal(True)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        run, summary = evaluate(configs(args), device)
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary["command"] = command_line()
    title = f"Pose accuracy on {args.data}/{args.split}"
    if args.colour != "as-is":  # a diagnostic, not an accuracy: the title says so
        title += f", the networks' colour input {'grey' if args.colour == 'grey' else 'removed'}"
    md = write_outputs(run, summary, args.out, title)
    print(md)
    if args.dcm:
        from perception.evaluation.dcm_evaluation import dcm_errors, dcm_markdown

        ckpt = configs(args)[0].checkpoint
        if ckpt is None:
            print("error: --dcm needs a W-PoseNet checkpoint", file=sys.stderr)
            return 2
        try:
            dcm = dcm_errors(ckpt, args.data, args.split, args.max_instances, args.cache, device)
        except (PerceptionError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        (args.out / "dcm.json").write_text(json.dumps(dcm, indent=1))
        (args.out / "dcm.md").write_text(dcm_markdown(dcm))
        print(dcm_markdown(dcm))
    print(f"wrote {', '.join(OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
