"""Procedural textures: colour, bands, print and asymmetric marks, packed into an atlas.

The marks matter more than the looks: every non-symmetric object gets a print
that differs from side to side, so that its full 6D pose is observable in RGB.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class Paint:
    """How to paint one part's cell of the atlas.

    layout: "wrap" (u around, v along: labels), "box" (six faces in a 3x2 grid),
    "plain" (one flat projection).
    """

    base: RGB
    layout: str = "plain"
    bands: tuple[tuple[float, float, RGB], ...] = ()  # (v0, v1, colour) stripes across v
    text: str = ""
    text_colour: RGB = (255, 255, 255)
    marks: bool = True  # asymmetric discs and triangles
    grain: bool = False  # wood grain
    noise: float = 6.0  # per-pixel colour noise, in 8-bit steps
    seed: int = 0


def _shade(colour: RGB, factor: float) -> RGB:
    return tuple(int(np.clip(c * factor, 0, 255)) for c in colour)  # type: ignore[return-value]


def _text(img: np.ndarray, text: str, colour: RGB, centre: tuple[float, float], width: float):
    if not text:
        return
    h, w = img.shape[:2]
    font = cv2.FONT_HERSHEY_DUPLEX
    (tw, th), _ = cv2.getTextSize(text, font, 1.0, 2)
    scale = max(0.2, width * w / max(tw, 1))
    thick = max(1, int(round(2 * scale)))
    (tw, th), _ = cv2.getTextSize(text, font, scale, thick)
    org = (int(centre[0] * w - tw / 2), int(centre[1] * h + th / 2))
    cv2.putText(img, text, org, font, scale, colour, thick, cv2.LINE_AA)


def _marks(img: np.ndarray, paint: Paint, rng: np.random.Generator, contrast: RGB):
    """A disc, a triangle and a few blocks at seeded, off-centre places."""
    h, w = img.shape[:2]
    s = min(h, w)
    cx, cy = int(w * rng.uniform(0.15, 0.35)), int(h * rng.uniform(0.2, 0.4))
    cv2.circle(img, (cx, cy), max(2, int(s * 0.1)), contrast, -1, cv2.LINE_AA)
    tx, ty = w * rng.uniform(0.6, 0.85), h * rng.uniform(0.55, 0.8)
    r = s * 0.12
    tri = np.array([[tx, ty - r], [tx + r, ty + r], [tx - 0.6 * r, ty + 0.7 * r]], np.int32)
    cv2.fillPoly(img, [tri], _shade(contrast, 0.6), cv2.LINE_AA)
    for _ in range(3):
        x0, y0 = rng.uniform(0.05, 0.8, 2) * (w, h)
        x1, y1 = x0 + rng.uniform(0.05, 0.2) * w, y0 + rng.uniform(0.02, 0.08) * h
        col = _shade(paint.base, rng.uniform(0.4, 1.6))
        cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), col, -1)


def _grain(img: np.ndarray, rng: np.random.Generator):
    h, w = img.shape[:2]
    y, x = np.mgrid[0:h, 0:w].astype(float)
    phase = rng.uniform(0, 2 * np.pi)
    rings = np.sin(x / w * 40 + 3 * np.sin(y / h * 5 + phase)) * 0.5 + 0.5
    img[:] = np.clip(img * (0.8 + 0.3 * rings[..., None]), 0, 255).astype(np.uint8)


def paint_cell(paint: Paint, size: int) -> np.ndarray:
    """An RGB (size, size, 3) uint8 image for one part, deterministic in `paint`."""
    rng = np.random.default_rng(paint.seed)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = paint.base
    contrast = paint.text_colour
    cells = [(0, 0, size, size)]
    if paint.layout == "box":
        cw, ch = size // 3, size // 2
        cells = [((k % 3) * cw, (k // 3) * ch, cw, ch) for k in range(6)]
    for k, (x, y, w, h) in enumerate(cells):
        view = img[y : y + h, x : x + w]
        if paint.layout == "box":
            view[:] = _shade(paint.base, 1.0 - 0.07 * k)
        for v0, v1, colour in paint.bands:
            view[int((1 - v1) * h) : int((1 - v0) * h)] = colour
        if paint.grain:
            _grain(view, rng)
        if paint.marks:
            _marks(view, paint, rng, contrast)
        label = paint.text if paint.layout != "box" else f"{paint.text} {k + 1}"
        if paint.layout == "wrap":
            _text(view, label, contrast, (0.3, 0.5), 0.35)
        else:
            _text(view, label, contrast, (0.5, 0.5), 0.8)
    if paint.noise > 0:
        noise = rng.normal(0.0, paint.noise, img.shape)
        img = np.clip(img + noise, 0, 255).astype(np.uint8)
    return img


@dataclass(frozen=True)
class Atlas:
    """Square texture image with one cell per part; `place` maps part UVs into it."""

    image: np.ndarray
    grid: int
    margin: float

    def place(self, index: int, uv: np.ndarray) -> np.ndarray:
        col, row = index % self.grid, index // self.grid
        inner = 1.0 - 2 * self.margin
        u = (col + self.margin + inner * uv[:, 0]) / self.grid
        # v = 1 is the top of the image: row 0 holds the top cells.
        v = 1.0 - (row + self.margin + inner * (1.0 - uv[:, 1])) / self.grid
        return np.stack([u, v], axis=1)


def build_atlas(paints: list[Paint], size: int = 1024, margin: float = 0.02) -> Atlas:
    grid = int(np.ceil(np.sqrt(len(paints))))
    cell = size // grid
    image = np.zeros((cell * grid, cell * grid, 3), np.uint8)
    for k, paint in enumerate(paints):
        col, row = k % grid, k // grid
        image[row * cell : (row + 1) * cell, col * cell : (col + 1) * cell] = paint_cell(
            paint, cell
        )
    return Atlas(image=image, grid=grid, margin=margin)
