"""Episode recordings with rerun: the scene as it looked, what the camera saw, the estimated
poses against the true ones, the hypotheses verification weighed, grasps, and the episode's
time series and summary, under rerun's entity-path conventions.

    world/floor, world/table/<geom>         static meshes in their MJCF colours
    world/robot/<body>                      each link's pose over time; /<geom> its static meshes
    world/objects/<object>                  the true pose over time; /mesh the textured model
    world/camera                            the camera's pose; /image its pinhole (K) with rgb,
                                            depth and segmentation (labelled by object) below
    world/robot/hand_camera/image           the hand camera's pinhole, moving with the hand, with
                                            the rgb and depth it saw at the start and at each look
    world/observed/<object>                 the object's back-projected points
    world/estimates/<object>                the estimated pose: the model as a red wireframe
    world/hypotheses/<object>               verification's hypotheses as boxes labelled with
                                            their scores, the chosen one gold
    world/grasps/<object>/candidates|chosen grasp approach arrows
    plots/gripper_opening, plots/object_lift/<object>   metres; the lift above its rest
    episode/summary                         per object: outcome, pose error, score, confidence
    episode/summary_json                    the same for programs (grasp_demo.inspect)
Timelines: `sim_time` (seconds of simulated time) and `step` (control ticks).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import mujoco
import numpy as np
import rerun as rr
import trimesh

from grasp_demo.recording.columns import ColumnBuffer
from grasp_demo.recording.layout import HAND_IMAGE, blueprint
from grasp_demo.recording.options import RecordingOptions
from grasp_demo.recording.sinks import open_stream
from scenes.frame import Frame
from scenes.geom_meshes import GeomMesh, body_meshes
from scenes.objects.model import ObjectModel
from scenes.profiling import timed
from scenes.robot import names
from scenes.visibility import seen_points

RED, GREY, GOLD, BLUE = (230, 50, 40), (150, 150, 150), (250, 190, 20), (90, 140, 230)
ORANGE = (245, 130, 20)  # the unexplained points
SEEN, HIDDEN = (60, 200, 90), (120, 90, 200)  # an estimate's surface the camera saw, and did not
SURFACE_SHOWN = 800  # surface points per estimate
TEXTURE_SIDE = 512  # textures are logged at most this large: a 5-object recording stays small
WIREFRAME_EDGES = 1500  # the estimate's wireframe: at most this many edges,
WIREFRAME_ANGLE = 10.0  # those where the faces meet at more than this many degrees,
WIREFRAME_MIN = 150  # or at least this many of the sharpest
HYPOTHESES_SHOWN = 2
OBSERVED_SHOWN = 600  # observed points per object
POSES_EVERY = 2  # link and object poses every other control tick (25 Hz); scalars every tick
FLUSH_EVERY = 1000  # ticks of series kept before they are sent (20 s of simulated time)
# The arm's links and whichever hand it carries (the Franka hand and fingers, or the cup).
ROBOT_BODIES = names.LINKS + (
    names.HAND,
    *names.FINGERS,
    names.SUCTION_TOOL,
    names.SUCTION_CUP,
    names.HAND_CAMERA_BODY,
)


def seen_and_hidden(
    points: np.ndarray, model_to_world: np.ndarray, frame: Frame
) -> tuple[np.ndarray, np.ndarray]:
    """Up to SURFACE_SHOWN of a model's points (model frame), split by the paper's depth test
    (`scenes.visibility.seen_points`) at the pose `model_to_world` in `frame`."""
    pts = points[:: max(1, len(points) // SURFACE_SHOWN)]
    m2c = np.linalg.inv(frame.camera_to_world) @ model_to_world
    seen = seen_points(pts @ m2c[:3, :3].T + m2c[:3, 3], frame.depth, frame.intrinsics)
    return pts[seen], pts[~seen]


def _robot_bodies(model: mujoco.MjModel) -> list[str]:
    return [b for b in ROBOT_BODIES if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) >= 0]


def _mesh3d(mesh: GeomMesh) -> rr.Mesh3D:
    normals = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).vertex_normals
    rgba = (np.clip(mesh.rgba, 0, 1) * 255).astype(np.uint8)
    return rr.Mesh3D(
        vertex_positions=mesh.vertices,
        triangle_indices=mesh.faces,
        vertex_normals=normals,
        albedo_factor=rgba,
    )


def textured_mesh(model: ObjectModel) -> rr.Mesh3D:
    """The object's model with its texture (rerun's texture coordinates start at the image's top,
    the OBJ convention at its bottom)."""
    texture = model.texture
    side = max(texture.shape[:2])
    if side > TEXTURE_SIDE:
        scale = TEXTURE_SIDE / side
        texture = cv2.resize(texture, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    uv = np.column_stack([model.uv[:, 0], 1.0 - model.uv[:, 1]])
    normals = trimesh.Trimesh(model.vertices, model.faces, process=False).vertex_normals
    return rr.Mesh3D(
        vertex_positions=model.vertices,
        triangle_indices=model.faces,
        vertex_normals=normals,
        vertex_texcoords=uv,
        albedo_texture=np.ascontiguousarray(texture),
    )


def wireframe(model: ObjectModel) -> np.ndarray:
    """(E, 2, 3) edges of the model that outline it: its creases (faces meeting at more than
    WIREFRAME_ANGLE), or its WIREFRAME_MIN sharpest edges where it is smooth all over, at most
    WIREFRAME_EDGES. Every edge of a dense mesh would hide the textured model beside it."""
    mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
    angles = mesh.face_adjacency_angles
    order = np.argsort(-angles)
    keep = max(int((angles > np.radians(WIREFRAME_ANGLE)).sum()), WIREFRAME_MIN)
    edges = mesh.face_adjacency_edges[order[: min(keep, WIREFRAME_EDGES)]]
    return mesh.vertices[edges]


def _transform(T: np.ndarray) -> rr.Transform3D:
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


class Recorder:
    """Writes one recording; every method is a no-op when recording is off."""

    def __init__(self, options: RecordingOptions | Path | None, application: str = "grasp_demo"):
        if options is None or isinstance(options, (str, Path)):
            options = RecordingOptions(save=None if options is None else Path(options))
        self.enabled = options.enabled
        self.step = 0
        self._models: dict[str, ObjectModel] = {}
        self._wireframes: dict[str, np.ndarray] = {}  # made once: every perception draws them
        self._estimated: set[str] = set()
        self._robot_ids: list[int] | None = None
        if self.enabled:
            self.rec = open_stream(options, application)
            self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            self.series = ColumnBuffer(self.rec)
            self.sim_time = 0.0

    def set_time(self, sim_time: float) -> None:
        if self.enabled:
            self.sim_time = float(sim_time)
            self.rec.set_time("sim_time", duration=float(sim_time))
            self.rec.set_time("step", sequence=self.step)

    # --- once, at the start ---------------------------------------------------------------
    @timed("recording")
    def world(self, model: mujoco.MjModel, data: mujoco.MjData, objects: dict) -> None:
        """The layout, the static scene (floor, table), the robot's and the objects' meshes,
        and the objects' segmentation labels. `objects`: name -> (obj_id, ObjectModel)."""
        if not self.enabled:
            return
        self.rec.send_blueprint(blueprint(data.body("table").xpos.copy()))
        for mesh in body_meshes(model, "world"):
            self.rec.log(f"world/{mesh.geom}", _mesh3d(mesh), static=True)
        self.rec.log("world/table", _transform(_body_pose(data, "table")), static=True)
        for mesh in body_meshes(model, "table"):
            self.rec.log(f"world/table/{mesh.geom}", _mesh3d(mesh), static=True)
        for body in _robot_bodies(model):
            for mesh in body_meshes(model, body):
                self.rec.log(f"world/robot/{body}/{mesh.geom}", _mesh3d(mesh), static=True)
        labels = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0, 0))]
        palette = _palette(len(objects))
        for (name, (obj_id, obj_model)), colour in zip(objects.items(), palette, strict=True):
            self._models[name] = obj_model
            self._wireframes[name] = wireframe(obj_model)
            self.rec.log(f"world/objects/{name}/mesh", textured_mesh(obj_model), static=True)
            labels.append(rr.AnnotationInfo(id=obj_id, label=name, color=colour))
        self.rec.log("world/camera/image", rr.AnnotationContext(labels), static=True)

    @timed("recording")
    def robot_change(self, model: mujoco.MjModel) -> None:
        """A tool change: the new hand's bodies get their meshes, hidden before now; the old
        hand's are hidden from now on (their meshes are static, so they are scaled to nothing)."""
        if not self.enabled:
            return
        old = self._robot_bodies if self._robot_ids is not None else []
        new = _robot_bodies(model)
        hidden = rr.Transform3D(scale=0.0)
        for body in (b for b in new if b not in old):
            for mesh in body_meshes(model, body):
                self.rec.log(f"world/robot/{body}/{mesh.geom}", _mesh3d(mesh), static=True)
            self.rec.set_time("sim_time", duration=0.0)
            self.rec.set_time("step", sequence=0)
            self.rec.log(f"world/robot/{body}", hidden)
        self.rec.set_time("sim_time", duration=self.sim_time)
        self.rec.set_time("step", sequence=self.step)
        for body in (b for b in old if b not in new):
            self.rec.log(f"world/robot/{body}", hidden)
        self.rec.disable_timeline("step")
        self._robot_ids = None  # the bodies' ids are the new model's

    # --- every control tick ---------------------------------------------------------------
    @timed("recording")
    def tick(
        self,
        data: mujoco.MjData,
        object_poses: Callable[[], dict[str, np.ndarray]],
        gripper_opening: float,
        lifts: dict[str, float],
    ) -> None:
        """The robot's links and the objects' poses every POSES_EVERY ticks; the series every
        tick."""
        if not self.enabled:
            return
        self.step += 1
        self.sim_time = float(data.time)
        if self.step % POSES_EVERY == 1 or POSES_EVERY == 1:
            self.robot_poses(data)
            self.object_poses(object_poses())
        self.series.scalar("plots/gripper_opening", self.step, self.sim_time, gripper_opening)
        for name, dz in lifts.items():  # metres above its rest, on the gripper's scale
            self.series.scalar(f"plots/object_lift/{name}", self.step, self.sim_time, dz)
        if len(self.series) >= FLUSH_EVERY:
            self.series.flush()

    @timed("recording")
    def robot_poses(self, data: mujoco.MjData) -> None:
        if self.enabled:
            if self._robot_ids is None:
                self._robot_bodies = _robot_bodies(data.model)
                self._robot_ids = [data.model.body(b).id for b in self._robot_bodies]
            ids = self._robot_ids
            entities = [f"world/robot/{b}" for b in self._robot_bodies]
            self.series.poses(entities, self.step, self.sim_time, data.xpos[ids], data.xmat[ids])

    @timed("recording")
    def object_poses(self, poses: dict[str, np.ndarray]) -> None:
        if self.enabled and poses:
            T = np.array(list(poses.values()))
            entities = [f"world/objects/{name}" for name in poses]
            self.series.poses(entities, self.step, self.sim_time, T[:, :3, 3], T[:, :3, :3])

    # --- at each perception ---------------------------------------------------------------
    @timed("recording")
    def camera(self, frame: Frame) -> None:
        if not self.enabled:
            return
        self.series.flush()  # a live viewer is up to date at every perception
        self.rec.log("world/camera", _transform(frame.camera_to_world))
        self._image("world/camera/image", frame, rr.ViewCoordinates.RDF)  # OpenCV axes
        self.rec.log(
            "world/camera/image/segmentation",
            rr.SegmentationImage(frame.segmentation.astype(np.uint16), opacity=0.45),
        )

    @timed("recording")
    def hand_camera(self, frame: Frame) -> None:
        """What the hand camera saw; its pinhole hangs from its body, whose axes are MuJoCo's
        camera axes (x right, y up, z back), so the frustum follows the hand."""
        if self.enabled:
            self._image(HAND_IMAGE, frame, rr.ViewCoordinates.RUB)

    def _image(self, entity: str, frame: Frame, axes: rr.ViewCoordinates) -> None:
        intr = frame.intrinsics
        self.rec.log(
            entity,
            rr.Pinhole(
                image_from_camera=frame.K,
                resolution=[intr.width, intr.height],
                camera_xyz=axes,
                image_plane_distance=0.25 if entity == "world/camera/image" else 0.08,
            ),
        )
        self.rec.log(f"{entity}/rgb", rr.Image(frame.rgb))
        self.rec.log(f"{entity}/depth", rr.DepthImage(frame.depth, meter=1.0))

    @timed("recording")
    def observed(self, name: str, points_world: np.ndarray) -> None:
        """What the camera saw of an object (thinned: the textured mesh must stay visible)."""
        if self.enabled:
            shown = points_world[:: max(1, len(points_world) // OBSERVED_SHOWN)]
            self.rec.log(f"world/observed/{name}", rr.Points3D(shown, colors=[GREY], radii=0.001))

    @timed("recording")
    def unexplained(self, points_world: np.ndarray) -> None:
        """What the camera saw over the table that no detection explains: the planner's obstacle
        without a name (`grasp_demo.planning.unexplained`); cleared where there is none."""
        if self.enabled:
            self.rec.log(
                "world/unexplained", rr.Points3D(points_world, colors=[ORANGE], radii=0.002)
            )

    @timed("recording")
    def estimates(self, poses: dict, verification: dict, frame: Frame) -> None:
        """One perception's estimates (and hypotheses, where verified), each with the part of
        its surface the camera saw and the part hidden (`seen_and_hidden`); those of an earlier
        perception that this one has none for are cleared."""
        if not self.enabled:
            return
        for name in self._estimated - set(poses):
            self.rec.log(f"world/estimates/{name}", rr.Clear(recursive=True))
            self.rec.log(f"world/hypotheses/{name}", rr.Clear(recursive=True))
        self._estimated = set(poses)
        for name, pose in poses.items():
            self.estimate(name, pose)
            self.surface(name, pose, frame)
            self.hypotheses(name, verification.get(name), frame.camera_to_world)

    def surface(self, name: str, estimated: np.ndarray, frame: Frame) -> None:
        """The estimate's surface points (model frame, under the estimate's transform): those
        the depth image shows within 2 cm (seen) and those it does not (hidden: behind a
        neighbour, or on the far side), so that what the pose rests on can be told apart."""
        if not self.enabled or name not in self._models:
            return
        seen, hidden = seen_and_hidden(self._models[name].points, estimated, frame)
        path = f"world/estimates/{name}"
        self.rec.log(f"{path}/seen", rr.Points3D(seen, colors=[SEEN], radii=0.0015))
        self.rec.log(f"{path}/hidden", rr.Points3D(hidden, colors=[HIDDEN], radii=0.001))

    def estimate(self, name: str, estimated: np.ndarray) -> None:
        """The model at the estimated pose as a red wireframe beside the textured true one."""
        if not self.enabled or name not in self._models:
            return
        path = f"world/estimates/{name}"
        self.rec.log(path, _transform(estimated))
        self.rec.log(path, rr.LineStrips3D(self._wireframes[name], colors=[RED], radii=0.0012))

    def hypotheses(self, name: str, verification, camera_to_world: np.ndarray) -> None:
        """The chosen pose and up to HYPOTHESES_SHOWN other distinct poses verification weighed
        (camera frame), as the model's bounding box: the chosen one gold and labelled with its
        score and margin, the others blue with their scores (shown on hover)."""
        if not self.enabled or verification is None or name not in self._models:
            return
        v = self._models[name].vertices
        centre, half = (v.max(0) + v.min(0)) / 2, (v.max(0) - v.min(0)) / 2
        c2w = camera_to_world
        chosen = (verification.R, verification.t)
        others, kept = [], [chosen]
        for h in verification.hypotheses:
            if len(others) == HYPOTHESES_SHOWN:
                break
            if all(_distinct((h.R, h.t), k) for k in kept):
                others.append(h)
                kept.append((h.R, h.t))

        def boxes(poses, **style):
            return rr.Boxes3D(
                centers=[c2w[:3, :3] @ (R @ centre + t) + c2w[:3, 3] for R, t in poses],
                half_sizes=[half] * len(poses),
                quaternions=[rr.Quaternion(xyzw=_quat_xyzw(c2w[:3, :3] @ R)) for R, _ in poses],
                **style,
            )

        margin = (
            "" if not np.isfinite(verification.margin) else f", margin {verification.margin:.2f}"
        )
        self.rec.log(
            f"world/hypotheses/{name}/chosen",
            boxes([chosen], colors=[GOLD], radii=0.0015,
                  labels=[f"{verification.score:.2f}{margin}"], show_labels=True),
        )  # fmt: skip
        if others:
            self.rec.log(
                f"world/hypotheses/{name}/others",
                boxes([(h.R, h.t) for h in others], colors=[BLUE], radii=0.0004,
                      labels=[f"{h.score.total:.2f} ({h.origin})" for h in others],
                      show_labels=False),
            )  # fmt: skip

    @timed("recording")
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

    # --- at the end -----------------------------------------------------------------------
    @timed("recording")
    def summary(self, summary: dict) -> None:
        if not self.enabled:
            return
        self.rec.log(
            "episode/summary",
            rr.TextDocument(summary_markdown(summary), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        self.rec.log("episode/summary_json", rr.TextDocument(json.dumps(summary)), static=True)

    @timed("recording")
    def close(self) -> None:
        if self.enabled:
            self.series.flush()
            self.rec.flush()
            self.rec.disconnect()


def summary_markdown(summary: dict) -> str:
    """The episode's outcome per object as a markdown table: the values that come once per
    object (pose error, verification score) belong here rather than in plots."""
    lines = [
        "| object | outcome | ADD(S) mm | rot. err. deg | score | confident | s | detail |",
        "|---|---|---:|---:|---:|---|---:|---|",
    ]

    def num(value, scale=1.0, fmt=".1f"):
        return "" if value is None else f"{value * scale:{fmt}}"

    picks = summary["picks"]
    if summary.get("stopped"):  # clutter removal: in the order taken, the rest after them
        picks = sorted(picks, key=lambda p: (p.get("turn") is None, p.get("turn") or 0))
    for p in picks:
        confident = {True: "yes", False: "ambiguous", None: ""}[p.get("confident")]
        lines.append(
            f"| {p['object']} | {p['outcome']} | {num(p.get('pose_error'), 1000)}"
            f" | {num(p.get('rotation_error_deg'))} | {num(p.get('score'), fmt='.2f')}"
            f" | {confident} | {p['seconds']:.1f} | {_by_hand(summary, p)}{p['reason']}"
            + (f"; knocked off {', '.join(p['knocked_off'])}" if p.get("knocked_off") else "")
            + " |"
        )
    picked = sum(p["outcome"] == "success" for p in summary["picks"])
    lines.append(f"\n{picked} of {len(summary['picks'])} picked in {summary['seconds']:.1f} s")
    if summary.get("stopped"):
        lines.append("\nstopped: " + "; ".join(summary["stopped"]))
    return "\n".join(lines)


def _by_hand(summary: dict, pick: dict) -> str:
    """ "suction: " where the episode changed tools, so that the detail says which hand."""
    return f"{pick.get('hand')}: " if "+" in str(summary["config"].get("hand", "")) else ""


def _distinct(a: tuple, b: tuple, metres: float = 0.01, degrees: float = 10.0) -> bool:
    cos = (np.trace(a[0].T @ b[0]) - 1) / 2
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return bool(np.linalg.norm(a[1] - b[1]) > metres or angle > degrees)


def _body_pose(data: mujoco.MjData, body: str) -> np.ndarray:
    T = np.eye(4)
    b = data.body(body)
    T[:3, :3], T[:3, 3] = b.xmat.reshape(3, 3), b.xpos
    return T


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    # MuJoCo's conversion, not scipy's: it accepts the hypotheses whose matrices are not quite
    # rotations (scipy refuses a negative determinant).
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return np.array([q[1], q[2], q[3], q[0]])


def _palette(n: int) -> list[tuple[int, int, int]]:
    hues = np.linspace(0, 180, n, endpoint=False).astype(np.uint8)
    hsv = np.stack([hues, np.full(n, 200, np.uint8), np.full(n, 255, np.uint8)], 1)[None]
    return [tuple(int(c) for c in rgb) for rgb in cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]]
