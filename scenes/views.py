"""Many views from one built ycb_table world: every object of the set compiled once, and for each
view a fresh draw of objects, poses, lighting and camera, rendered without physics.

A `perception.generate` frame compiles and settles a whole scene for one image (about a second
on this CPU); a view re-poses the compiled world and renders it (about a quarter of that), so
training crops cost far less. Objects float 5 mm above the table, in one of their stable
resting poses (trimesh's quasi-static analysis of the model, drawn by its probability) turned
by a random yaw, as frames' objects come to rest (placement "rest"), or in uniformly random
orientations ("random"); the objects not drawn wait under the floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from scenes.camera import CameraIntrinsics, mujoco_camera_quat
from scenes.errors import SceneError
from scenes.frame import Frame
from scenes.objects.object_set import ObjectSet
from scenes.placements import Placement
from scenes.randomization import Randomization
from scenes.scene import Scene
from scenes.ycb_table import (
    CAMERA_NAME,
    KEY_LIGHT,
    TABLE_TOP,
    YcbTableConfig,
    camera_pose,
    compile_scene,
    draw_lighting,
    drop_poses,
    set_home,
)

PARKED_DEPTH = -3.0  # metres: below the floor plane, which hides whatever lies under it
PLACEMENTS = ("rest", "random")


@dataclass(frozen=True)
class ViewConfig:
    objects_per_view: tuple[int, int] = (3, 8)  # drawn uniformly, each object at most once
    randomization: Randomization = field(default_factory=Randomization.full)
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics.realsense_d435)
    robot: str = "embedded"
    placement: str = "rest"

    def __post_init__(self) -> None:
        lo, hi = self.objects_per_view
        if not 1 <= lo <= hi:
            raise SceneError(f"objects_per_view must be (lo, hi), 1 <= lo <= hi, got {(lo, hi)}")
        if self.placement not in PLACEMENTS:
            raise SceneError(
                f"unknown placement {self.placement!r}; choose one of {', '.join(PLACEMENTS)}"
            )


@dataclass(frozen=True)
class RestingPoses:
    """An object's stable poses on a plane (rotations, model to world) and their probabilities."""

    rotations: np.ndarray  # (K, 3, 3)
    probabilities: np.ndarray  # (K,), summing to 1

    @classmethod
    def of(cls, model) -> RestingPoses:
        import trimesh

        T, p = trimesh.poses.compute_stable_poses(
            model.trimesh(), center_mass=model.mass_properties.com, sigma=0.0, n_samples=1
        )
        return cls(np.asarray(T)[:, :3, :3], np.asarray(p) / np.sum(p))

    def draw(self, rng: np.random.Generator) -> Rotation:
        k = rng.choice(len(self.probabilities), p=self.probabilities)
        yaw = Rotation.from_euler("z", rng.uniform(0.0, 2 * np.pi))
        return yaw * Rotation.from_matrix(self.rotations[k])


class ViewSampler:
    """One compiled world (its table texture drawn from `seed`) and a view per `render` call."""

    def __init__(self, object_set: ObjectSet, seed: int, config: ViewConfig = ViewConfig()):
        self.object_set, self.config = object_set, config
        rng = np.random.default_rng(seed)
        names = list(object_set.names)
        parked = [self._parked(name, k) for k, name in enumerate(names)]
        table_cfg = YcbTableConfig(
            robot=config.robot,
            randomization=config.randomization,
            intrinsics=config.intrinsics,
            hand_camera=False,  # the views' frames stay as they were before it
        )
        model, objects, base = compile_scene(object_set, table_cfg, parked, rng)
        data = mujoco.MjData(model)
        set_home(model, data)
        self.scene = Scene(
            name="ycb_table_views",
            seed=seed,
            robot=config.robot,
            model=model,
            data=data,
            objects=objects,
            camera=CAMERA_NAME,
            intrinsics=config.intrinsics,
            table_top_z=TABLE_TOP,
            robot_base=base,
        )
        self._parked_at = {p.name: p for p in parked}
        self._resting: dict[str, RestingPoses] = {}
        self._cam = model.camera(CAMERA_NAME).id
        self._light = model.light(KEY_LIGHT).id

    @staticmethod
    def _parked(name: str, k: int) -> Placement:
        return Placement(name, np.array([0.6 * k, 0.0, PARKED_DEPTH]), np.array([1.0, 0, 0, 0]))

    def _place(self, placement: Placement) -> None:
        joint = self.scene.data.joint(self.scene.object(placement.name).names.joint)
        joint.qpos = np.concatenate([placement.pos, placement.quat])

    def _orientation(self, name: str, rng: np.random.Generator) -> Rotation:
        if self.config.placement == "random":
            return Rotation.random(random_state=rng)
        if name not in self._resting:  # computed once per object and sampler
            self._resting[name] = RestingPoses.of(self.object_set.get(name))
        return self._resting[name].draw(rng)

    def render(self, rng: np.random.Generator) -> Frame:
        """A new draw of objects, their poses, the lighting and the camera, rendered."""
        cfg, model = self.config, self.scene.model
        rand = cfg.randomization
        lo, hi = cfg.objects_per_view
        names = list(self.object_set.names)
        for _ in range(20):
            n = int(rng.integers(lo, min(hi, len(names)) + 1))
            chosen = [str(s) for s in rng.choice(names, size=n, replace=False)]
            placements = drop_poses(
                self.object_set, chosen, rng, rand.clutter, "drop", self._orientation
            )
            if placements is not None:
                break
        else:
            raise SceneError(f"no draw of {lo}-{hi} objects fits on the workspace")
        drawn = {p.name for p in placements}
        for name, parked in self._parked_at.items():
            if name not in drawn:
                self._place(parked)
        for p in placements:
            self._place(p)
        light = draw_lighting(rng, rand)
        model.light_dir[self._light] = light.direction
        model.light_diffuse[self._light] = light.diffuse
        model.vis.headlight.ambient[:] = light.ambient
        pose = camera_pose(rng, rand)
        model.cam_pos[self._cam] = pose[:3, 3]
        model.cam_quat[self._cam] = mujoco_camera_quat(pose)
        frame = self.scene.render()
        shown = tuple(o for o in frame.objects if o.name in drawn)
        return Frame(
            rgb=frame.rgb,
            depth=frame.depth,
            segmentation=frame.segmentation,
            intrinsics=frame.intrinsics,
            camera_to_world=frame.camera_to_world,
            objects=shown,
        )

    def close(self) -> None:
        self.scene.close()

    def __enter__(self) -> ViewSampler:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
