"""Rotation outputs of the pose networks as matrices: quaternions (w, x, y, z), the continuous 6D
representation (Zhou et al. 2019), and allocentric rotations (relative to the viewing ray)."""

from __future__ import annotations

import torch

REPRESENTATIONS = {"quaternion": 4, "6d": 6}  # name -> numbers the network regresses


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) quaternions, normalised here -> (..., 3, 3) rotation matrices."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def sixd_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3): Gram-Schmidt on two 3-vectors, which become the first two
    columns. Continuous everywhere, unlike any 4-number representation (Zhou et al. 2019)."""
    a, b = x[..., :3], x[..., 3:]
    c1 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    b = b - (c1 * b).sum(-1, keepdim=True) * c1
    c2 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    return torch.stack([c1, c2, torch.cross(c1, c2, dim=-1)], dim=-1)


def to_matrix(x: torch.Tensor, representation: str) -> torch.Tensor:
    if representation == "quaternion":
        return quaternion_to_matrix(x)
    if representation == "6d":
        return sixd_to_matrix(x)
    raise ValueError(
        f"unknown rotation representation {representation!r}; "
        f"choose one of {', '.join(REPRESENTATIONS)}"
    )


def ray_rotation(centre: torch.Tensor) -> torch.Tensor:
    """(..., 3) points in the camera frame -> (..., 3, 3) the smallest rotation that turns the
    optical axis (0, 0, 1) onto the ray through each point.

    An allocentric rotation R_allo is the object's rotation as seen looking straight at it;
    its egocentric rotation is ray_rotation(t) @ R_allo. An object that moves across the
    image without turning keeps its appearance and its allocentric rotation (GDR-Net)."""
    r = centre / centre.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    z = torch.zeros_like(r)
    z[..., 2] = 1.0
    axis = torch.cross(z, r, dim=-1)  # |axis| = sin(angle)
    cos = r[..., 2:3]
    # Rodrigues with K the cross-product matrix of the (unnormalised) axis:
    # R = I + K + K^2 / (1 + cos); stable for any ray in front of the camera.
    kx, ky, kz = axis.unbind(-1)
    o = torch.zeros_like(kx)
    K = torch.stack([o, -kz, ky, kz, o, -kx, -ky, kx, o], -1).reshape(*axis.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=centre.dtype, device=centre.device).expand_as(K)
    return eye + K + K @ K / (1.0 + cos).unsqueeze(-1).clamp_min(1e-6)
