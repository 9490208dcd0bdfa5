"""The inference API the grasping side uses: RGB-D and masks in, one pose per object out.

estimator = PoseEstimator.from_checkpoint("runs/wposenet/best.pt",
                                          refiner="runs/refiner/best.pt")
poses = estimator.estimate(rgb, depth, K, {"025_mug": mask}, iterations=2)
R, t, score, confident = poses["025_mug"]

By default each pose is verified against the image (`perception.verification`): the network's
pose, its near-symmetric twins and ICP's coarse starts are scored by depth, silhouette and
colour, and the best is returned with its score and whether it is confident or ambiguous.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch

from perception.data.crops import CropConfig, crop_instance
from perception.data.images import IMAGENET_MEAN, IMAGENET_STD
from perception.nn import checkpoint, predict, registry
from perception.shipped import pose_weights as shipped_weights
from scenes import profiling

if TYPE_CHECKING:  # for the annotation: verification is imported where it is used
    from perception.verification.verifier import Verification


class PoseEstimate(NamedTuple):
    R: np.ndarray  # (3, 3) model to camera
    t: np.ndarray  # (3,) metres
    # verified: the verification score; else the network's confidence (DenseFusion) or 1.0
    score: float
    # verified: whether no other pose scores nearly as well; unverified poses are not claimed
    confident: bool = False


class Estimates(dict):
    """name -> PoseEstimate; `skipped` says why an object got no pose; `verification` holds
    each verified object's hypotheses, scores and margin."""

    def __init__(self) -> None:
        super().__init__()
        self.skipped: dict[str, str] = {}
        self.verification: dict = {}


