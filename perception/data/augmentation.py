"""How the pose data set augments each sample (`Augmentation`), and the colour remix it may
apply; light (numpy alone), so that training configurations load without torch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Augmentation:
    colour: float = 0.25  # brightness / contrast / per-channel gain jitter
    translation: float = 0.02  # metres, uniform per axis, added to cloud and target alike
    depth_noise: float = 0.002  # metres, std. dev. along the viewing ray
    occluder: float = 0.3  # probability of an occluding rectangle over part of the crop
    # Probability that a sample's colours are remixed (channels permuted and mixed, hue turned,
    # or grey), so that an object's identity and turn cannot rest on its texture's colours alone.
    appearance: float = 0.0
    # Probability that a sample's crop is one flat colour: nothing but its cloud tells its
    # pose, so that the geometry branch learns to hold where a texture is unfamiliar.
    colourless: float = 0.0

    @classmethod
    def none(cls) -> Augmentation:
        return cls(colour=0.0, translation=0.0, depth_noise=0.0, occluder=0.0, appearance=0.0)


DEFAULT_AUGMENTATION = Augmentation()


def remix_colours(crop: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The (H, W, 3) crop in [0, 1] with its colours remixed: grey with chance 1/4, else its
    channels permuted and mixed by a random stochastic matrix (each output a blend led by one
    input channel), which keeps the crop's shading and edges and changes its hues."""
    if rng.random() < 0.25:
        grey = crop @ np.array([0.299, 0.587, 0.114], np.float32)
        return np.repeat(grey[..., None], 3, axis=2)
    mix = rng.dirichlet(np.full(3, 0.5), size=3).astype(np.float32)
    mix[np.arange(3), rng.permutation(3)] += 1.0
    mix /= mix.sum(axis=1, keepdims=True)
    return np.clip(crop @ mix.T, 0, 1)
