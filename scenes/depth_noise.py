"""Depth-sensor noise for realism: axial noise, edge and grazing-angle dropouts, quantisation.

Axial noise follows the structured-light model of Nguyen et al. (2012),
sigma(z) = a + b (z - z0)^2, which fits RealSense D400 sensors at short range.
Dropped pixels read 0, as a real sensor reports "no depth". Ground truth is
always rendered with noise off.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from scenes.camera import CameraIntrinsics


@dataclass(frozen=True)
class DepthNoiseModel:
    sigma_base: float = 0.0012  # metres at z0
    sigma_quad: float = 0.0019  # metres per metre^2 beyond z0
    z0: float = 0.4
    edge_jump: float = 0.02  # a neighbour this much nearer or farther makes an edge, metres
    edge_dropout: float = 0.5  # chance that an edge pixel reads no depth
    grazing_deg: float = 78.0  # surfaces seen more obliquely than this read no depth
    quantum: float = 0.001  # output resolution, metres (16-bit millimetres)
    min_range: float = 0.0  # nearer surfaces read no depth (a stereo sensor's minimum Z)

    def sigma(self, z: np.ndarray) -> np.ndarray:
        return self.sigma_base + self.sigma_quad * (z - self.z0) ** 2

    def apply(
        self, depth: np.ndarray, intrinsics: CameraIntrinsics, rng: np.random.Generator
    ) -> np.ndarray:
        """Noisy copy of a clean (H, W) float32 z-depth image in metres; 0 stays 0."""
        valid = depth > 0
        z = depth.astype(np.float64)
        noisy = z + rng.standard_normal(z.shape) * self.sigma(z)

        # Depth edges: max minus min over a 3x3 neighbourhood.
        kernel = np.ones((3, 3), np.uint8)
        span = cv2.dilate(depth, kernel) - cv2.erode(depth, kernel)
        edge = valid & (span > self.edge_jump)
        drop = edge & (rng.random(z.shape) < self.edge_dropout)

        # Grazing angles: the angle between the surface normal and the viewing ray.
        pts = intrinsics.backproject(depth)
        du = np.gradient(pts, axis=1)
        dv = np.gradient(pts, axis=0)
        normal = np.cross(du, dv)
        norm = np.linalg.norm(normal, axis=-1)
        ray = pts / np.maximum(np.linalg.norm(pts, axis=-1, keepdims=True), 1e-9)
        cos = np.abs(np.einsum("hwc,hwc->hw", normal, ray)) / np.maximum(norm, 1e-12)
        drop |= valid & ~edge & (cos < np.cos(np.radians(self.grazing_deg)))

        noisy = np.round(noisy / self.quantum) * self.quantum
        noisy[~valid | drop | (z < self.min_range)] = 0.0
        return np.maximum(noisy, 0.0).astype(np.float32)
