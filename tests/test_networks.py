import pytest
import torch

from perception.nn import registry
from perception.nn.pair_encoding import ENCODINGS, PairEncoding
from perception.nn.pointnet2 import SetAbstraction, farthest_point_sample, gather, knn
from perception.nn.refiner import Refiner, RefinerConfig
from perception.nn.rotation import quaternion_to_matrix
from perception.nn.wposenet import WPoseNet, WPoseNetConfig

torch.manual_seed(0)


def _inputs(b=2, n=200, crop=32):
    return (
        torch.randn(b, 3, crop, crop),
        torch.randn(b, n, 3) * 0.03 + torch.tensor([0, 0, 1.0]),
        torch.randint(0, crop * crop, (b, n)),
        torch.tensor([0, 2])[:b],
    )


def test_quaternions_give_rotations():
    R = quaternion_to_matrix(torch.randn(10, 4))
    eye = torch.eye(3).expand(10, -1, -1)
    assert torch.allclose(R @ R.transpose(1, 2), eye, atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(10), atol=1e-5)


def test_6d_gives_rotations_and_keeps_a_rotation_unchanged():
    from perception.nn.rotation import sixd_to_matrix

    R = sixd_to_matrix(torch.randn(10, 6))
    eye = torch.eye(3).expand(10, -1, -1)
    assert torch.allclose(R @ R.transpose(1, 2), eye, atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(10), atol=1e-5)
    Q = quaternion_to_matrix(torch.randn(10, 4))
    # The first two columns of a rotation are its 6D representation.
    six = torch.cat([Q[..., 0], Q[..., 1]], dim=-1)
    assert torch.allclose(sixd_to_matrix(six), Q, atol=1e-5)


def test_ray_rotation_turns_the_optical_axis_onto_the_ray():
    from perception.nn.rotation import ray_rotation

    centres = torch.tensor([[0.0, 0.0, 1.0], [0.3, -0.2, 0.8], [-0.5, 0.4, 0.6]])
    R = ray_rotation(centres)
    rays = centres / centres.norm(dim=-1, keepdim=True)
    assert torch.allclose(R[:, :, 2], rays, atol=1e-6)
    assert torch.allclose(R[0], torch.eye(3), atol=1e-6)
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3).expand(3, -1, -1), atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(3), atol=1e-5)


@pytest.mark.parametrize("rotation,allocentric", [("6d", False), ("quaternion", True)])
def test_wposenet_rotation_options_give_rotations(rotation, allocentric):
    from perception.nn.encoder import EncoderConfig

    enc = EncoderConfig(width=0.125, crop=32, n_points=200)
    cfg = WPoseNetConfig(n_objects=3, encoder=enc, rotation=rotation, allocentric=allocentric)
    R = WPoseNet(cfg).eval()(*_inputs())[0]
    assert R.shape == (2, 3, 3)
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3).expand(2, -1, -1), atol=1e-4)


def test_an_allocentric_wposenet_turns_its_pose_with_an_object_moved_along_the_image():
    """An object carried about the camera centre, from one ray to another, looks the same
    in its crop; the allocentric network's pose turns with it: R' = Q R, t' = Q t."""
    from perception.nn.encoder import EncoderConfig
    from perception.nn.rotation import ray_rotation

    torch.manual_seed(0)
    enc = EncoderConfig(width=0.125, crop=32, n_points=200)
    net = WPoseNet(WPoseNetConfig(n_objects=3, encoder=enc, allocentric=True)).eval()
    rgb, points, choose, obj = _inputs()
    to = torch.tensor([[0.25, -0.15, 0.8], [-0.3, 0.2, 0.9]])  # two rays off the optical axis
    Q = ray_rotation(to) @ ray_rotation(points.mean(dim=1)).transpose(1, 2)
    moved = points @ Q.transpose(1, 2)
    with torch.no_grad():
        R, t = net(rgb, points, choose, obj)[:2]
        R2, t2 = net(rgb, moved, choose, obj)[:2]
    assert torch.allclose(R2, Q @ R, atol=1e-4)
    assert torch.allclose(t2, (Q @ t.unsqueeze(-1)).squeeze(-1), atol=1e-4)
    assert not torch.allclose(R2, R, atol=1e-2)  # the rays are far apart: the pose did turn


def test_wposenet_refuses_an_unknown_rotation_representation():
    from perception.nn.encoder import EncoderConfig

    enc = EncoderConfig(width=0.125, crop=32, n_points=200)
    with pytest.raises(ValueError, match="rotation representation 'euler'"):
        WPoseNet(WPoseNetConfig(n_objects=3, encoder=enc, rotation="euler"))


