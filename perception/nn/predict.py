"""One pose per instance from any estimator, and its refinement: shared by training, evaluation
and the inference API so that all three run the networks the same way."""

from __future__ import annotations

import torch

from perception.nn.densefusion import DenseFusion
from perception.nn.refiner import Refiner
from perception.nn.rotation import quaternion_to_matrix


def estimate(net: torch.nn.Module, batch: dict) -> tuple[torch.Tensor, ...]:
    """R (B, 3, 3), t (B, 3), score (B,), colour features (B, d, N)."""
    out = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
    if isinstance(net, DenseFusion) or getattr(net, "architecture", "") == "densefusion":
        quat, trans, conf = DenseFusion.vote(*out[:3])
        return quaternion_to_matrix(quat.float()), trans.float(), conf.float(), out[3]
    R, trans = out[0], out[1]  # W-PoseNet gives its rotation as a matrix
    score = torch.ones(R.shape[0], device=R.device)
    return R.float(), trans.float(), score, out[3]


def refine(
    refiner: Refiner,
    batch: dict,
    emb: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    iterations: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    if iterations <= 0:
        return R, t
    poses = refiner(batch["points"], emb.float(), batch["obj"], R, t, iterations)
    return poses[-1]
