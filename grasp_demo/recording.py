"""Episode recordings with rerun: camera, images, point clouds, estimated and true poses, grasps,
the robot over time, scalar series and a summary, under rerun's entity-path conventions.

    world/camera                      the camera's pose (Transform3D)
    world/camera/image                its pinhole (K), with rgb, depth and segmentation below
    world/observed/<object>           the object's back-projected points
    world/poses/<object>/true|estimated   model points at the true (green) and estimated (red) pose
    world/grasps/<object>/candidates|chosen   grasp approach arrows
    world/robot/links, world/robot/hand      the arm over time
    world/objects/<object>            each object's true pose over time, its model points below
    plots/<series>                    gripper opening, object height, pose error
    episode/summary, episode/summary_json    the outcome per object
Timelines: `sim_time` (seconds of simulated time) and `step` (control ticks).
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from scenes.frame import Frame
from scenes.robot import names

GREEN, RED, GREY, GOLD = (40, 200, 70), (230, 50, 40), (150, 150, 150), (250, 190, 20)


class Recorder:
    """Writes one .rrd file; every method is a no-op when `path` is None."""

    def __init__(self, path: Path | None, application: str = "grasp_demo"):
        self.enabled = path is not None
        if not self.enabled:
            return
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream(application)
        self.rec.save(str(path))
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.step = 0

    def set_time(self, sim_time: float) -> None:
        if self.enabled:
            self.rec.set_time("sim_time", duration=float(sim_time))
            self.rec.set_time("step", sequence=self.step)

    def table(self, centre: np.ndarray, half_size: np.ndarray) -> None:
        if self.enabled:
            self.rec.log(
                "world/table",
                rr.Boxes3D(centers=[centre], half_sizes=[half_size], colors=[(160, 140, 120)]),
                static=True,
            )

    def camera(self, frame: Frame) -> None:
        if not self.enabled:
            return
        c2w = frame.camera_to_world
        self.rec.log("world/camera", rr.Transform3D(translation=c2w[:3, 3], mat3x3=c2w[:3, :3]))
        intr = frame.intrinsics
        self.rec.log(
            "world/camera/image",
            rr.Pinhole(
                image_from_camera=frame.K,
                resolution=[intr.width, intr.height],
                camera_xyz=rr.ViewCoordinates.RDF,
            ),
        )  # OpenCV: x right, y down, z forward
        self.rec.log("world/camera/image/rgb", rr.Image(frame.rgb))
        self.rec.log("world/camera/image/depth", rr.DepthImage(frame.depth, meter=1.0))
        self.rec.log(
            "world/camera/image/segmentation",
            rr.SegmentationImage(frame.segmentation.astype(np.uint16)),
        )

    def observed(self, name: str, points_world: np.ndarray) -> None:
        if self.enabled:
            self.rec.log(
                f"world/observed/{name}", rr.Points3D(points_world, colors=[GREY], radii=0.002)
            )

    def poses(
        self, name: str, points_model: np.ndarray, true: np.ndarray, estimated: np.ndarray | None
    ) -> None:
        if not self.enabled:
            return

        def posed(T):
            return points_model @ T[:3, :3].T + T[:3, 3]

        self.rec.log(
            f"world/poses/{name}/true", rr.Points3D(posed(true), colors=[GREEN], radii=0.0015)
        )
        if estimated is not None:
            self.rec.log(
                f"world/poses/{name}/estimated",
                rr.Points3D(posed(estimated), colors=[RED], radii=0.0015),
            )

    def grasps(self, name: str, world_poses: np.ndarray, chosen: np.ndarray | None) -> None:
        if not self.enabled:
            return
        length = 0.05
        shown = world_poses[:: max(1, len(world_poses) // 60)]
        if len(shown):
            z = shown[:, :3, 2]
            self.rec.log(
                f"world/grasps/{name}/candidates",
                rr.Arrows3D(
                    origins=shown[:, :3, 3] - z * length,
                    vectors=z * length,
                    colors=[GREY],
                    radii=0.001,
                ),
            )
        if chosen is not None:
            z = chosen[:3, 2]
            self.rec.log(
                f"world/grasps/{name}/chosen",
                rr.Arrows3D(
                    origins=[chosen[:3, 3] - z * 2 * length],
                    vectors=[z * 2 * length],
                    colors=[GOLD],
                    radii=0.004,
                ),
            )

    def robot(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if not self.enabled:
            return
        self.step += 1
        self.set_time(data.time)
        chain = [data.body(b).xpos for b in names.LINKS] + [data.site(names.TCP_SITE).xpos]
        self.rec.log(
            "world/robot/links", rr.LineStrips3D([np.asarray(chain)], colors=[GREY], radii=0.03)
        )
        hand = data.body(names.HAND)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, hand.xmat)
        self.rec.log(
            "world/robot/hand",
            rr.Boxes3D(
                centers=[hand.xpos + hand.xmat.reshape(3, 3) @ [0, 0, 0.06]],
                half_sizes=[[0.025, 0.1, 0.06]],
                quaternions=[rr.Quaternion(xyzw=[quat[1], quat[2], quat[3], quat[0]])],
                colors=[(230, 230, 230)],
            ),
        )

    def object_models(self, models: dict[str, np.ndarray]) -> None:
        """Each object's model points, once, under its moving frame."""
        if not self.enabled:
            return
        for name, pts in models.items():
            self.rec.log(
                f"world/objects/{name}/model",
                rr.Points3D(pts[:: max(1, len(pts) // 400)], colors=[GOLD], radii=0.0015),
                static=True,
            )

    def object_poses(self, poses: dict[str, np.ndarray]) -> None:
        if not self.enabled:
            return
        for name, T in poses.items():
            self.rec.log(
                f"world/objects/{name}", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])
            )

    def scalar(self, series: str, value: float) -> None:
        if self.enabled:
            self.rec.log(f"plots/{series}", rr.Scalars(float(value)))

    def summary(self, summary: dict) -> None:
        if not self.enabled:
            return
        lines = ["| object | outcome | pose error (ADD(S), mm) | seconds |", "|---|---|---:|---:|"]
        for p in summary["picks"]:
            err = f"{p['pose_error'] * 1000:.1f}" if p.get("pose_error") is not None else ""
            lines.append(
                f"| {p['object']} | {p['outcome']}: {p['reason']} | {err} | {p['seconds']:.1f} |"
            )
        self.rec.log(
            "episode/summary",
            rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        self.rec.log("episode/summary_json", rr.TextDocument(json.dumps(summary)), static=True)

    def close(self) -> None:
        if self.enabled:
            self.rec.flush()
            self.rec.disconnect()
