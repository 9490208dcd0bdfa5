"""Perception benchmark: per-object latency of W-PoseNet alone and with refinement, batch 1, and
training throughput (pose networks; segmentation on whole frames and on 160x160 windows), on
random inputs of the real sizes; the segmentation of a rendered ycb_table frame, with and without
the guided filter.

    python benchmarks/bench_perception.py [--threads 2] [--out benchmarks/results/perception.json]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from report import median_ms, torch_machine, write_json  # noqa: E402

from perception.nn import (
    predict,  # noqa: E402
    registry,
)
from perception.nn.encoder import EncoderConfig  # noqa: E402
from perception.nn.rotation import quaternion_to_matrix  # noqa: E402
from perception.segmentation.guided_settings import DEFAULT as DEFAULT_GUIDED  # noqa: E402
from perception.training import losses
from perception.training.pose_training import pose_loss  # noqa: E402


def random_batch(b: int, crop: int, n: int, n_obj: int) -> dict:
    """A training batch of random inputs of the real sizes (fixed seed)."""
    g = torch.Generator().manual_seed(0)
    pts = torch.randn(b, n, 3, generator=g) * 0.03 + torch.tensor([0.0, 0.0, 1.0])
    mp = torch.randn(b, 500, 3, generator=g) * 0.03
    return {
        "rgb": torch.randn(b, 3, crop, crop, generator=g),
        "points": pts,
        "choose": torch.randint(0, crop * crop, (b, n), generator=g),
        "obj": torch.randint(0, n_obj, (b,), generator=g),
        "model_points": mp,
        "target": mp + torch.tensor([0.0, 0.0, 1.0]),
        "canonical": pts - pts.mean(1, True),
        "symmetric": torch.zeros(b, dtype=torch.bool),
    }


def _latencies(args, enc: dict, n_obj: int) -> dict:
    """Batch-1 inference per object, alone and with two refiner iterations."""
    nets = {
        "wposenet": registry.build("wposenet", {"n_objects": n_obj, "encoder": enc}),
        "densefusion": registry.build("densefusion", {"n_objects": n_obj, "encoder": enc}),
    }
    refiner = registry.build("refiner", {"n_objects": n_obj}).eval()
    rows = {}
    one = random_batch(1, args.crop, args.points, n_obj)
    for name, net in nets.items():
        net.eval().to(memory_format=torch.channels_last)
        params = sum(p.numel() for p in net.parameters()) / 1e6
        with torch.no_grad():
            alone = median_ms(lambda net=net: predict.estimate(net, one), args.repeats)

            def with_refiner(net=net):
                R, t, _, emb = predict.estimate(net, one)
                predict.refine(refiner, one, emb, R, t, 2)

            refined = median_ms(with_refiner, args.repeats)
        rows[name] = {
            "params_M": params,
            "ms_per_object": alone,
            "ms_per_object_with_2_refinements": refined,
        }
    return rows


def _pose_train_rate(args, enc: dict, n_obj: int, arch: str, batch: int, bf16: bool) -> float:
    net = registry.build(arch, {"n_objects": n_obj, "encoder": enc}).train()
    net = net.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    b = random_batch(batch, args.crop, args.points, n_obj)

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, _ = pose_loss(arch, net, b, {"lambda_dcm": 1.0})
        opt.zero_grad()
        loss.backward()
        opt.step()

    ms = median_ms(step, max(5, args.repeats // 3), warmup=2)
    return batch / (ms / 1000)


def _refiner_train_rate(args, n_obj: int) -> float:
    ref_net = registry.build("refiner", {"n_objects": n_obj}).train()
    ref_opt = torch.optim.Adam(ref_net.parameters(), 1e-3)
    b16 = random_batch(16, args.crop, args.points, n_obj)
    emb = torch.randn(16, 32, args.points)

    def ref_step():
        R = quaternion_to_matrix(torch.randn(16, 4))
        ((R2, t2),) = ref_net(b16["points"], emb, b16["obj"], R, b16["points"].mean(1), 1)
        loss = losses.point_matching(
            R2, t2, b16["model_points"], b16["target"], b16["symmetric"]
        ).mean()
        ref_opt.zero_grad()
        loss.backward()
        ref_opt.step()

    return 16 / (median_ms(ref_step, 10, 2) / 1000)


def _verification_ms(repeats: int) -> dict[str, float]:
    """Verification per object on a rendered ycb_table frame (seed 0, 6 objects, oracle masks):
    its ICP and scoring from the network's refined pose and ICP's coarse starts, models
    prepared beforehand (once per object and process)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from perception.estimator import PoseEstimator
    from scenes import build_scene

    with build_scene("ycb_table", seed=0, n_objects=6) as scene:
        frame = scene.render()
    masks = {o.name: o.mask_visible for o in frame.objects}
    est = PoseEstimator.from_checkpoint(device="cpu")
    starts = est.estimate(frame.rgb, frame.depth, frame.K, masks, verify=False)
    times = []
    for name, mask in masks.items():
        if name not in starts:
            continue
        args = (name, frame.rgb, frame.depth, frame.K, mask, [starts[name][:2]])
        est.verifier.verify(*args)  # prepares the model (symmetries, look-up table)
        for _ in range(max(3, repeats // 6)):
            t = time.perf_counter()
            est.verifier.verify(*args)
            times.append(time.perf_counter() - t)
    return {"median": 1000 * float(np.median(times)), "max": 1000 * float(np.max(times))}


def _print(result: dict) -> None:
    rows, training = result["latency_batch1"], result["training_samples_per_s"]
    print(f"machine: {result['machine']}, {result['threads']} threads")
    print(f"{'network':14s} {'params':>8s} {'ms/object':>10s} {'+2 refine':>10s}")
    for k, v in rows.items():
        print(
            f"{k:14s} {v['params_M']:7.1f}M {v['ms_per_object']:10.1f} "
            f"{v['ms_per_object_with_2_refinements']:10.1f}"
        )
    print(f"{'training':38s} {'samples/s':>10s}")
    for k, v in training.items():
        print(f"{k:38s} {v:10.1f}")
    print(
        f"{'segmentation, 640x480 frame':38s} "
        f"{result['segmentation_ms_per_640x480_frame']:10.1f} ms (network, "
        "guided filter, class map, connected components)"
    )
    unrefined = result["segmentation_ms_per_640x480_frame_unrefined"]
    print(f"{'  without the guided filter':38s} {unrefined:10.1f} ms")
    ver = result["verification_ms_per_object"]
    print(
        f"{'verification per object':38s} {ver['median']:10.1f} ms median, {ver['max']:.1f} max "
        "(hypotheses, ICP, scores)"
    )


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--width", type=float, default=0.5)
    p.add_argument("--crop", type=int, default=96)
    p.add_argument("--points", type=int, default=500)
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/perception.json"))
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)
    n_obj = 21
    enc = EncoderConfig(width=args.width, crop=args.crop, n_points=args.points).__dict__
    rows = _latencies(args, enc, n_obj)
    training = {
        "wposenet_fp32_batch16": _pose_train_rate(args, enc, n_obj, "wposenet", 16, False),
        "wposenet_bf16_batch16": _pose_train_rate(args, enc, n_obj, "wposenet", 16, True),
        "densefusion_bf16_batch16": _pose_train_rate(args, enc, n_obj, "densefusion", 16, True),
        "refiner_fp32_batch16": _refiner_train_rate(args, n_obj),
        "segmentation_bf16_8_frames_320x240": _segmentation_train_rate(8, (240, 320)),
        "segmentation_bf16_16_windows_160x160": _segmentation_train_rate(16, (160, 160)),
    }
    seg_ms = _segmentation_ms(args.repeats)
    ver_ms = _verification_ms(args.repeats)
    result = {
        "benchmark": "perception",
        "threads": args.threads,
        "width": args.width,
        "crop": args.crop,
        "points": args.points,
        "machine": torch_machine(),
        "latency_batch1": rows,
        "training_samples_per_s": training,
        "segmentation_ms_per_640x480_frame": seg_ms["guided_filter"],
        "segmentation_ms_per_640x480_frame_unrefined": seg_ms["unrefined"],
        "verification_ms_per_object": ver_ms,
    }
    _print(result)
    write_json(args.out, result)
    return result


def _segmentation_train_rate(batch: int, size: tuple[int, int]) -> float:
    """Images per second of one training step of the shipped segmentation architecture."""
    from perception.nn.segnet import SegNet, SegNetConfig
    from perception.segmentation.training import segmentation_loss

    net = SegNet(SegNetConfig(n_classes=22, depth=True)).train()
    opt = torch.optim.AdamW(net.parameters(), 1e-3)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(batch, 4, *size, generator=g)
    y = torch.randint(0, 22, (batch, *size), generator=g)

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            logits = net(x)
        loss = segmentation_loss(logits.float(), y)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return batch / (median_ms(step, 8, warmup=2) / 1000)


def _segmentation_ms(repeats: int) -> dict[str, float]:
    """The shipped network as the estimator runs it, on a rendered ycb_table frame (the guided
    filter's cost grows with the objects' outlines: a random image would not show it), with
    and without the guided filter."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
    from perception.segmentation.mask_source import LearnedMasks
    from scenes import build_scene

    scene = build_scene("ycb_table", seed=0, n_objects=6)
    frame = scene.render()
    scene.close()
    runs = {
        name: LearnedMasks.from_checkpoint(device="cpu", guided=guided)
        for name, guided in (("guided_filter", DEFAULT_GUIDED), ("unrefined", None))
    }
    times: dict[str, list[float]] = {name: [] for name in runs}
    for k in range(repeats + 3):  # interleaved, so that both see the shared host's same moods
        for name, seg in runs.items():
            t = time.perf_counter()
            seg.detect(frame.rgb, frame.depth)
            if k >= 3:
                times[name].append(time.perf_counter() - t)
    return {name: 1000 * float(np.median(t)) for name, t in times.items()}


if __name__ == "__main__":
    main()