class PoseEstimator:
    def __init__(
        self,
        net: torch.nn.Module,
        ckpt: dict,
        refiner: torch.nn.Module | None,
        device: torch.device,
    ):
        self.net, self.refiner, self.device = net.eval(), refiner, device
        self.objects = ckpt["objects"]
        self.architecture = ckpt["architecture"]
        self.by_name = {o["name"]: k for k, o in enumerate(self.objects)}
        self.by_id = {o["id"]: k for k, o in enumerate(self.objects)}
        train = ckpt["train"]
        self.crop = CropConfig(crop=train["crop"])
        self.n_points = train["points"]
        self.min_points = self.crop.min_points
        self.models: Path | None = None  # textured models for verification (None: embedded)
        self._verifier = None
        # name -> 4x4 from the user's model to the one the network was trained on, where the
        # verifier's models lie in other frames (a scan's axes and origin are its own)
        self._frames: dict[str, np.ndarray | None] = {}
        self.train_data = train.get("data")  # the data set it was trained on, where known
        self._training_models: dict[str, np.ndarray] | None = None

    def use_verifier(self, verifier) -> None:
        """Verify with this `PoseVerifier` (e.g. over a scene's own models). Its models are the
        user's: where one lies in another frame than the model the network was trained on,
        the network's pose is carried over to it (`perception.geometry.model_frames`)."""
        self._verifier = verifier
        self._frames = {}

    def frame_of(self, name: str) -> np.ndarray | None:
        """4x4 carrying a point of the user's model of `name` into the frame of the model the
        network was trained on; None where they share a frame (or no user model was given)."""
        if name not in self._frames:
            self._frames[name] = None
            user_models = self._verifier is not None or self.models is not None
            trained = self._trained_points(name) if user_models else None
            if trained is not None:
                from perception.geometry.model_frames import kept_frame_between

                a = kept_frame_between(self.verifier.models[name].points, trained)
                self._frames[name] = None if a.same_frame else a.T
        return self._frames[name]

    def _trained_points(self, name: str) -> np.ndarray | None:
        """Surface samples of the model of `name` the network was trained on: its training
        data's (where that data set is on this machine), else the embedded proxy's (the shipped
        networks'); None where neither holds it."""
        root = Path(self.train_data) / "models" if self.train_data else None
        if root is not None and (root / "models_info.json").exists():
            from perception.data.bop import read_models

            if self._training_models is None:
                models = read_models(root.parent).values()
                self._training_models = {m.name: m.points for m in models}
            if name in self._training_models:
                return self._training_models[name]
        from scenes.objects.object_set import embedded_model
        from scenes.objects.registry import YCB_VIDEO_OBJECTS

        if name not in {o.name for o in YCB_VIDEO_OBJECTS}:
            return None
        return embedded_model(name).points

    @property
    def verifier(self):
        """The verifier over the textured models of this estimator's objects, made on first
        use from `self.models` (a YCB-Video-layout folder) or the embedded object set."""
        if self._verifier is None:
            from perception.verification.models import from_object_set
            from perception.verification.verifier import PoseVerifier

            self._verifier = PoseVerifier(from_object_set(self.models, self.object_names))
        return self._verifier

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path | None = None,
        refiner: str | Path | None = None,
        device: str | None = None,
        models: str | Path | None = None,
    ) -> PoseEstimator:
        """Load an estimator (and optionally a refiner); with no path, the shipped weights.
        `models`: the objects' textured models for verification (a YCB-Video-layout folder;
        default: the embedded objects)."""
        if path is None:
            path, shipped_refiner = shipped_weights()
            refiner = refiner or shipped_refiner
        dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        net, ckpt = registry.load(path, registry.ESTIMATORS, dev)
        ref = None
        if refiner is not None:
            ref, rc = registry.load(refiner, "refiner", dev)
            checkpoint.check_same_objects(rc, ckpt, f"{refiner} and {path}")
        est = cls(net, ckpt, ref, dev)
        est.models = Path(models) if models else None
        return est

    @property
    def object_names(self) -> list[str]:
        return [o["name"] for o in self.objects]

    def _class_index(self, key: str | int) -> int:
        table = self.by_id if isinstance(key, int | np.integer) else self.by_name
        if key not in table:
            raise KeyError(
                f"this checkpoint was not trained on {key!r}; it knows "
                f"{', '.join(self.object_names)}"
            )
        return table[key]

    @staticmethod
    def check_inputs(rgb: np.ndarray, depth: np.ndarray, K: np.ndarray) -> None:
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"depth {depth.shape} and rgb {rgb.shape[:2]} differ in size")
        valid = depth[np.isfinite(depth) & (depth > 0)]
        if valid.size and np.median(valid) > 20.0:
            raise ValueError(
                f"depth looks like millimetres (median {np.median(valid):.0f}): pass metres, "
                "e.g. depth_mm / 1000.0"
            )
        if K.shape != (3, 3):
            raise ValueError(f"K must be a 3x3 intrinsic matrix, got {K.shape}")

    @profiling.timed("pose network")
    @torch.no_grad()
    def estimate(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        masks: dict[str | int, np.ndarray],
        iterations: int = 2,
        verify: bool = True,
        priors: dict[str, Verification] | None = None,
    ) -> Estimates:
        """Pose of each masked object; objects whose mask has too few depth points are reported in
        `result.skipped` instead of guessed. `verify`: check the network's (refined) pose and its
        alternatives against the image and return the best, with its score and confidence;
        `priors`: the last frame's verifications from the same camera, by object name, which
        spare the full search for the objects that have not moved."""
        self.check_inputs(rgb, depth, K)
        depth = np.where(np.isfinite(depth), depth, 0.0)  # NaN or infinite: missing depth
        if iterations > 0 and self.refiner is None:
            iterations = 0
        result = Estimates()
        rng = np.random.default_rng(0)
        items = []
        for key, mask in masks.items():
            k = self._class_index(key)
            name = self.objects[k]["name"]
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != depth.shape:
                raise ValueError(f"mask of {name} is {mask.shape}, the image {depth.shape}")
            ys, xs = np.nonzero(mask)
            if len(xs) == 0:
                result.skipped[name] = "empty mask"
                continue
            bbox = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
            crop, pts, choose, count = crop_instance(rgb, depth, mask, K, bbox, self.crop, rng)
            if count < self.min_points:
                result.skipped[name] = (
                    f"only {count} pixels with depth in the mask; {self.min_points} needed"
                )
                continue
            sel = rng.choice(len(pts), self.n_points, replace=len(pts) < self.n_points)
            img = (crop.astype(np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
            items.append((name, k, img.transpose(2, 0, 1), pts[sel], choose[sel]))
        if not items:
            return result
        profiling.count("pose network", len(items))  # the frame's objects, in one batch
        batch = {
            "rgb": torch.from_numpy(np.stack([i[2] for i in items])).float(),
            "points": torch.from_numpy(np.stack([i[3] for i in items])).float(),
            "choose": torch.from_numpy(np.stack([i[4] for i in items])).long(),
            "obj": torch.tensor([i[1] for i in items]),
        }
        batch = {k: v.to(self.device) for k, v in batch.items()}
        R, t, score, emb = predict.estimate(self.net, batch)
        if iterations > 0:
            R, t = predict.refine(self.refiner, batch, emb, R, t, iterations)
        for j, (name, *_rest) in enumerate(items):
            Rj = R[j].cpu().numpy().astype(np.float64)
            tj = t[j].cpu().numpy().astype(np.float64)
            T = self.frame_of(name)
            if T is not None:  # the pose of the user's model, not the training model's
                from perception.geometry.model_frames import carry_pose

                Rj, tj = carry_pose(Rj, tj, T)
            result[name] = PoseEstimate(Rj, tj, float(score[j]))
        if verify:
            self._verify(result, rgb, depth, K, masks, priors or {})
        return result

    def _verify(self, result: Estimates, rgb, depth, K, masks: dict, priors: dict) -> None:
        by_key = {self.objects[self._class_index(k)]["name"]: m for k, m in masks.items()}
        for name, est in list(result.items()):
            mask = np.asarray(by_key[name], bool)
            v = self.verifier.verify(name, rgb, depth, K, mask, [est[:2]], priors.get(name))
            result[name] = PoseEstimate(v.R, v.t, v.score, v.confident)
            result.verification[name] = v
