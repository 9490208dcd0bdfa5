"""Scene randomisation for data generation: each factor off by default, all drawn from one seed."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Randomization:
    lighting: bool = False  # key light direction and intensity, ambient level
    table: bool = False  # table colour and texture
    camera_jitter: float = 0.0  # std. dev. of the camera position offset, metres (look-at kept)
    object_count: tuple[int, int] | None = None  # draw n_objects uniformly in [lo, hi]
    clutter: float = 0.0  # 0 = objects spread over the workspace, 1 = packed into its centre
    # the chance that an object wears a random appearance instead of its own texture
    # (scenes.objects.random_texture): frames for networks that must carry to new textures
    textures: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.clutter <= 1.0:
            raise ValueError(f"clutter must lie in [0, 1], got {self.clutter}")
        if not 0.0 <= self.textures <= 1.0:
            raise ValueError(f"textures is a chance and must lie in [0, 1], got {self.textures}")
        if self.camera_jitter < 0:
            raise ValueError(
                f"camera_jitter is a distance and cannot be negative: {self.camera_jitter}"
            )
        if self.object_count is not None:
            lo, hi = self.object_count
            if not 1 <= lo <= hi:
                raise ValueError(
                    f"object_count must be (lo, hi) with 1 <= lo <= hi, got {self.object_count}"
                )

    @classmethod
    def full(cls) -> Randomization:
        """Everything on: the setting for training-data generation."""
        return cls(lighting=True, table=True, camera_jitter=0.02, object_count=(3, 8), clutter=0.5)
