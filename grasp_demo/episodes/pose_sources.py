"""Where the planner's object poses come from: ground truth, ICP on the depth image, W-PoseNet,
W-PoseNet polished by ICP, or W-PoseNet or ICP followed by verification against the image.

Every source sees the same rendered frame and masks and returns model-to-world
poses; the oracle reads them from the simulator, which no real robot can.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from grasp_demo.episodes.options import POSE_SOURCES
from perception.geometry.icp import PointToPlaneIcp
from perception.segmentation.mask_choice import MASK_SOURCES
from perception.segmentation.mask_source import oracle_masks
from scenes.frame import Frame
from scenes.profiling import timed
from scenes.scene import Scene

MIN_POINTS = 50
ICP_POINTS = 400  # fix a rigid pose as well as thousands do, at a tenth of the cost


def _icp_points(frame: Frame, mask: np.ndarray) -> np.ndarray:
    pts = observed_points(frame, mask)
    return pts[np.random.default_rng(0).permutation(len(pts))[:ICP_POINTS]].astype(np.float64)


@dataclass(frozen=True)
class PoseResult:
    poses: dict[str, np.ndarray]  # name -> 4x4 model-to-world
    skipped: dict[str, str]  # name -> why it has no pose
    confident: dict[str, bool] = field(default_factory=dict)  # verified sources: name -> flag
    verification: dict = field(default_factory=dict)  # verified sources: name -> Verification


def observed_points(frame: Frame, mask: np.ndarray) -> np.ndarray:
    """Camera-frame points of the mask's pixels with depth."""
    pts = frame.intrinsics.backproject(frame.depth)
    return pts[mask & np.isfinite(frame.depth) & (frame.depth > 0)]


class Masks:
    """Masks for each frame: the renderer's (`oracle`), the segmentation network's (`learned`),
    or its foreground named by the object set's models (`instances`: every model of the set
    is a candidate, not only those on the table)."""

    def __init__(self, kind: str, checkpoint: Path | None = None, models: Path | None = None):
        if kind not in MASK_SOURCES:
            raise ValueError(
                f"unknown mask source {kind!r}; choose one of {', '.join(MASK_SOURCES)}"
            )
        self.kind = kind
        self._net = None
        if kind == "learned":
            from perception.segmentation.mask_source import LearnedMasks

            self._net = LearnedMasks.from_checkpoint(checkpoint)
        elif kind == "instances":
            from perception.segmentation.instances import InstanceMasks
            from perception.verification.models import from_object_set

            self._net = InstanceMasks.from_checkpoint(from_object_set(models), checkpoint)

    @timed("segmentation")
    def __call__(self, frame: Frame) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """name -> mask, and name -> why an object has none."""
        if self._net is None:
            return oracle_masks(frame), {}
        return self._net.masks(frame.rgb, frame.depth, frame.K)


