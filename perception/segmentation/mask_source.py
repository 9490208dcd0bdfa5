"""Where the pose estimator's masks come from: `learned` (the segmentation network, the default a
robot can use), `instances` (its foreground named by the scene's models, `instances.py`) or
`oracle` (the renderer's segmentation, for comparison)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from perception.nn import checkpoint, registry
from perception.nn.segnet import SegNet
from perception.segmentation.data import depth_to_network, normalise, to_network
from perception.segmentation.guided_filter import refine_labels
from perception.segmentation.guided_settings import DEFAULT, GuidedRefinement
from perception.segmentation.postprocess import Detections, instances_from_labels
from perception.shipped import SEGMENTATION

# "instances": the network's foreground named by the scene's models (`instances.py`), for
# appearances the network was not trained on
# Bumped when the same weights give other masks (2: maps of top-left-trained networks shifted
# back half a camera pixel; 3: outlines refined by the guided filter), so that evaluations
# cached by the weights' digest are redone.
MASK_PIPELINE = 3


def pipeline_key(guided: GuidedRefinement | None) -> str:
    """What, besides the weights, decides the masks: for cache keys."""
    return f"{MASK_PIPELINE}-{guided.key if guided else 'raw'}"


@functools.lru_cache(maxsize=4)  # one camera size per run: built once, not every frame
def _shifted_grid(
    size: tuple[int, int], shape: tuple[int, int], shift: float, device: torch.device
) -> torch.Tensor:
    """grid_sample's (1, H, W, 2) grid that reads an (h, w) map `shift` map pixels down and
    right of the centred (align_corners=False) placement."""
    axes = [
        (2 * ((torch.arange(n, device=device) + 0.5) * m / n - 0.5 + shift) + 1) / m - 1
        for n, m in zip(size, shape, strict=True)
    ]
    gy, gx = torch.meshgrid(*axes, indexing="ij")
    return torch.stack([gx, gy], dim=-1)[None]


class LearnedMasks:
    """Instance masks predicted from the image: colour, and depth where the network reads it."""

    def __init__(
        self,
        net: SegNet,
        objects: list[dict],
        device: torch.device,
        min_pixels: int = 150,
        path: Path | None = None,
        guided: GuidedRefinement | None = DEFAULT,
    ):
        self.net, self.objects, self.device = net.eval(), objects, device
        self.path = path  # the weights file, when loaded from one
        self.guided = guided  # None: the network's upsampled argmax, outlines unrefined
        self.class_ids = [o["id"] for o in objects]
        self.name_of = {o["id"]: o["name"] for o in objects}
        self.min_pixels = min_pixels

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path | None = None,
        device: str | None = None,
        guided: GuidedRefinement | None = DEFAULT,
    ) -> LearnedMasks:
        path = Path(path) if path else SEGMENTATION
        dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        net, ckpt = registry.load(path, SegNet.architecture, dev)
        return cls(net, ckpt["objects"], dev, path=path, guided=guided)

    @property
    def pipeline(self) -> str:
        return pipeline_key(self.guided)

    @property
    def cache_key(self) -> str:
        """New weights, or the same read another way, give a new key (crops cached by it)."""
        digest = checkpoint.digest(self.path) if self.path else f"unsaved-{id(self.net)}"
        return f"learned-{digest}-{self.pipeline}"

    def object_masks(
        self, rgb: np.ndarray, depth: np.ndarray | None, K: np.ndarray | None = None
    ) -> dict[int, np.ndarray]:
        """obj_id -> mask for each object found (`perception.data.crops.MaskPredictor`; the
        camera matrix is not needed by the network's classes)."""
        return {i: d.mask for i, d in self.detect(rgb, depth).found.items()}

    @property
    def needs_depth(self) -> bool:
        return self.net.cfg.depth

    def _input(self, rgb: np.ndarray, depth: np.ndarray | None) -> torch.Tensor:
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        scale = self.net.cfg.input_scale
        if not self.needs_depth:
            return normalise(to_network(rgb, scale))
        if depth is None:
            raise ValueError(
                "this segmentation network reads depth as well as colour: pass the depth "
                "image (H, W) in metres"
            )
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"depth {depth.shape} and rgb {rgb.shape[:2]} differ in size")
        depth = np.where(np.isfinite(depth), depth, 0.0)  # NaN or infinite: missing
        if np.max(depth, initial=0.0) > 20.0:
            raise ValueError(
                f"depth reaches {np.nanmax(depth):.0f}: that is millimetres; pass metres "
                "(divide by 1000)"
            )
        small = depth_to_network(depth, scale, self.net.cfg.centred)
        return normalise(to_network(rgb, scale), small)

    def _logits(self, rgb: np.ndarray, depth: np.ndarray | None) -> torch.Tensor:
        """(C, h, w) at the network's resolution."""
        return self.net(self._input(rgb, depth)[None].to(self.device))[0]

    def _upsample(self, x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        """(C, h, w) at the network's resolution -> (C, H, W), bilinear."""
        if self.net.cfg.centred:
            return F.interpolate(x[None], size=size, mode="bilinear", align_corners=False)[0]
        # A network trained on top-left labels (see SegNetConfig.centred) places each map
        # pixel at its footprint's top-left camera pixel: sample (1 - scale) / 2 of a map pixel
        # further down and right than the centred convention does.
        shift = 0.5 * (1 - self.net.cfg.input_scale)
        xy = _shifted_grid(tuple(size), tuple(x.shape[-2:]), shift, x.device).to(x.dtype)
        return F.grid_sample(
            x[None], xy, mode="bilinear", padding_mode="border", align_corners=False
        )[0]

    @torch.no_grad()
    def probabilities(self, rgb: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
        """(C, H, W) the network's class probabilities upsampled to the image's resolution,
        without the guided filter's refinement; `depth` (metres) is required by networks
        trained with it (`needs_depth`)."""
        logits = self._logits(rgb, depth)
        return torch.softmax(self._upsample(logits, rgb.shape[:2]), dim=0).cpu().numpy()

    @torch.no_grad()
    def classify(
        self, rgb: np.ndarray, depth: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The class map (H, W) uint8 at full resolution, 0 the background, and each pixel's
        probability of its class (H, W). The map is the argmax of the upsampled logits (as in
        `probabilities`), its outlines refined by the guided filter unless `guided` is None;
        the probability is taken at the network's resolution and upsampled: a full-size
        softmax over all C maps would cost more than the network."""
        logits = self._logits(rgb, depth)
        size = rgb.shape[:2]
        if self.guided is None:
            # max().indices, not argmax(): torch's argmax over the leading dim is 10x slower
            labels = self._upsample(logits, size).max(dim=0).indices.to(torch.uint8)
        else:
            labels = self._refined_labels(logits, rgb)
        confidence = self._upsample(torch.softmax(logits, dim=0).amax(dim=0, keepdim=True), size)
        return labels.cpu().numpy(), confidence[0].cpu().numpy()

    def _refined_labels(self, logits: torch.Tensor, rgb: np.ndarray) -> torch.Tensor:
        s = self.guided.subsample
        coarse = self._upsample(logits, (max(1, rgb.shape[0] // s), max(1, rgb.shape[1] // s)))
        return refine_labels(torch.softmax(coarse, dim=0), rgb, self.guided).to(torch.uint8)

    def detect(self, rgb: np.ndarray, depth: np.ndarray | None = None) -> Detections:
        """Instance masks at full resolution: one region per object class (`postprocess`)."""
        return self.detect_from(*self.classify(rgb, depth))

    def detect_from(self, labels: np.ndarray, confidence: np.ndarray) -> Detections:
        """`detect` from a class map and confidence `classify` gave."""
        return instances_from_labels(labels, confidence, self.class_ids, self.min_pixels)

    def masks(
        self, rgb: np.ndarray, depth: np.ndarray | None = None, K: np.ndarray | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """name -> mask for each object found, and name -> why for those seen too little (`K`,
        which `InstanceMasks.masks` needs, is not needed by the network's classes)."""
        det = self.detect(rgb, depth)
        found = {self.name_of[i]: d.mask for i, d in det.found.items()}
        missing = {self.name_of[i]: f"only {n} pixels segmented" for i, n in det.too_small.items()}
        return found, missing


def oracle_masks(frame) -> dict[str, np.ndarray]:
    """The renderer's visible masks of a `scenes.Frame`."""
    return {o.name: o.mask_visible for o in frame.objects if o.px_count_visible > 0}
