import numpy as np
import torch
from scipy.spatial.transform import Rotation

from perception.geometry import metrics
from perception.training import losses

torch.manual_seed(0)
B, M = 4, 300
MP = torch.rand(B, M, 3) * 0.1 - 0.05
R = torch.from_numpy(Rotation.random(B, random_state=0).as_matrix()).float()
T = torch.rand(B, 3) + torch.tensor([0, 0, 0.8])
TARGET = MP @ R.transpose(1, 2) + T.unsqueeze(1)


def test_point_matching_is_zero_at_the_true_pose_and_positive_elsewhere():
    for sym in (torch.zeros(B, dtype=torch.bool), torch.ones(B, dtype=torch.bool)):
        assert losses.point_matching(R, T, MP, TARGET, sym).abs().max() < 1e-6
        moved = losses.point_matching(R, T + 0.01, MP, TARGET, sym)
        assert (moved > 0.005).all()


def test_torch_loss_matches_the_numpy_metric():
    dR = torch.from_numpy(Rotation.from_rotvec([0.1, -0.2, 0.05]).as_matrix()).float()
    R2, T2 = R @ dR, T + torch.tensor([0.01, 0.0, -0.02])
    add = losses.point_matching(R2, T2, MP, TARGET, torch.zeros(B, dtype=torch.bool))
    adds = losses.point_matching(R2, T2, MP, TARGET, torch.ones(B, dtype=torch.bool))
    for b in range(B):
        args = (R2[b].numpy(), T2[b].numpy(), R[b].numpy(), T[b].numpy(), MP[b].numpy())
        assert abs(add[b].item() - metrics.add(*args)) < 1e-5
        assert abs(adds[b].item() - metrics.adds(*args)) < 1e-5
        assert adds[b] <= add[b] + 1e-7


def test_dcm_loss():
    pts = torch.rand(B, 50, 3)
    assert losses.dcm(pts, pts).abs().max() == 0
    assert torch.allclose(
        losses.dcm(pts + torch.tensor([0.0, 0.03, 0.04]), pts), torch.full((B,), 0.05), atol=1e-6
    )


def test_densefusion_loss_prefers_confident_correct_pixels():
    n = 8
    Rn = R.unsqueeze(1).expand(-1, n, -1, -1).clone()
    Tn = T.unsqueeze(1).expand(-1, n, -1).clone()
    Tn[:, n // 2 :] += 0.05  # half of the pixels are 5 cm off
    sym = torch.zeros(B, dtype=torch.bool)
    good = torch.full((B, n), 0.1)
    good[:, : n // 2] = 0.9
    bad = 1.0 - good
    lg, dists = losses.densefusion_confidence(Rn, Tn, good, MP, TARGET, sym)
    lb, _ = losses.densefusion_confidence(Rn, Tn, bad, MP, TARGET, sym)
    assert (lg < lb).all()
    assert np.allclose(dists[:, : n // 2].numpy(), 0, atol=1e-6)


def test_nearest_distance_matches_the_exact_minimum_and_its_gradient():
    from perception.training.losses import _nearest_distance

    g = torch.Generator().manual_seed(0)
    a = (torch.rand(3, 200, 3, generator=g) * 0.2 + 1.0).requires_grad_()
    b = (torch.rand(3, 300, 3, generator=g) * 0.2 + 1.0).requires_grad_()
    fast = _nearest_distance(a, b)
    exact = torch.cdist(a, b, compute_mode="donot_use_mm_for_euclid_dist").min(dim=-1).values
    assert torch.allclose(fast, exact, atol=1e-6)
    ga = torch.autograd.grad(fast.sum(), (a, b))
    ge = torch.autograd.grad(exact.sum(), (a, b))
    for x, y in zip(ga, ge, strict=True):
        assert torch.allclose(x, y, atol=1e-5)
