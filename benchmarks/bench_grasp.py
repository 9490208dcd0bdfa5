"""Grasping benchmark: wall time of one pick and of one full episode, oracle poses, for each
hand (the Franka hand and the vacuum cup), without and with a rerun recording (its share of the
episode's time, and the file's size); each pick's simulated time over its wall time (the
real-time factor) beside that of `mj_step` alone on the same compiled scene; and the time to
compute every object's grasp candidates without the disk cache.

python benchmarks/bench_grasp.py [--episodes 5] [--hands franka suction]
    [--out benchmarks/results/grasp.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from report import cpu_name, write_json  # noqa: E402

from grasp_demo.control.controller import ControllerConfig  # noqa: E402
from grasp_demo.episodes.episode import Episode, EpisodeConfig  # noqa: E402


def _stats(values: list[float]) -> dict:
    return {"median": float(np.median(values)), "max": float(np.max(values)), "n": len(values)}


TIMERS = (
    "STEP",
    "POS_KINEMATICS",
    "POS_COLLISION",
    "POS_MAKE",
    "CONSTRAINT",
    "VELOCITY",
    "ACTUATION",
    "ADVANCE",
    "COL_BROAD",
    "COL_NARROW",
)


def physics(args: argparse.Namespace, hand: str, seconds: float = 20.0) -> tuple[float, dict]:
    """On the first episode's compiled scene, stepped as the controller steps it (its control
    period's substeps a call): simulated seconds per wall second of `mj_step` alone (the most
    any episode on it could run at), then where a step goes by MuJoCo's own timers (a Python
    clock as their callback adds a little to each) and what it carries: timestep, substeps a
    control tick, contacts, constraint rows and solver iterations."""
    from scenes import build_scene

    def timer(name: str):
        return d.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{name}")]

    with build_scene("ycb_table", seed=args.seed, robot=args.robot, hand=hand) as scene:
        m, d = scene.model, scene.data
        substeps = max(1, round(ControllerConfig().control_dt / m.opt.timestep))
        calls = int(seconds / (substeps * m.opt.timestep))
        t = time.perf_counter()
        for _ in range(calls):
            mujoco.mj_step(m, d, nstep=substeps)
        limit = calls * substeps * m.opt.timestep / (time.perf_counter() - t)
        start = {k: (timer(k).duration, timer(k).number) for k in TIMERS}
        contacts, rows, iters = [], [], []
        mujoco.set_mjcb_time(lambda: 1000.0 * time.perf_counter())
        try:
            for _ in range(calls // 2):
                mujoco.mj_step(m, d, nstep=substeps)
                contacts.append(d.ncon)
                rows.append(d.nefc)
                iters.append(int(d.solver_niter[0]))
        finally:
            mujoco.set_mjcb_time(None)
        ms = {
            k.lower(): (timer(k).duration - start[k][0]) / max(1, timer(k).number - start[k][1])
            for k in TIMERS
        }
        return limit, {
            "timestep_ms": 1000 * m.opt.timestep,
            "substeps_per_tick": substeps,
            "ms_per_step": ms,
            "contacts": float(np.mean(contacts)),
            "constraint_rows": float(np.mean(rows)),
            "solver_iterations": float(np.mean(iters)),
            "geoms": int(m.ngeom),
            "iterations_allowed": int(m.opt.iterations),
        }


def candidate_seconds() -> dict:
    """Seconds to compute each embedded object's grasp candidates (the hand's and the cup's),
    without the disk cache: what a fresh machine's first episodes wait for."""
    from grasp_demo.planning.grasps import compute_grasps
    from grasp_demo.planning.suction_grasps import compute_suction_grasps
    from scenes import ObjectSet

    objects = ObjectSet.embedded()
    out = {}
    for kind, compute in (("franka", compute_grasps), ("suction", compute_suction_grasps)):
        times = []
        for name in objects.names:
            model = objects.get(name)
            t = time.perf_counter()
            compute(model)
            times.append(time.perf_counter() - t)
        out[kind] = {**_stats(times), "total": float(sum(times))}
    return out


