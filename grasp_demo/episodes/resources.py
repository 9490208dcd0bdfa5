"""What the episodes run by one process share: the networks and mask sources, loaded once, and
verification's per-object preparation, made once per object and kept.

An evaluation's worker (a pool process or a Ray actor) holds one `Resources` from episode to
episode; a lone episode makes its own. Nothing here changes an episode's result: every item is
a pure function of its key (the checkpoint paths, the object set's folder).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from grasp_demo.episodes.pose_sources import Masks, PoseSource

if TYPE_CHECKING:
    from scenes.scene import Scene


class Resources:
    """Loaded once per process, keyed by what they were loaded from."""

    def __init__(self) -> None:
        self._kept: dict[tuple, object] = {}

    def _keep(self, key: tuple, make: Callable[[], object]):
        if key not in self._kept:
            self._kept[key] = make()
        return self._kept[key]

    def masks(self, kind: str, checkpoint: Path | None, models: Path | None) -> Masks:
        return self._keep(
            ("masks", kind, checkpoint, models), lambda: Masks(kind, checkpoint, models)
        )

    def estimator(self, checkpoint: Path | None, refiner: Path | None):
        from perception.estimator import PoseEstimator

        return self._keep(
            ("estimator", checkpoint, refiner),
            lambda: PoseEstimator.from_checkpoint(checkpoint, refiner=refiner),
        )

    def verifier(self, models: Path | None):
        """Verification over the object set's textured models, each prepared on first use."""
        from perception.verification.models import from_object_set
        from perception.verification.verifier import PoseVerifier

        return self._keep(("verifier", models), lambda: PoseVerifier(from_object_set(models)))

    def pose_source(
        self,
        kind: str,
        scene: Scene,
        checkpoint: Path | None,
        refiner: Path | None,
        iterations: int,
        models: Path | None,
        frame_priors: bool = True,
    ) -> PoseSource:
        """A `kind` pose source for `scene` (its objects from the object set `models`), with the
        networks and verifier kept here."""
        return PoseSource(
            kind,
            scene,
            checkpoint,
            refiner,
            iterations,
            estimator=self.estimator(checkpoint, refiner) if kind.startswith("wposenet") else None,
            verifier=self.verifier(models) if kind.endswith("verify") else None,
            frame_priors=frame_priors,
        )