def test_farthest_point_sampling_spreads_out():
    xyz = torch.rand(1, 400, 3)
    idx = farthest_point_sample(xyz, 32)
    assert len(set(idx[0].tolist())) == 32
    chosen = xyz[0, idx[0]]
    random = xyz[0, torch.randperm(400)[:32]]

    def spacing(p):
        return torch.cdist(p, p).add(torch.eye(32) * 9).min(1).values.mean()

    assert spacing(chosen) > spacing(random)


def test_knn_matches_brute_force():
    q, r = torch.rand(2, 20, 3), torch.rand(2, 100, 3)
    idx = knn(q, r, 5)
    brute = torch.cdist(q, r).argsort(-1)[..., :5]
    assert torch.equal(idx.sort(-1).values, brute.sort(-1).values)


def test_set_abstraction_first_layer_trick_is_exact():
    sa = SetAbstraction(npoint=16, k=8, cin=5, mlp=(12, 12))
    xyz, feat = torch.rand(2, 64, 3), torch.randn(2, 64, 5)
    centres, out = sa(xyz, feat)
    # Naive PointNet++: group [feature, xyz - centre], then the shared layers.
    cidx = farthest_point_sample(xyz, 16)
    c = gather(xyz, cidx)
    nb = knn(c, xyz, 8)
    g_xyz = gather(xyz, nb) - c.unsqueeze(2)
    g_f = gather(feat, nb)
    w_f, w_x = sa.first_f.weight.squeeze(-1), sa.first_x.weight.squeeze(-1)
    h = torch.relu(g_f @ w_f.T + sa.first_f.bias + g_xyz @ w_x.T).permute(0, 3, 1, 2)
    assert torch.allclose(centres, c)
    assert torch.allclose(out, sa.rest(h).max(-1).values.transpose(1, 2), atol=1e-5)


def test_feature_propagation_interpolates_by_inverse_distance():
    from perception.nn.pointnet2 import FeaturePropagation

    torch.manual_seed(3)
    fp = FeaturePropagation(6 + 4, (8,))
    fine, coarse = torch.rand(2, 40, 3), torch.rand(2, 10, 3)
    f_fine, f_coarse = torch.randn(2, 40, 4), torch.randn(2, 10, 6)
    # Naive: each fine point's 3 nearest coarse points, weighted by 1 / squared distance.
    d2 = torch.cdist(fine, coarse) ** 2
    near = d2.argsort(-1)[..., :3]
    w = 1.0 / torch.gather(d2, 2, near)
    w = w / w.sum(-1, keepdim=True)
    interp = (gather(f_coarse, near) * w.unsqueeze(-1)).sum(2)
    joined = torch.cat([interp, f_fine], dim=2).transpose(1, 2)
    out = fp(fine, coarse, f_fine, f_coarse)
    assert torch.allclose(out, fp.mlp(joined).transpose(1, 2), atol=1e-5)


def test_farthest_point_sample_matches_the_definition():
    xyz = torch.rand(3, 50, 3)
    chosen = farthest_point_sample(xyz, 10)
    for b in range(3):
        picked = [0]
        for _ in range(9):  # the point farthest from every point picked so far
            d = torch.cdist(xyz[b], xyz[b, picked]).min(dim=1).values
            picked.append(int(d.argmax()))
        assert chosen[b].tolist() == picked


def test_shared_layers_channels_last_match_the_convolutions():
    from torch import nn

    from perception.nn.pointwise import shared_mlp

    layers = nn.Sequential(nn.Conv1d(5, 7, 1), nn.ReLU(), nn.Sequential(nn.Conv1d(7, 3, 1)))
    x = torch.randn(2, 5, 30)
    out = shared_mlp(x.transpose(1, 2), layers)
    assert torch.allclose(out, layers(x).transpose(1, 2), atol=1e-6)
    with pytest.raises(TypeError, match="1x1 convolutions and ReLUs"):
        shared_mlp(x.transpose(1, 2), nn.Sequential(nn.Linear(5, 2)))


@pytest.mark.parametrize("shape", [(3, 7, 5, 4), (3, 9, 6), (9, 6)])
@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16])
def test_max_over_points_matches_max_in_value_and_gradient(shape, dtype):
    from perception.nn.pointwise import max_over_points

    g = torch.Generator().manual_seed(0)
    x = torch.randn(shape, generator=g).relu().to(dtype)  # zeros: ties at the maximum
    a, b = x.clone().requires_grad_(), x.clone().requires_grad_()
    ours, theirs = max_over_points(a), b.max(dim=-2).values
    assert ours.shape == theirs.shape and torch.equal(ours, theirs)
    grad = torch.randn(theirs.shape, generator=g).to(dtype)
    ours.backward(grad)
    theirs.backward(grad)
    assert torch.equal(a.grad, b.grad)  # ties too: the first of them takes the gradient


