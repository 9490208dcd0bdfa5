"""Verification of pose hypotheses against the image: the last stage of refinement.

Hypotheses for one object: the poses it is given (the network's, the refiner's), each moved by
the model's near-symmetries, and ICP's coarse starts (the 24 cube rotations at the cloud's
centroid). Each is polished by point-to-plane ICP on a subsample of the observed points and
scored (`perception.verification.score`); the best is refined by ICP on all of them and
reported with its score and its margin to the best hypothesis that is a different pose (more
than `distinct` apart in ADD, or ADD-S for the objects treated as symmetric). A small margin
means the image does not tell the two apart: the pose is reported as ambiguous.

With `network_first`, the network's pose is searched first, with its twins alone, and the coarse
starts run only where that search is not confident enough. An object verified in the last frame
from the same camera starts from that verification's best hypotheses instead, and the full
search runs only where the object looks moved (`prior`). Where the full search's best pose does
not explain the mask, it runs again wider (every coarse start, more ICP steps each).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from perception.geometry import metrics
from perception.geometry.icp import PointToPlaneIcp, cube_rotations
from perception.verification.appearance import TexturedModel
from perception.verification.preparation import prepare
from perception.verification.score import Observation, Score, ScoreConfig, score, score_many
from perception.verification.symmetries import SymmetryConfig, principal_axes
from scenes.profiling import phase, timed


@dataclass(frozen=True)
class VerifierConfig:
    score: ScoreConfig = field(default_factory=ScoreConfig)
    symmetry: SymmetryConfig = field(default_factory=SymmetryConfig)
    coarse: bool = True  # add ICP's coarse starts to the hypotheses
    # The search's breadth (coarse starts kept, twins, hypotheses polished again) was chosen on
    # the validation split (docs/verification.md): 10, 24, 3 gave 92.4 ADD(S) AUC, 16, 72, 8
    # 95.3, within the time target.
    coarse_keep: int = 16  # the best coarse starts kept after screening
    coarse_iterations: int = 4  # ICP steps of each coarse start before screening
    twins: int = 72  # near-symmetric twins tried, of the best polished hypotheses first
    polished: int = 8  # the best scored hypotheses polished again and rescored
    screen_points: int = 150  # observed points for polishing and screening
    polish_iterations: int = 8
    points: int = 300  # observed points for the final, exact refinement
    final_iterations: int = 10
    coarse_points: int = 80  # observed points for screening the coarse starts
    grid: float = 0.004  # metres: cells of the nearest-point table used while polishing
    distinct: float = 0.02  # metres: hypotheses further apart than this are other poses
    # Score margin above which a pose is confident: the smallest whose share of confident poses
    # within 2 cm ADD(S) on the validation split has its 95% Wilson lower bound at 98% or more
    # (0.3: 99.3% of 71.5%, bound 98.4%; docs/verification.md).
    margin: float = 0.3
    # Nor is a pose confident whose model does not explain its mask: less than this share of
    # the placed model's visible surface inside the mask at the observed depth (silhouette),
    # or of the mask's points on the model (fitness). A mask on another object than the one
    # named (docs/verification.md) fails it.
    explains: float = 0.5
    # From the network's pose first (`network_first`, off by default): the search from the given
    # starts and their twins alone, without the coarse starts; its pose stands where it is
    # confident with a margin above `network_margin`, measured to another pose (or the object
    # is treated as symmetric, whose twins are its own pose), and the full search runs
    # otherwise. Its rivals are the twins alone, so its margin needs more than the full
    # search's: 1.0 is the smallest whose poses within 2 cm on data/val400's validation split have
    # their 95% Wilson lower bound at 98% (the rule `margin` was chosen by; 100% of 23% spared,
    # where 0.3 spares 58% at 97.9%, bound 96.3%). Sparing 23% does not pay for the search it adds
    # to the rest, hence off (docs/verification.md, "From the network's pose").
    network_first: bool = False
    network_margin: float = 1.0
    # Where the full search's best pose does not explain the mask (`explains`), its starts all
    # missed the object's basin: the search runs again with every coarse start kept and more
    # ICP steps each (`wide_keep`, `wide_iterations`), and the better-scoring result stands.
    wide: bool = True
    wide_keep: int = 48
    wide_iterations: int = 8
    # From the last frame's verification of the same object (`verify(..., prior=...)`), where
    # that was confident and the object looks the same (its mask overlapping the last one's by
    # `prior_iou`, the depth within `prior_depth` metres, median): the prior's best hypotheses
    # are the starts, without the coarse search or new twins, and the result stands if its
    # best is the prior's pose (within `distinct`) scoring at most `prior_drop` less.
    # Otherwise the full search runs: a neighbour picked away uncovers more of the object,
    # which the search may read better, and an ambiguous pose gets the search's fresh chance
    # in every frame.
    prior_iou: float = 0.95
    prior_depth: float = 0.002
    prior_keep: int = 16
    prior_drop: float = 0.1


@dataclass(frozen=True)
class Hypothesis:
    R: np.ndarray
    t: np.ndarray
    score: Score
    origin: str  # "start", "symmetry", "coarse"


@dataclass(frozen=True)
class Verification:
    R: np.ndarray
    t: np.ndarray
    score: float
    margin: float  # to the best hypothesis that is another pose (inf when there is none)
    confident: bool
    hypotheses: list[Hypothesis]  # every hypothesis weighed, best first
    explains: bool = True  # whether the model at this pose explains the mask at all
    from_prior: bool = False  # found from the last frame's hypotheses, without the full search
    from_network: bool = False  # found from the network's pose alone, without the full search
    widened: bool = False  # found by the wider search, the full one's best not explaining the mask
    observation: Observation | None = None  # what it was verified against


class ModelVerifier:
    """One object's model, its ICP solvers and its near-symmetries, prepared once."""

    @timed("verification preparation")
    def __init__(self, model: TexturedModel, cfg: VerifierConfig = VerifierConfig()):
        self.model, self.cfg = model, cfg
        self.icp = PointToPlaneIcp(model.points, model.normals)
        prepared = prepare(model, cfg.symmetry, cfg.grid)  # kept on disk: once per machine
        self.fast = PointToPlaneIcp(model.points, model.normals, grid=prepared.grid)
        self.symmetries = prepared.symmetries
        self._model_axes = principal_axes(model.surface)
        _ = model.detail  # prepared with the rest, not on the first score
        rng = np.random.default_rng(0)
        self._metric_points = model.points[rng.permutation(len(model.points))[:500]]

    def _polish_all(self, obs: Observation, sub: np.ndarray, poses: list, origins: list[str]):
        """Polish several poses at once on `sub` and score them."""
        if not poses:
            return []
        Rs = np.stack([R for R, _ in poses])
        ts = np.stack([t for _, t in poses])
        Rs, ts, _ = self.fast.refine_many(sub, Rs, ts, self.cfg.polish_iterations)
        return self._scored_many(obs, Rs, ts, origins)

    def _coarse_starts(
        self, sub: np.ndarray, keep: int, iterations: int
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Orientations from two families, each placed so that the model's near side lies at
        the cloud (its centroid pushed back along the viewing ray by the depth the model has
        in that orientation) and given `iterations` ICP steps; the `keep` best fits. The
        families: the 24 cube rotations, and the 24 rotations that map the model's principal
        axes onto the cloud's (a partial view's axes are rough, but they catch yaws between
        the cubes')."""
        centre = sub.mean(axis=0)
        ray = centre / np.linalg.norm(centre)
        centred = self.model.points - self.model.centroid
        cloud_axes = principal_axes(sub)
        orientations = cube_rotations()
        orientations += [cloud_axes.T @ C @ self._model_axes for C in cube_rotations()]
        Rs = np.stack(orientations)
        depth = np.einsum("mj,bij,i->bm", centred, Rs, ray)
        reach = 0.4 * (depth.max(axis=1) - depth.min(axis=1))
        ts = centre + reach[:, None] * ray - Rs @ self.model.centroid
        Rs, ts, fitness = self.fast.refine_many(sub, Rs, ts, iterations)
        best = np.argsort(-fitness, kind="stable")[:keep]
        return [(Rs[k], ts[k]) for k in best]

    def _distances(self, a: Hypothesis, others: list[Hypothesis]) -> np.ndarray:
        """ADD (ADD-S for the objects treated as symmetric) from `a` to each of `others`."""
        if not others:
            return np.zeros(0)
        many = metrics.adds_many if self.model.symmetric else metrics.add_many
        Rs, ts = np.stack([h.R for h in others]), np.stack([h.t for h in others])
        return many(a.R, a.t, Rs, ts, self._metric_points)

    def _best_rival(
        self, best: Hypothesis, rest: list[Hypothesis], chunk: int = 8
    ) -> Hypothesis | None:
        """The best-scoring of `rest` that is another pose than `best` (further than `distinct`
        in ADD, or ADD-S for the objects treated as symmetric), None when there is none: what
        the margin is measured to. In order of score, a few at a time, up to the first that is
        far: most of the best hypotheses are `best` itself polished again. ADD-S is never more
        than ADD, so it is measured only where ADD is far."""
        ranked = sorted(rest, key=lambda h: -h.score.total)
        pts = self._metric_points
        for at in range(0, len(ranked), chunk):
            hs = ranked[at : at + chunk]
            Rs, ts = np.stack([h.R for h in hs]), np.stack([h.t for h in hs])
            far = metrics.add_many(best.R, best.t, Rs, ts, pts) > self.cfg.distinct
            if self.model.symmetric and far.any():
                far[far] = (
                    metrics.adds_many(best.R, best.t, Rs[far], ts[far], pts) > self.cfg.distinct
                )
            if far.any():
                return hs[int(np.argmax(far))]
        return None

    def _scored(self, obs: Observation, R, t, origin: str) -> Hypothesis:
        s = score(self.model, obs, R, t, self.cfg.score, self.fast.tree)
        return Hypothesis(R, t, s, origin)

    def _scored_many(self, obs: Observation, Rs, ts, origins: list[str]) -> list[Hypothesis]:
        scores = score_many(self.model, obs, Rs, ts, self.cfg.score, self.fast.tree)
        return [Hypothesis(*x) for x in zip(Rs, ts, scores, origins, strict=True)]

    def _twins(self, obs: Observation, ranked: list[Hypothesis]) -> list[Hypothesis]:
        """The best hypotheses turned by the near-symmetries: they fit the depth as well (so
        they are scored without polishing) and differ in what the image shows."""
        poses = []
        for h in ranked:
            for S in self.symmetries:
                if len(poses) >= self.cfg.twins:
                    break
                # The model turned by S about its centroid, then placed by the hypothesis.
                poses.append((h.R @ S[:3, :3], h.R @ S[:3, 3] + h.t))
        if not poses:
            return []
        Rs, ts = np.stack([R for R, _ in poses]), np.stack([t for _, t in poses])
        return self._scored_many(obs, Rs, ts, ["symmetry"] * len(poses))

    def hypotheses(
        self,
        obs: Observation,
        starts: list[tuple[np.ndarray, np.ndarray]],
        coarse: bool | None = None,
        wide: bool = False,
    ):
        """Every hypothesis, polished on a subsample and scored, best first; `coarse` (default:
        the configuration's) adds ICP's coarse starts, `wide` all of them, given more steps."""
        cfg = self.cfg
        coarse = cfg.coarse if coarse is None else coarse
        sub = self._screen_points(obs)
        seeds = list(starts)
        origins = ["start"] * len(seeds)
        if coarse or not starts:
            keep, steps = cfg.coarse_keep, cfg.coarse_iterations
            if wide:
                keep, steps = cfg.wide_keep, cfg.wide_iterations
            found = self._coarse_starts(sub[: cfg.coarse_points], keep, steps)
            seeds, origins = seeds + found, origins + ["coarse"] * len(found)
        ranked = self._polish_all(obs, sub, seeds, origins)
        ranked.sort(key=lambda h: h.score.total, reverse=True)
        ranked += self._twins(obs, ranked)
        ranked.sort(key=lambda h: h.score.total, reverse=True)
        top = ranked[: cfg.polished]
        again = self._polish_all(obs, sub, [(h.R, h.t) for h in top], [h.origin for h in top])
        return sorted(again + ranked[cfg.polished :], key=lambda h: h.score.total, reverse=True)

    def verify(
        self,
        obs: Observation,
        starts: list[tuple[np.ndarray, np.ndarray]],
        prior: Verification | None = None,
    ) -> Verification:
        """The best hypothesis, refined on all the observed points, with its margin. With the
        `prior` verification of the same object from the same camera, confident, and the object
        looking the same: from its hypotheses, without the full search where they still hold."""
        if len(obs.points) < 6:
            raise ValueError(f"{self.model.name}: {len(obs.points)} observed points, too few")
        if prior is not None and prior.confident and self._looks_the_same(prior.observation, obs):
            kept = self._from_prior(obs, starts, prior)
            if kept is not None:
                return kept
        if self.cfg.network_first and self.cfg.coarse and starts:
            kept = self._from_network(obs, starts)
            if kept is not None:
                return kept
        v = self._settled(obs, self.hypotheses(obs, starts))
        if self.cfg.wide and self.cfg.coarse and not v.explains:
            with phase("verification, wider search"):
                wider = self._settled(obs, self.hypotheses(obs, starts, wide=True))
            if wider.score > v.score:
                v = replace(wider, widened=True)
        return replace(v, observation=obs)

    def _screen_points(self, obs: Observation) -> np.ndarray:
        """The observed points hypotheses are polished and screened on: a seeded subsample."""
        rng = np.random.default_rng(0)
        return obs.points[rng.permutation(len(obs.points))[: self.cfg.screen_points]]

    def _looks_the_same(self, before: Observation | None, now: Observation) -> bool:
        """Whether the object's mask and depth are as they were: the mask overlapping the one
        before by `prior_iou` (intersection over union) and the depth where both have it within
        `prior_depth` (median)."""
        if before is None or before.mask.shape != now.mask.shape:
            return False
        both, either = before.mask & now.mask, before.mask | now.mask
        if both.sum() < self.cfg.prior_iou * either.sum():
            return False
        a, b = before.depth[both], now.depth[both]
        seen = (a > 0) & (b > 0)
        return bool(seen.any() and np.median(np.abs(a[seen] - b[seen])) <= self.cfg.prior_depth)

    def _settled(self, obs: Observation, ranked: list[Hypothesis]) -> Verification:
        """The best of `ranked` refined on all the observed points, judged against the rest."""
        best = ranked[0]
        rng = np.random.default_rng(1)
        pts = obs.points[rng.permutation(len(obs.points))[: self.cfg.points]]
        res = self.icp.refine(pts, best.R, best.t, self.cfg.final_iterations)
        final = self._scored(obs, res.R, res.t, best.origin)
        if final.score.total < best.score.total:  # the refinement slid off: keep what scored
            final = best
        return self.verdict(final, ranked[1:])

    def _from_network(self, obs: Observation, starts: list) -> Verification | None:
        """The search from `starts` and their twins alone; None where its pose is not confident
        with a margin above `network_margin`, or where the margin was measured to no other pose
        (an object without near-symmetries, or whose twins all came back to it) and the object
        is not treated as symmetric."""
        with phase("verification from the network"):
            v = self._settled(obs, self.hypotheses(obs, starts, coarse=False))
            if not v.confident or v.margin <= self.cfg.network_margin:
                return None
            if v.margin == float("inf") and not self.model.symmetric:
                return None
            return replace(v, from_network=True, observation=obs)

    def _from_prior(self, obs: Observation, starts: list, prior: Verification):
        """The last frame's best hypotheses (its pose and the rivals its margin was measured
        against, twins among them), as they were and polished on this frame, scored with
        `starts`; None where the object looks moved: its best is another pose than the
        prior's, or scores more than `prior_drop` below it. The object unmoved, the search's
        other starts would find what they found before, so they are spared."""
        cfg = self.cfg
        with phase("verification from the last frame"):
            carried = prior.hypotheses[: cfg.prior_keep]
            origins = [h.origin for h in carried]
            poses = list(starts) + [(h.R, h.t) for h in carried]
            ranked = self._polish_all(
                obs, self._screen_points(obs), poses, ["start"] * len(starts) + origins
            )
            # As they were too: polishing on a subsample can move a pose refined on every point.
            Rs, ts = np.stack([h.R for h in carried]), np.stack([h.t for h in carried])
            ranked += self._scored_many(obs, Rs, ts, origins)
            ranked.sort(key=lambda h: h.score.total, reverse=True)
            best = ranked[0]
            # The prior's own pose is its first hypothesis (`verdict` puts the best first).
            moved = self._distances(best, carried[:1])[0]
            if moved > cfg.distinct or best.score.total < prior.score - cfg.prior_drop:
                return None
            return replace(self._settled(obs, ranked), from_prior=True, observation=obs)

    def verdict(
        self, best: Hypothesis, rest: list[Hypothesis], margin: float | None = None
    ) -> Verification:
        """`best` reported with its margin to the best of `rest` that is another pose, confident
        above `margin` (default: the configuration's) if its model explains the mask."""
        cfg = self.cfg
        rival = self._best_rival(best, rest)
        gap = best.score.total - rival.score.total if rival else float("inf")
        explains = min(best.score.silhouette, best.score.fitness) >= cfg.explains
        needed = cfg.margin if margin is None else margin
        return Verification(
            best.R,
            best.t,
            best.score.total,
            gap,
            bool(gap > needed and explains),
            [best, *rest],
            bool(explains),
        )


class PoseVerifier:
    """Verification for a set of objects: each one's `ModelVerifier` prepared on first use."""

    def __init__(self, models: dict, cfg: VerifierConfig = VerifierConfig()):
        self.models, self.cfg = models, cfg
        self._prepared: dict = {}

    def __contains__(self, key) -> bool:
        return key in self.models

    def model(self, key) -> ModelVerifier:
        if key not in self._prepared:
            self._prepared[key] = ModelVerifier(self.models[key], self.cfg)
        return self._prepared[key]

    @timed("verification")
    def verify(
        self,
        key,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        mask: np.ndarray,
        starts: list[tuple[np.ndarray, np.ndarray]] = (),
        prior: Verification | None = None,
    ) -> Verification:
        """The verified pose of object `key` seen under `mask`, from `starts` (none: ICP's
        coarse starts alone) and the `prior` verification of it from the same camera."""
        obs = Observation.from_frame(rgb, depth, mask, K)
        return self.model(key).verify(obs, list(starts), prior)
