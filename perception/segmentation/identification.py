"""Naming object regions by the model that explains them: size first, colour statistics next,
then the verifier's score, and each model given to one region at most.

A region's candidates are the models its observed extents fit inside (a partial view is never
larger than the object: each sorted principal extent of the points, 2nd to 98th percentile, at
most `size_slack` over the model's plus `size_margin`), ranked by how alike the hue and
saturation histograms of the region's pixels and of the model's texture are; the best
`candidates` of them, with the segmentation network's own vote, are verified from ICP's coarse
starts (`perception.verification`), and a candidate's identity score is

    identity = verification score + fitness_weight * fitness
               + silhouette_weight * silhouette + vote_weight * vote

with fitness the share of the region's points within 5 mm of the placed model, silhouette the
share of the placed model's visible surface inside the region, and vote the
share of the region's pixels the network labelled as that model. A region whose best placed
model leaves a large connected part of it unexplained (farther than `explained` from the
model) is split there and both parts are named again: touching objects at one depth have no
depth edge between them. Regions and models are then matched one to one by the largest total
identity (Hungarian); a region whose best identity is under `min_identity` stays unnamed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from perception.verification.score import Observation
from perception.verification.verifier import PoseVerifier, Verification

HUE_BINS, SAT_BINS = 18, 6


@dataclass(frozen=True)
class IdentificationConfig:
    # Chosen on validation frames (docs/segmentation.md, "Appearances it never saw").
    candidates: int = 8  # models verified per region after the size and colour screens
    size_slack: float = 0.2  # an observed extent may exceed the model's by this share ...
    size_margin: float = 0.009  # ... plus this many metres (edge pixels, depth noise)
    fitness_weight: float = 1.0
    silhouette_weight: float = 1.0
    vote_weight: float = 0.0
    min_identity: float = 0.9  # a region explained worse by every model stays unnamed
    # ... and so does one that shows less than this share of the placed model's visible
    # surface: a piece of an object cut off at a depth edge, which a smaller model fits
    min_silhouette: float = 0.5
    absorb: float = 0.7  # an unnamed region this share of whose points a named neighbour's
    # placed model explains joins that neighbour's mask
    explained: float = 0.012  # metres from the placed model within which a point is its own
    split_pixels: int = 400  # an unexplained part at least this large becomes a region
    split_share: float = 0.15  # ... and at least this share of its region
    rounds: int = 3  # of splitting


def _hs_histogram(rgb_pixels: np.ndarray) -> np.ndarray:
    """Normalised (HUE_BINS, SAT_BINS) histogram of (n, 3) uint8 RGB colours."""
    hsv = cv2.cvtColor(rgb_pixels.reshape(-1, 1, 3), cv2.COLOR_RGB2HSV_FULL).reshape(-1, 3)
    hist, _, _ = np.histogram2d(
        hsv[:, 0], hsv[:, 1], bins=(HUE_BINS, SAT_BINS), range=((0, 256), (0, 256))
    )
    return hist / max(hist.sum(), 1.0)


def colour_similarity(a: np.ndarray, b: np.ndarray) -> float:
    """Bhattacharyya coefficient of two normalised histograms: 1 alike, 0 disjoint."""
    return float(np.sqrt(a * b).sum())


def principal_extents(points: np.ndarray, lo: float = 2.0, hi: float = 98.0) -> np.ndarray:
    """Sorted (3,) extents of `points` along their principal axes, between percentiles."""
    centred = points - points.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    along = centred @ axes.T
    ext = np.percentile(along, hi, axis=0) - np.percentile(along, lo, axis=0)
    return np.sort(ext)[::-1]


@dataclass(frozen=True)
class Signature:
    """What a model is screened by: its extents and colour histogram."""

    extents: np.ndarray  # (3,) sorted, metres
    histogram: np.ndarray

    @classmethod
    def of(cls, model) -> Signature:
        colours = np.clip(np.rint(model.colours * 255), 0, 255).astype(np.uint8)
        return cls(principal_extents(model.surface, 0.0, 100.0), _hs_histogram(colours))


@dataclass
class Proposal:
    """One region named as one model: the verification of that model under the region."""

    name: str
    identity: float
    verification: Verification
    fitness: float  # of the best hypothesis: the share of the region's points on the model
    silhouette: float  # ... and of the model's visible surface inside the region


@dataclass
class Identified:
    """name -> mask of the regions named; the regions left unnamed, with why."""

    masks: dict[str, np.ndarray] = field(default_factory=dict)
    proposals: dict[str, Proposal] = field(default_factory=dict)
    unnamed: list[tuple[np.ndarray, str]] = field(default_factory=list)


class Identifier:
    """Names regions against a set of textured models (name -> `TexturedModel`)."""

    def __init__(
        self,
        verifier: PoseVerifier,
        names: list[str],
        cfg: IdentificationConfig = IdentificationConfig(),
    ):
        self.verifier, self.names, self.cfg = verifier, list(names), cfg
        self._signatures: dict[str, Signature] = {}

    def signature(self, name: str) -> Signature:
        if name not in self._signatures:
            self._signatures[name] = Signature.of(self.verifier.models[name])
        return self._signatures[name]

    def candidates(
        self, rgb: np.ndarray, region: np.ndarray, points: np.ndarray, names: list[str]
    ) -> list[str]:
        """Those of `names` whose models the region fits inside, most alike in colour first."""
        cfg = self.cfg
        seen = principal_extents(points)
        hist = _hs_histogram(rgb[region])
        fits = []
        for name in names:
            sig = self.signature(name)
            if np.all(seen <= sig.extents * (1 + cfg.size_slack) + cfg.size_margin):
                fits.append((colour_similarity(hist, sig.histogram), name))
        fits.sort(key=lambda x: -x[0])
        return [name for _, name in fits[: cfg.candidates]]

    def _propose(
        self, rgb, depth, K, region: np.ndarray, votes: dict[str, float], free: list[str]
    ) -> list[Proposal]:
        obs = Observation.from_frame(rgb, depth, region, K)
        if len(obs.points) < 30:
            return []
        names = self.candidates(rgb, region, obs.points, free)
        names += [n for n, v in votes.items() if v >= 0.3 and n not in names and n in free]
        out = []
        for name in names:
            out.append(self.proposal(name, self.verifier.model(name).verify(obs, []), votes))
        return sorted(out, key=lambda p: -p.identity)

    def proposal(self, name: str, v: Verification, votes: dict[str, float]) -> Proposal:
        """`name` with its identity score, from its verification under the region."""
        cfg, best = self.cfg, v.hypotheses[0].score
        identity = (
            v.score
            + cfg.fitness_weight * best.fitness
            + cfg.silhouette_weight * best.silhouette
            + cfg.vote_weight * votes.get(name, 0.0)
        )
        return Proposal(name, identity, v, best.fitness, best.silhouette)

    def _unexplained(
        self,
        depth: np.ndarray,
        K: np.ndarray,
        region: np.ndarray,
        best: Proposal,
        opened: bool = True,
    ) -> np.ndarray:
        """The region's pixels farther than `explained` from the model at its pose, opened
        (unless not `opened`) so that slivers along the outline stay with the region."""
        vs, us = np.nonzero(region & (depth > 0))
        z = depth[vs, us].astype(np.float64)
        pts = np.stack([(us - K[0, 2]) / K[0, 0] * z, (vs - K[1, 2]) / K[1, 1] * z, z], 1)
        v = best.verification
        dist, _ = self.verifier.model(best.name).model.tree.query((pts - v.t) @ v.R)
        far = np.zeros(region.shape, np.uint8)
        far[vs[dist > self.cfg.explained], us[dist > self.cfg.explained]] = 1
        if not opened:
            return far.astype(bool)
        return cv2.morphologyEx(far, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)).astype(bool)

    def _split(self, depth, K, region: np.ndarray, best: Proposal) -> list[np.ndarray]:
        """The region's large unexplained parts, each its own region, and the rest; [] when
        the model explains the region."""
        cfg = self.cfg
        far = self._unexplained(depth, K, region, best)
        n, comp, stats, _ = cv2.connectedComponentsWithStats(far.astype(np.uint8), 8)
        need = max(cfg.split_pixels, cfg.split_share * region.sum())
        parts = [comp == k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= need]
        if not parts:
            return []
        rest = region & ~np.any(parts, axis=0)
        return [rest, *parts] if rest.sum() >= cfg.split_pixels else parts

    def identify(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        regions: list[np.ndarray],
        votes: list[dict[str, float]] | None = None,
        names: list[str] | None = None,
    ) -> Identified:
        """Name each region (regions split where one model explains only part of them) by one
        of `names` (default: every model's)."""
        free = self.names if names is None else names
        votes = votes if votes is not None else [{} for _ in regions]
        queue = list(zip(regions, votes, strict=True))
        done: list[tuple[np.ndarray, list[Proposal]]] = []
        for round_ in range(self.cfg.rounds + 1):
            later = []
            for region, vote in queue:
                props = self._propose(rgb, depth, K, region, vote, free)
                parts = self._split(depth, K, region, props[0]) if props else []
                if parts and round_ < self.cfg.rounds:
                    later += [(p, vote) for p in parts]
                else:
                    done.append((region, props))
            queue = later
            if not queue:
                break
        return self.absorb(depth, K, self._assign(done))

    def _assign(self, done: list[tuple[np.ndarray, list[Proposal]]]) -> Identified:
        out = Identified()
        names = sorted({p.name for _, props in done for p in props})
        if not names:
            out.unnamed = [(r, "no model fits its size") for r, _ in done]
            return out
        gain = np.full((len(done), len(names)), -1e3)
        for i, (_, props) in enumerate(done):
            for p in props:
                gain[i, names.index(p.name)] = p.identity
        rows, cols = linear_sum_assignment(-gain)
        given = dict(zip(rows, cols, strict=True))
        for i, (region, props) in enumerate(done):
            p = next((p for p in props if i in given and p.name == names[given[i]]), None)
            if p is not None and self._names_it(p):
                out.masks[p.name], out.proposals[p.name] = region, p
            else:
                out.unnamed.append((region, self._why_unnamed(props)))
        return out

    def _names_it(self, p: Proposal) -> bool:
        return p.identity >= self.cfg.min_identity and p.silhouette >= self.cfg.min_silhouette

    def _why_unnamed(self, props: list[Proposal]) -> str:
        if not props:
            return "no model fits its size"
        best = props[0]
        if best.silhouette < self.cfg.min_silhouette:
            return "only a part of any model: a piece of an object cut off at an edge"
        if self._names_it(best):
            return f"best explained by {best.name}, which another region explains better"
        return "no model explains it"

    def absorb(self, depth: np.ndarray, K: np.ndarray, found: Identified) -> Identified:
        """Unnamed regions that a named neighbour's placed model explains join its mask: the
        pieces a depth edge cut off an object (a drill's handle from its body)."""
        kernel = np.ones((5, 5), np.uint8)
        left = []
        for region, why in found.unnamed:
            near = cv2.dilate(region.astype(np.uint8), kernel).astype(bool)
            best, share = None, self.cfg.absorb
            for name, mask in found.masks.items():
                if not (near & mask).any():
                    continue
                far = self._unexplained(depth, K, region, found.proposals[name], opened=False)
                pts = (region & (depth > 0)).sum()
                explained = 1.0 - far.sum() / max(pts, 1)
                if explained >= share:
                    best, share = name, explained
            if best is None:
                left.append((region, why))
            else:
                found.masks[best] = found.masks[best] | region
        found.unnamed = left
        return found