def test_colour_features_at_chosen_pixels_match_the_full_map():
    """The last stage computed at the chosen pixels alone equals the full-resolution map
    picked at them, borders included, and so do its gradients."""
    from perception.nn.resnet_psp import PSPNet

    torch.manual_seed(4)
    net = PSPNet(0.125, 8).train()
    rgb = torch.randn(2, 3, 32, 24)
    corners = torch.tensor([0, 23, 31 * 24, 32 * 24 - 1])
    choose = torch.cat([corners, torch.randint(0, 32 * 24, (60,))]).expand(2, -1)
    full = net(rgb).flatten(2)
    picked = torch.gather(full, 2, choose.unsqueeze(1).expand(-1, 8, -1)).transpose(1, 2)
    at = net(rgb, choose)
    assert at.shape == (2, 64, 8)
    assert torch.allclose(at, picked, atol=1e-5)
    g = torch.randn_like(at)
    ga = torch.autograd.grad(at, net.up3.conv.weight, g)[0]
    gp = torch.autograd.grad(picked, net.up3.conv.weight, g)[0]
    assert torch.allclose(ga, gp, atol=1e-4)


@pytest.mark.parametrize("kind", ENCODINGS)
def test_pair_encodings(kind):
    enc = PairEncoding(kind, 16, 24, rank=8)
    a, b = torch.randn(2, 30, 16), torch.randn(2, 30, 16)
    assert enc(a, b).shape == (2, 30, 24)


def test_unknown_pair_encoding():
    with pytest.raises(ValueError, match="lrbp"):
        PairEncoding("outer", 4, 4)


@pytest.mark.parametrize("arch", registry.ESTIMATORS)
def test_estimators_run_and_are_deterministic_in_eval(arch):
    from perception.nn.encoder import EncoderConfig

    enc = EncoderConfig(width=0.125, crop=32, n_points=200)
    cfg = {"n_objects": 3, "encoder": enc.__dict__}
    net = registry.build(arch, cfg).eval()
    rgb, pts, choose, obj = _inputs()
    with torch.no_grad():
        a, b = net(rgb, pts, choose, obj), net(rgb, pts, choose, obj)
    for x, y in zip(a, b, strict=True):
        if x is not None:
            assert torch.equal(x, y)


def test_wposenet_outputs_and_dcm_switch():
    from perception.nn.encoder import EncoderConfig

    enc = EncoderConfig(width=0.125, crop=32, n_points=200)
    with_dcm = WPoseNet(WPoseNetConfig(n_objects=3, encoder=enc))
    without = WPoseNet(WPoseNetConfig(n_objects=3, encoder=enc, dcm=False))
    rgb, pts, choose, obj = _inputs()
    R, t, canon, emb = with_dcm(rgb, pts, choose, obj)
    assert R.shape == (2, 3, 3) and t.shape == (2, 3) and canon.shape == (2, 200, 3)
    assert emb.shape == (2, 32, 200)
    assert without(rgb, pts, choose, obj)[2] is None


def test_an_untrained_refiner_leaves_the_pose_alone():
    ref = Refiner(RefinerConfig(n_objects=3)).eval()
    pts = torch.randn(2, 100, 3)
    R = quaternion_to_matrix(torch.randn(2, 4))
    t = torch.randn(2, 3)
    with torch.no_grad():
        ((R2, t2),) = ref(pts, torch.randn(2, 32, 100), torch.tensor([0, 1]), R, t, iterations=1)
    assert torch.allclose(R2, R, atol=1e-6) and torch.allclose(t2, t, atol=1e-6)


def test_crops_must_be_multiples_of_eight():
    from perception.nn.resnet_psp import PSPNet

    with pytest.raises(ValueError, match="multiple of 8"):
        PSPNet(0.125)(torch.randn(1, 3, 30, 30))


def test_colour_coordinates_give_each_pixel_a_point_and_seed_wposenets_colour_encoder():
    from perception.nn.colour_coordinates import (
        ColourCoordinates,
        ColourCoordinatesConfig,
        colour_encoder_state,
    )
    from perception.nn.encoder import EncoderConfig

    enc = EncoderConfig(width=0.125, crop=32, n_points=200)
    colour = ColourCoordinates(ColourCoordinatesConfig(n_objects=3, encoder=enc))
    rgb, pts, choose, obj = _inputs()
    assert colour(rgb, pts, choose, obj).shape == (2, 200, 3)
    wpose = WPoseNet(WPoseNetConfig(n_objects=3, encoder=enc))
    state = colour_encoder_state({"model": colour.state_dict()})
    result = wpose.load_state_dict(state, strict=False)
    assert not result.unexpected_keys
    assert set(state) == {k for k in wpose.state_dict() if k.startswith("encoder.cnn.")}
    for k, v in state.items():
        assert torch.equal(wpose.state_dict()[k], v)