def bench_hand(hand: str, args: argparse.Namespace, tmp: Path) -> dict:
    """Episodes with one hand, each without and then with its recording."""
    picks, episodes, sim, recorded, sizes = [], [], [], [], []
    for k in range(args.episodes):
        # Each episode twice, without and with its recording, one after the other: the
        # machine's drift between them is small next to the recording's cost.
        cfg = EpisodeConfig(seed=args.seed + k, robot=args.robot, hand=hand)
        t = time.perf_counter()
        result = Episode(cfg).run()
        episodes.append(time.perf_counter() - t)
        for pick in result.picks:
            if pick.outcome in ("success", "failed"):  # attempts: perception, planning, motion
                picks.append(pick.seconds)
                sim.append(pick.sim_seconds)
        path = tmp / f"{hand}_episode{k}.rrd"
        t = time.perf_counter()
        Episode(replace(cfg, record=path)).run()
        recorded.append(time.perf_counter() - t)
        sizes.append(path.stat().st_size / 1e6)
    overhead = [r / e - 1 for r, e in zip(recorded, episodes, strict=True)]
    factors = [s / w for s, w in zip(sim, picks, strict=True) if w > 0]
    limit, step = physics(args, hand)
    return {
        "pick_s": {**_stats(picks), "simulated_median": float(np.median(sim))},
        # simulated seconds per wall second of each attempted pick, and of mj_step alone
        "real_time_factor": {**_stats(factors), "physics_alone": limit},
        "physics_step": step,
        "episode_s": _stats(episodes),
        "recorded_episode_s": _stats(recorded),
        "recording_overhead": {
            "median": float(np.median(overhead)),
            "max": float(max(overhead)),
            "all_episodes": float(sum(recorded) / sum(episodes) - 1),
        },
        "recording_mb": {"median": float(np.median(sizes)), "max": float(max(sizes))},
    }


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--robot", default="embedded")
    p.add_argument("--hands", nargs="+", default=["franka", "suction"])
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/grasp.json"))
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        hands = {hand: bench_hand(hand, args, Path(tmp)) for hand in args.hands}
    result = {
        "benchmark": "grasp",
        "robot": args.robot,
        "pose_source": "oracle",
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "hands": hands,
        "candidates_s": candidate_seconds(),
    }
    print(f"machine: {result['machine']}")
    rows = (
        ("pick_s", "one pick (attempted)"),
        ("episode_s", "one episode (5 obj.)"),
        ("recorded_episode_s", "  the same, recorded"),
    )
    for hand, h in hands.items():
        print(f"{hand + ' hand':22s} {'median s':>9s} {'max s':>7s} {'n':>4s}")
        for key, label in rows:
            r = h[key]
            print(f"{label:22s} {r['median']:9.2f} {r['max']:7.2f} {r['n']:4d}")
        print(f"simulated time per pick: {h['pick_s']['simulated_median']:.1f} s")
        f = h["real_time_factor"]
        print(
            f"real-time factor of a pick: median {f['median']:.1f} (simulated s per wall s); "
            f"mj_step alone on the same scene: {f['physics_alone']:.1f}"
        )
        ph = h["physics_step"]
        parts = ", ".join(f"{k} {v * 1000:.0f}" for k, v in ph["ms_per_step"].items())
        print(
            f"a physics step ({ph['timestep_ms']:.1f} ms simulated, {ph['substeps_per_tick']} a "
            f"control tick), microseconds: {parts}; {ph['contacts']:.0f} contacts, "
            f"{ph['constraint_rows']:.0f} constraint rows, {ph['solver_iterations']:.1f} solver "
            f"iterations (of {ph['iterations_allowed']}), {ph['geoms']} geoms"
        )
        o, mb = h["recording_overhead"], h["recording_mb"]
        print(
            f"recording: {100 * o['median']:+.1f}% of the episode's time (max "
            f"{100 * o['max']:+.1f}%, {100 * o['all_episodes']:+.1f}% over all), "
            f"{mb['median']:.1f} MB per episode (max {mb['max']:.1f})"
        )
    for kind, c in result["candidates_s"].items():
        print(
            f"{kind} grasp candidates, 21 objects, no cache: {c['total']:.1f} s "
            f"(median {c['median']:.2f} s, max {c['max']:.2f} s an object)"
        )
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