class PoseSource:
    def __init__(
        self,
        kind: str,
        scene: Scene,
        checkpoint: Path | None = None,
        refiner: Path | None = None,
        iterations: int = 2,
        estimator=None,
        verifier=None,
        frame_priors: bool = True,
    ):
        """`estimator` and `verifier`: ones already loaded (`grasp_demo.episodes.resources`),
        used instead of loading the checkpoint and preparing the scene's models again.
        `frame_priors`: a verified source starts each object's verification from its last one
        from the same camera, and searches in full only where the object looks moved."""
        if kind not in POSE_SOURCES:
            raise ValueError(
                f"unknown pose source {kind!r}; choose one of {', '.join(POSE_SOURCES)}"
            )
        self.kind, self.iterations = kind, iterations
        self.frame_priors = frame_priors
        # The last verifications, by object, and the camera they were made from
        self._priors: tuple[np.ndarray, dict] | None = None
        self._icp: dict[str, PointToPlaneIcp] = {}
        self._estimator = None
        self._verifier = None
        if kind.endswith("verify"):
            if verifier is None:
                from perception.verification.models import textured
                from perception.verification.verifier import PoseVerifier

                verifier = PoseVerifier({o.name: textured(o.model) for o in scene.objects})
            self._verifier = verifier
        if kind.startswith("wposenet"):
            if estimator is None:
                from perception.estimator import PoseEstimator

                estimator = PoseEstimator.from_checkpoint(checkpoint, refiner=refiner)
            self._estimator = estimator
            unknown = [o.name for o in scene.objects if o.name not in self._estimator.by_name]
            if unknown:
                raise ValueError(
                    f"W-PoseNet was not trained on {', '.join(unknown)}: use --pose-source "
                    "icp+verify (no network; with --masks instances for the masks), or train "
                    "it on your objects (python -m perception.generate --models DIR, then "
                    "python -m perception.train; docs/world.md)"
                )
            if self._verifier is not None:
                self._estimator.use_verifier(self._verifier)
        if kind.endswith("icp"):
            for o in scene.objects:
                mesh = trimesh.Trimesh(o.model.vertices, o.model.faces, process=False)
                pts, face = trimesh.sample.sample_surface(mesh, 3000, seed=o.obj_id)
                self._icp[o.name] = PointToPlaneIcp(
                    np.asarray(pts), np.asarray(mesh.face_normals[face])
                )

    @property
    def verifier(self):
        """The PoseVerifier of a verified source (None for the others)."""
        return self._verifier

    def estimate(self, frame: Frame, masks: dict[str, np.ndarray]) -> PoseResult:
        if self.kind == "oracle":
            return PoseResult(
                {o.name: o.model_to_world for o in frame.objects if o.name in masks}, {}
            )
        if self.kind.startswith("icp"):
            return self._icp_poses(frame, masks)
        verify = self._verifier is not None
        est = self._estimator.estimate(
            frame.rgb,
            frame.depth,
            frame.K,
            masks,
            self.iterations,
            verify=verify,
            priors=self._priors_for(frame),
        )
        self._keep(frame, est.verification)
        poses = {}
        for name, (R, t, _score, _confident) in est.items():
            if self.kind == "wposenet+icp":
                # The network's pose is the start ICP lacks; ICP aligns the last millimetres.
                res = self._icp[name].refine(_icp_points(frame, masks[name]), R, t)
                R, t = res.R, res.t
            poses[name] = frame.camera_to_world @ _pose(R, t)
        confident = {n: e.confident for n, e in est.items()} if verify else {}
        return PoseResult(poses, dict(est.skipped), confident, dict(est.verification))

    def _icp_poses(self, frame: Frame, masks: dict[str, np.ndarray]) -> PoseResult:
        """ICP from coarse starts; then, for icp+verify, verification of its hypotheses."""
        poses, skipped, confident, verification = {}, {}, {}, {}
        priors = self._priors_for(frame)
        for name, mask in masks.items():
            pts = _icp_points(frame, mask)
            if len(pts) < MIN_POINTS:
                skipped[name] = f"only {len(pts)} depth points in its mask"
                continue
            if self._verifier is not None:
                prior = priors.get(name)
                v = self._verifier.verify(name, frame.rgb, frame.depth, frame.K, mask, (), prior)
                R, t, confident[name], verification[name] = v.R, v.t, v.confident, v
            else:
                res = self._icp[name].from_coarse(pts)
                R, t = res.R, res.t
            poses[name] = frame.camera_to_world @ _pose(R, t)
        self._keep(frame, verification)
        return PoseResult(poses, skipped, confident, verification)

    def _priors_for(self, frame: Frame) -> dict:
        """The last verifications, where they were made from this frame's camera pose."""
        if not self.frame_priors or self._priors is None:
            return {}
        c2w, verifications = self._priors
        return verifications if np.array_equal(c2w, frame.camera_to_world) else {}

    def _keep(self, frame: Frame, verification: dict) -> None:
        self._priors = (frame.camera_to_world.copy(), dict(verification))


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    m2c = np.eye(4)
    m2c[:3, :3], m2c[:3, 3] = R, t
    return m2c
