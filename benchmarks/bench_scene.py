"""Scene benchmark: render times per pass at 640x480, scene build and settle time.

    python benchmarks/bench_scene.py [--seeds 5] [--frames 30] [--out benchmarks/results/scene.json]

Prints a table and writes the same numbers as JSON, with the machine they ran on.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from report import cpu_name, write_json  # noqa: E402

from scenes import build_scene  # noqa: E402
from scenes.objects import object_set  # noqa: E402


def _ms(samples: list[float]) -> dict[str, float]:
    a = np.asarray(samples) * 1000
    return {
        "median_ms": float(np.median(a)),
        "p90_ms": float(np.percentile(a, 90)),
        "min_ms": float(a.min()),
        "n": len(a),
    }


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def machine() -> dict[str, str]:
    """Call while a renderer's context is current, so that the GL renderer can be named."""
    renderer = "unknown"
    try:
        from OpenGL import GL  # the EGL context is current after the first render

        renderer = GL.glGetString(GL.GL_RENDERER).decode()
    except Exception:  # PyOpenGL missing or no current context: say so, do not fail
        pass
    return {
        "cpu": cpu_name(),
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "gl": os.environ.get("MUJOCO_GL", ""),
        "gl_renderer": renderer,
    }


def _costly_settings(n_objects: int, frames: int) -> list[float]:
    """RGB with the settings this project turns off, to show what they would cost."""
    scene = build_scene("ycb_table", seed=0, n_objects=n_objects)
    scene.model.vis.quality.offsamples = 4
    for i in range(scene.model.nlight):
        scene.model.light_castshadow[i] = 1
    times = []
    with mujoco.Renderer(scene.model, 480, 640) as r:
        r.update_scene(scene.data, camera=scene.camera)
        r.render()
        for _ in range(frames):
            t = time.perf_counter()
            r.update_scene(scene.data, camera=scene.camera)
            r.render()
            times.append(time.perf_counter() - t)
    scene.close()
    return times


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5, help="scenes to build")
    p.add_argument("--frames", type=int, default=30, help="frames to render per scene")
    p.add_argument("--n-objects", type=int, default=6)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/scene.json"))
    args = p.parse_args(argv)

    object_set.embedded_model.cache_clear()
    cold = _timed(lambda: build_scene("ycb_table", seed=0, n_objects=args.n_objects).close())
    build, settle_sim = [], []
    passes = {
        k: []
        for k in ("rgb", "depth", "segmentation", "update", "all_three", "depth_and_segmentation")
    }
    passes["frame"] = []  # Scene.render: the passes a frame takes, and its ground truth
    for seed in range(args.seeds):
        t = time.perf_counter()
        scene = build_scene("ycb_table", seed=seed, n_objects=args.n_objects)
        build.append(time.perf_counter() - t)
        settle_sim.append(scene.settle_time)
        r = scene.renderer
        scene.render()  # warm-up: GL context, texture upload
        if seed == 0:
            info = machine()
        for _ in range(args.frames):
            t0 = time.perf_counter()
            r.update(scene.data)
            t1 = time.perf_counter()
            r.rgb()
            t2 = time.perf_counter()
            r.depth()
            t3 = time.perf_counter()
            r.segmentation()
            t4 = time.perf_counter()
            passes["update"].append(t1 - t0)
            passes["rgb"].append(t2 - t1)
            passes["depth"].append(t3 - t2)
            passes["segmentation"].append(t4 - t3)
            passes["all_three"].append(t4 - t0)
            if hasattr(r, "depth_and_segmentation"):  # checkouts from before it (PYTHONPATH)
                r.depth_and_segmentation()  # the two in one pass, as a frame takes them
                passes["depth_and_segmentation"].append(time.perf_counter() - t4)
            t5 = time.perf_counter()
            scene.render()
            passes["frame"].append(time.perf_counter() - t5)
        scene.close()
    costly = _costly_settings(args.n_objects, args.frames)

    result = {
        "benchmark": "scene",
        "resolution": "640x480",
        "settings": "no shadows, no multisampling (offsamples=0), no reflections",
        "n_objects": args.n_objects,
        "machine": info,
        "render": {k: _ms(v) for k, v in passes.items() if v},
        "rgb_with_shadows_and_4x_msaa": _ms(costly),
        "build_and_settle_s": {
            "median": float(np.median(build)),
            "max": float(np.max(build)),
            "first_cold_s": cold,
        },
        "settle_simulated_s": {
            "median": float(np.median(settle_sim)),
            "max": float(np.max(settle_sim)),
        },
    }
    print(f"machine: {result['machine']}")
    print(f"{'pass (640x480)':28s} {'median ms':>10s} {'p90 ms':>8s}")
    for k, v in result["render"].items():
        print(f"{k:28s} {v['median_ms']:10.1f} {v['p90_ms']:8.1f}")
    c = result["rgb_with_shadows_and_4x_msaa"]
    print(f"{'rgb, shadows + 4x MSAA':28s} {c['median_ms']:10.1f} {c['p90_ms']:8.1f}  (not used)")
    b = result["build_and_settle_s"]
    print(f"{'build + settle (warm)':28s} {b['median'] * 1000:10.0f} {b['max'] * 1000:8.0f}  (max)")
    print(f"{'build + settle (cold)':28s} {b['first_cold_s'] * 1000:10.0f}")
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
