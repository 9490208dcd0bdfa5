"""Random appearances for training: an object's texture replaced by another drawn from a seed.

A network trained on one texture per object learns the texture, and on a scanned object's
photographic texture it no longer finds the object (docs/segmentation.md). Frames whose objects
wear random appearances teach it what does not change with the texture: shape, depth and the
object's outline. Three kinds, drawn with equal chance, each in the object's own UV layout:

- recolour: the object's own texture with its hue turned, saturation and brightness scaled
  (its print kept, its colours not);
- print: a random base colour with bands, blocks, discs and letters in random colours;
- camouflage: smooth noise at two scales mapped to two or three random colours.
"""

from __future__ import annotations

import cv2
import numpy as np

KINDS = ("recolour", "print", "camouflage")
_LETTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"


def _colour(rng: np.random.Generator) -> tuple[int, int, int]:
    return tuple(int(c) for c in rng.integers(0, 256, 3))  # type: ignore[return-value]


def _recolour(rng: np.random.Generator, original: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(np.ascontiguousarray(original), cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
    hsv[..., 0] = np.mod(hsv[..., 0] + rng.uniform(0, 256), 256)
    hsv[..., 1] *= rng.uniform(0.3, 1.6)
    hsv[..., 2] *= rng.uniform(0.6, 1.3)
    out = np.clip(hsv, 0, 255).astype(np.uint8)
    return cv2.cvtColor(out, cv2.COLOR_HSV2RGB_FULL)


def _print(rng: np.random.Generator, size: int) -> np.ndarray:
    img = np.empty((size, size, 3), np.uint8)
    img[:] = _colour(rng)
    for _ in range(rng.integers(0, 4)):  # bands across v, as a label's
        v0, v1 = np.sort(rng.uniform(0, size, 2)).astype(int)
        img[v0 : v1 + 1] = _colour(rng)
    for _ in range(rng.integers(2, 9)):
        x, y = (int(a) for a in rng.integers(0, size, 2))
        r = int(rng.uniform(0.03, 0.15) * size)
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), r, _colour(rng), -1, cv2.LINE_AA)
        else:
            cv2.rectangle(img, (x - r, y - r // 2), (x + r, y + r // 2), _colour(rng), -1)
    for _ in range(rng.integers(0, 5)):
        text = "".join(rng.choice(list(_LETTERS), rng.integers(2, 8)))
        org = (int(rng.integers(0, size // 2)), int(rng.integers(size // 8, size)))
        scale = rng.uniform(0.4, 2.0) * size / 256
        thick = max(1, int(round(2 * scale)))
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_DUPLEX, scale, _colour(rng), thick)
    noise = rng.normal(0.0, rng.uniform(0, 12), img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def _camouflage(rng: np.random.Generator, size: int) -> np.ndarray:
    field = np.zeros((size, size), np.float32)
    for cells in (int(rng.integers(2, 6)), int(rng.integers(8, 24))):
        coarse = rng.normal(0.0, 1.0, (cells, cells)).astype(np.float32)
        field += cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
    field = (field - field.min()) / max(float(np.ptp(field)), 1e-6)
    colours = np.array([_colour(rng) for _ in range(int(rng.integers(2, 4)))], np.float32)
    pos = field * (len(colours) - 1)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, len(colours) - 1)
    frac = (pos - lo)[..., None]
    return np.clip(colours[lo] * (1 - frac) + colours[hi] * frac, 0, 255).astype(np.uint8)


def random_texture(rng: np.random.Generator, original: np.ndarray, size: int = 256) -> np.ndarray:
    """A texture of `original`'s shape (H, W, 3) uint8, deterministic in `rng`'s state."""
    kind = KINDS[int(rng.integers(len(KINDS)))]
    h, w = original.shape[:2]
    if kind == "recolour":
        return _recolour(rng, original)
    img = _print(rng, size) if kind == "print" else _camouflage(rng, size)
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_LINEAR)
