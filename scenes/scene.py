"""A built scene: the compiled MuJoCo model and state, its objects, its camera, and ground truth."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from scenes.camera import MJ_FROM_CV, CameraIntrinsics
from scenes.depth_noise import DepthNoiseModel
from scenes.frame import Frame, ObjectGroundTruth, bbox_of
from scenes.objects.mjcf import ObjectNames
from scenes.objects.model import ObjectModel
from scenes.profiling import timed
from scenes.rendering import FrameRenderer
from scenes.visibility import invisible_surface


@dataclass(frozen=True)
class SceneObject:
    model: ObjectModel
    names: ObjectNames
    obj_id: int  # its value in the segmentation image

    @property
    def name(self) -> str:
        return self.model.name


def pose_matrix(pos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.asarray(xmat).reshape(3, 3)
    m[:3, 3] = pos
    return m


# Sizes of a joint's position and velocity by mjtJoint: free, ball, slide, hinge.
_QPOS_SIZE = {0: 7, 1: 4, 2: 1, 3: 1}
_DOF_SIZE = {0: 6, 1: 3, 2: 1, 3: 1}


@dataclass(eq=False)
class Scene:
    name: str
    seed: int
    robot: str
    model: mujoco.MjModel
    data: mujoco.MjData
    objects: list[SceneObject]
    camera: str
    intrinsics: CameraIntrinsics
    table_top_z: float
    robot_base: np.ndarray  # world position of link0
    settle_time: float = 0.0  # simulated seconds it took the objects to come to rest
    hand: str = "franka"  # what the Panda's flange carries: "franka" or "suction"
    # Builds this world again with another hand (the scene's builder sets it): see with_hand.
    rebuild: Callable[[str], Scene] | None = field(default=None, repr=False)
    # Cameras besides `camera` that `render` can draw from (the hand camera), by name.
    other_cameras: dict[str, CameraIntrinsics] = field(default_factory=dict)
    _renderers: dict[str, FrameRenderer] = field(default_factory=dict, repr=False)

    # --- poses ----------------------------------------------------------------------
    def object(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"{name} is not in this scene; it holds {[o.name for o in self.objects]}")

    def object_pose(self, name: str) -> np.ndarray:
        """4x4 model-to-world pose: the body frame is the model file's frame."""
        body = self.data.body(self.object(name).names.body)
        return pose_matrix(body.xpos, body.xmat)

    def camera_pose(self, camera: str | None = None) -> np.ndarray:
        """4x4 camera-to-world pose with OpenCV axes (x right, y down, z forward) of `camera`
        (default: the scene's fixed camera) in the current state."""
        cam = self.data.cam(self._camera_name(camera))
        pose = pose_matrix(cam.xpos, cam.xmat)
        pose[:3, :3] = pose[:3, :3] @ MJ_FROM_CV
        return pose

    def intrinsics_of(self, camera: str | None = None) -> CameraIntrinsics:
        name = self._camera_name(camera)
        return self.intrinsics if name == self.camera else self.other_cameras[name]

    def _camera_name(self, camera: str | None) -> str:
        if camera is None or camera == self.camera:
            return self.camera
        if camera not in self.other_cameras:
            known = [self.camera, *self.other_cameras]
            raise KeyError(f"this scene has no camera {camera!r}; it has {known}")
        return camera

    # --- rendering ------------------------------------------------------------------
    def _geom_to_instance(self) -> np.ndarray:
        lut = np.zeros(self.model.ngeom, np.int32)
        for o in self.objects:
            lut[self.model.geom(o.names.visual_geom).id] = o.obj_id
        return lut

    @property
    def renderer(self) -> FrameRenderer:
        return self.renderer_for(self.camera)

    def renderer_for(self, camera: str | None = None) -> FrameRenderer:
        name = self._camera_name(camera)
        if name not in self._renderers:
            self._renderers[name] = FrameRenderer(
                self.model, name, self.intrinsics_of(name), self._geom_to_instance()
            )
        return self._renderers[name]

    @timed("render")
    def render(
        self,
        noise: DepthNoiseModel | None = None,
        rng: np.random.Generator | None = None,
        amodal: bool = False,
        camera: str | None = None,
    ) -> Frame:
        """RGB, depth, segmentation and ground truth of the current state, seen by `camera`
        (default: the scene's fixed camera; `other_cameras` names the rest).

        `noise` corrupts the depth image (needs `rng`); ground truth is unaffected.
        `amodal` also renders each object alone for its unoccluded mask, its visible
        fraction and its invisible surface percentage (one extra pass per object).
        """
        mujoco.mj_forward(self.model, self.data)
        renderer, intrinsics = self.renderer_for(camera), self.intrinsics_of(camera)
        rgb, depth, seg = renderer.render(self.data)
        clean = depth
        if noise is not None:
            if rng is None:
                raise ValueError(
                    "depth noise needs a seeded rng: pass rng=np.random.default_rng(seed)"
                )
            depth = noise.apply(depth, intrinsics, rng)
        full = (
            renderer.render_isolated(self.data, [o.obj_id for o in self.objects]) if amodal else {}
        )
        cam_to_world = self.camera_pose(camera)
        world_to_cam = np.linalg.inv(cam_to_world)
        gts = []
        for o in self.objects:
            mask = seg == o.obj_id
            m2w = self.object_pose(o.name)
            count = int(mask.sum())
            n_all = int(full[o.obj_id][0].sum()) if amodal else None
            hidden = (
                invisible_surface(
                    o.model.points, world_to_cam @ m2w, clean, full[o.obj_id][1], intrinsics
                )
                if amodal
                else None
            )
            gts.append(
                ObjectGroundTruth(
                    name=o.name,
                    obj_id=o.obj_id,
                    model_to_world=m2w,
                    model_to_camera=world_to_cam @ m2w,
                    mask_visible=mask,
                    px_count_visible=count,
                    bbox_visible=bbox_of(mask),
                    px_count_all=n_all,
                    visib_fract=(count / n_all if n_all else 0.0) if amodal else None,
                    invisib_surface=hidden,
                )
            )
        return Frame(
            rgb=rgb,
            depth=depth,
            segmentation=seg,
            intrinsics=intrinsics,
            camera_to_world=cam_to_world,
            objects=tuple(gts),
        )

    def with_hand(self, hand: str) -> Scene:
        """The same world with `hand` on the Panda's flange (a tool change), in this scene's
        state now: the positions and velocities of every joint both models have (the arm's and
        the objects'), the arm's controls and the time carry over; the new hand starts open."""
        if self.rebuild is None:
            raise ValueError(f"the {self.name} scene cannot be rebuilt with another hand")
        new = self.rebuild(hand)
        old_m, new_m = self.model, new.model
        for j in range(new_m.njnt):
            old = mujoco.mj_name2id(old_m, mujoco.mjtObj.mjOBJ_JOINT, new_m.joint(j).name)
            if old < 0:
                continue  # the fingers of a hand that is gone
            n_q = _QPOS_SIZE[int(new_m.jnt_type[j])]
            n_v = _DOF_SIZE[int(new_m.jnt_type[j])]
            qa, qb = new_m.jnt_qposadr[j], old_m.jnt_qposadr[old]
            va, vb = new_m.jnt_dofadr[j], old_m.jnt_dofadr[old]
            new.data.qpos[qa : qa + n_q] = self.data.qpos[qb : qb + n_q]
            new.data.qvel[va : va + n_v] = self.data.qvel[vb : vb + n_v]
        # The new hand's own actuators (the fingers after the cup) keep the controls of its
        # home, open: at zero the fingers would close on the way to the next grasp.
        for a in range(new_m.nu):
            old = mujoco.mj_name2id(old_m, mujoco.mjtObj.mjOBJ_ACTUATOR, new_m.actuator(a).name)
            if old >= 0:
                new.data.ctrl[a] = self.data.ctrl[old]
        new.data.time = self.data.time
        mujoco.mj_forward(new_m, new.data)
        return new

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
