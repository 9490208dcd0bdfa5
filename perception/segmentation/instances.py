"""`InstanceMasks`: masks that hold on appearances the segmentation network never saw.

The network's own mask of a class is kept where that class's model explains it (its
confidence, and the verified model's silhouette and score, over thresholds): on the textures
it was trained on, that is nearly every mask. The rest of the foreground (of a second network
where one is given: the shipped one fine-tuned on random appearances), which carries over to
new textures far better than classes do, is cut into regions at depth edges (`regions`) and
each region is named by the model that explains it best among those not yet taken
(`identification`). A user's own models therefore work without retraining, as long as the
networks still tell objects from the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from perception.segmentation.identification import (
    IdentificationConfig,
    Identified,
    Identifier,
    Proposal,
)
from perception.segmentation.mask_source import LearnedMasks
from perception.segmentation.regions import RegionConfig, object_regions
from perception.shipped import SEGMENTATION_APPEARANCE
from perception.verification.score import Observation
from perception.verification.verifier import PoseVerifier


@dataclass(frozen=True)
class TrustConfig:
    """When the network's own mask of a class is kept as it is (chosen on validation frames of
    proxy and photographic textures, docs/segmentation.md)."""

    confidence: float = 0.9  # mean class probability over the mask
    silhouette: float = 0.7  # share of the placed model's visible surface inside the mask
    score: float = 1.2  # the verification score of the model under the mask
    screened: bool = True  # and the class must pass identification's size and colour screens


@dataclass(frozen=True)
class InstanceConfig:
    trust: TrustConfig = field(default_factory=TrustConfig)
    regions: RegionConfig = field(default_factory=RegionConfig)
    identification: IdentificationConfig = field(default_factory=IdentificationConfig)


class InstanceMasks:
    """Instance masks named by the scene's textured models (name -> `TexturedModel`)."""

    def __init__(
        self,
        net: LearnedMasks,
        verifier: PoseVerifier,
        names: list[str] | None = None,
        cfg: InstanceConfig = InstanceConfig(),
        ids: dict[str, int] | None = None,
        foreground: LearnedMasks | None = None,
    ):
        """`names`: the models the scene may hold (default: all the verifier's); `ids`: name
        -> object id for `object_masks` (default: the network's); `foreground`: a second
        network whose foreground and votes name the regions (default: `net`'s own)."""
        if foreground is not None and foreground.class_ids != net.class_ids:
            raise ValueError(
                "the foreground network segments other classes than the class network: its "
                "votes would name the wrong models; pass two networks of one object set"
            )
        self.net, self.verifier, self.cfg = net, verifier, cfg
        self.foreground = foreground
        if names is None:  # a lazily built set of models knows its names before its models
            names = sorted(getattr(verifier.models, "names", verifier.models.keys()))
        self.names = list(names)
        self.id_of = ids if ids is not None else {o["name"]: o["id"] for o in net.objects}
        self.identifier = Identifier(verifier, self.names, cfg.identification)

    @classmethod
    def from_checkpoint(
        cls,
        models: dict,
        path: str | Path | None = None,
        names: list[str] | None = None,
        cfg: InstanceConfig = InstanceConfig(),
        ids: dict[str, int] | None = None,
        foreground: str | Path | None = SEGMENTATION_APPEARANCE,
    ) -> InstanceMasks:
        """`models`: name -> TexturedModel (`perception.verification.models`), the objects the
        scene may hold, or a `PoseVerifier` of them to share; `path`: the network whose class
        masks are kept where their models explain them (default: the shipped one);
        `foreground`: the network whose foreground the other regions come from (default: the
        shipped appearance-trained one; None: `path`'s own)."""
        verifier = models if isinstance(models, PoseVerifier) else PoseVerifier(models)
        fg = LearnedMasks.from_checkpoint(foreground) if foreground is not None else None
        return cls(LearnedMasks.from_checkpoint(path), verifier, names, cfg, ids, fg)

    @classmethod
    def for_data(
        cls,
        root: Path,
        net: LearnedMasks | str | Path | None = None,
        verifier: PoseVerifier | None = None,
        foreground: str | Path | None = SEGMENTATION_APPEARANCE,
    ) -> InstanceMasks:
        """Over a BOP data set's own textured models (ROOT/models), its object ids as the ids;
        `net`: the class network or its weights (default: the shipped ones); `verifier` (keyed
        by name) to share one whose models are prepared already."""
        from perception.verification.models import from_bop

        models = from_bop(root)
        ids = {m.name: i for i, m in models.items()}
        verifier = verifier or PoseVerifier({m.name: m for m in models.values()})
        if not isinstance(net, LearnedMasks):
            net = LearnedMasks.from_checkpoint(net)
        fg = LearnedMasks.from_checkpoint(foreground) if foreground is not None else None
        return cls(net, verifier, list(ids), ids=ids, foreground=fg)

    @property
    def cache_key(self) -> str:
        fg = f"-{self.foreground.cache_key}" if self.foreground is not None else ""
        return f"instances-{self.net.cache_key}{fg}"

    def _trusted(self, rgb, depth, K, name: str, det) -> Proposal | None:
        """The verification of the network's mask of `name` when its model explains it."""
        trust = self.cfg.trust
        if det.confidence < trust.confidence:
            return None
        obs = Observation.from_frame(rgb, depth, det.mask, K)
        if len(obs.points) < 30:
            return None
        if trust.screened and name not in self.identifier.candidates(
            rgb, det.mask, obs.points, self.names
        ):
            return None  # too small for what it saw, or unlike it in colour
        v = self.verifier.model(name).verify(obs, [])
        best = v.hypotheses[0].score
        if best.silhouette < trust.silhouette or v.score < trust.score:
            return None
        return self.identifier.proposal(name, v, {name: 1.0})

    def identify(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray) -> Identified:
        """Every object found: its mask and the proposal that named it."""
        K = np.asarray(K, dtype=np.float64)
        labels, confidence = self.net.classify(rgb, depth)
        det = self.net.detect_from(labels, confidence)
        kept = Identified()
        for obj_id, d in det.found.items():
            name = self.net.name_of[obj_id]
            if name not in self.names:
                continue
            p = self._trusted(rgb, depth, K, name, d)
            if p is not None:
                kept.masks[name], kept.proposals[name] = d.mask, p
        if self.foreground is not None:
            labels, _ = self.foreground.classify(rgb, depth)
        rest = labels > 0
        if kept.masks:
            # A pixel-wide seam around the kept masks would otherwise be left as slivers.
            taken = np.any(list(kept.masks.values()), axis=0).astype(np.uint8)
            rest &= ~cv2.dilate(taken, np.ones((5, 5), np.uint8)).astype(bool)
        regions = object_regions(rest, depth, self.cfg.regions)
        votes = [self._votes(labels, r) for r in regions]
        free = [n for n in self.names if n not in kept.masks]
        if free and regions:
            found = self.identifier.identify(rgb, depth, K, regions, votes, free)
        else:
            found = Identified(unnamed=[(r, "every model is taken") for r in regions])
        found.masks.update(kept.masks)
        found.proposals.update(kept.proposals)
        return found

    def _votes(self, labels: np.ndarray, region: np.ndarray) -> dict[str, float]:
        """name -> share of the region's pixels the network gave that class."""
        ids, counts = np.unique(labels[region], return_counts=True)
        total = max(int(region.sum()), 1)
        return {
            self.net.name_of[self.net.class_ids[i - 1]]: c / total
            for i, c in zip(ids, counts, strict=True)
            if i > 0
        }

    def masks(
        self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray
    ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """name -> mask for each object named; for the regions left unnamed, why (keyed
        "region N")."""
        found = self.identify(rgb, depth, K)
        why = {f"region {k}": reason for k, (_, reason) in enumerate(found.unnamed)}
        return dict(found.masks), why

    def object_masks(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray) -> dict:
        """obj_id -> mask (`perception.data.crops.MaskPredictor`)."""
        found = self.identify(rgb, depth, K)
        return {self.id_of[n]: m for n, m in found.masks.items() if n in self.id_of}
