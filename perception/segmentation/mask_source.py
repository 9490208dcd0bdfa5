"""Where the pose estimator's masks come from: `learned` (the segmentation network, the default a
robot can use) or `oracle` (the renderer's segmentation, for comparison)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from perception import checkpoint
from perception.segmentation.data import normalise, to_network
from perception.segmentation.net import SegNet, SegNetConfig
from perception.segmentation.postprocess import Detections, instances

SHIPPED = Path(__file__).resolve().parents[1] / "weights" / "segmentation.pt"
MASK_SOURCES = ("learned", "oracle")


class LearnedMasks:
    """Instance masks predicted from RGB alone."""

    def __init__(
        self, net: SegNet, objects: list[dict], device: torch.device, min_pixels: int = 150
    ):
        self.net, self.objects, self.device = net.eval(), objects, device
        self.class_ids = [o["id"] for o in objects]
        self.name_of = {o["id"]: o["name"] for o in objects}
        self.min_pixels = min_pixels

    @classmethod
    def from_checkpoint(
        cls, path: str | Path | None = None, device: str | None = None
    ) -> LearnedMasks:
        path = Path(path) if path else SHIPPED
        dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        ckpt = checkpoint.load(path, SegNet.architecture, map_location=dev)
        cfg = ckpt["config"]
        net = SegNet(
            SegNetConfig(
                n_classes=cfg["n_classes"],
                widths=tuple(cfg["widths"]),
                input_scale=cfg["input_scale"],
            )
        ).to(dev)
        net.load_state_dict(ckpt["model"])
        return cls(net, ckpt["objects"], dev)

    @torch.no_grad()
    def probabilities(self, rgb: np.ndarray) -> np.ndarray:
        """(C, H, W) class probabilities at the image's full resolution."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        x = normalise(to_network(rgb, self.net.cfg.input_scale))[None].to(self.device)
        logits = F.interpolate(
            self.net(x), size=rgb.shape[:2], mode="bilinear", align_corners=False
        )
        return torch.softmax(logits[0], dim=0).cpu().numpy()

    def detect(self, rgb: np.ndarray) -> Detections:
        return instances(self.probabilities(rgb), self.class_ids, self.min_pixels)

    def masks(self, rgb: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """name -> mask for each object found, and name -> why for those seen too little."""
        det = self.detect(rgb)
        found = {self.name_of[i]: d.mask for i, d in det.found.items()}
        missing = {self.name_of[i]: f"only {n} pixels segmented" for i, n in det.too_small.items()}
        return found, missing


def oracle_masks(frame) -> dict[str, np.ndarray]:
    """The renderer's visible masks of a `scenes.Frame`."""
    return {o.name: o.mask_visible for o in frame.objects if o.px_count_visible > 0}
