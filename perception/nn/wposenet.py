"""W-PoseNet (Sec. III): pixel-wise fusion, PointNet++ aggregation, pixel pairs, pair encoding,
max pooling into one global feature, one pose per object instance, and the dense correspondence
mapping (DCM) head that regresses each pixel's 3D coordinate in the object's frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from perception.nn.encoder import EncoderConfig, PixelEncoder
from perception.nn.init import he_init_
from perception.nn.pair_encoding import PairEncoding, pair_partners
from perception.nn.pointnet2 import FeaturePropagation, SetAbstraction, gather
from perception.nn.pointwise import max_over_points, shared_mlp
from perception.nn.rotation import REPRESENTATIONS, ray_rotation, to_matrix


@dataclass(frozen=True)
class WPoseNetConfig:
    n_objects: int
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    pair_encoding: str = "lrbp"
    d_fusion: int = 128
    d_pair: int = 256
    rank: int = 64  # l, the low-rank dimension of LRBP
    sa_points: tuple[int, int] = (128, 32)
    k: int = 16
    dcm: bool = True
    rotation: str = "quaternion"  # or "6d" (perception.nn.rotation.REPRESENTATIONS)
    # Regress the rotation relative to the ray through the points' centre (as seen looking
    # straight at the object), so that one appearance has one target anywhere in the image.
    allocentric: bool = False


def _mlp(*dims: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:], strict=True):
        layers += [nn.Conv1d(a, b, 1), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class WPoseNet(nn.Module):
    architecture = "wposenet"

    def __init__(self, cfg: WPoseNetConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = PixelEncoder(cfg.encoder)
        d = cfg.d_fusion
        self.fuse = _mlp(self.encoder.out_channels, d)
        self.sa1 = SetAbstraction(cfg.sa_points[0], cfg.k, d, (d, d))
        self.sa2 = SetAbstraction(cfg.sa_points[1], cfg.k, d, (d, 2 * d))
        self.fp2 = FeaturePropagation(2 * d + d, (2 * d,))
        self.fp1 = FeaturePropagation(2 * d + d, (d,))
        self.pairs = PairEncoding(cfg.pair_encoding, d, cfg.d_pair, cfg.rank)
        n = cfg.n_objects
        self.head = nn.Sequential(
            nn.Linear(cfg.d_pair, 512),
            nn.ReLU(inplace=True),
            nn.Linear(512, 256),
            nn.ReLU(inplace=True),
        )
        if cfg.rotation not in REPRESENTATIONS:
            raise ValueError(
                f"unknown rotation representation {cfg.rotation!r}; "
                f"choose one of {', '.join(REPRESENTATIONS)}"
            )
        self.rotation = nn.Linear(256, REPRESENTATIONS[cfg.rotation] * n)
        self.trans = nn.Linear(256, 3 * n)
        self.dcm = nn.Sequential(_mlp(d, d, 64), nn.Conv1d(64, 3 * n, 1)) if cfg.dcm else None
        outputs = [self.rotation, self.trans] + ([self.dcm[-1]] if self.dcm is not None else [])
        he_init_(self, skip=[self.encoder.cnn, *outputs])
        self._register_load_state_dict_pre_hook(_rename_legacy)

    def forward(self, rgb, points, choose, obj, generator: torch.Generator | None = None):
        """One pose per instance.

        rgb (B, 3, H, W); points (B, N, 3) camera frame, metres; choose (B, N); obj (B,) class
        indices. Returns the rotation (B, 3, 3, camera frame), translation (B, 3), canonical
        coordinates (B, N, 3) or None, and the colour features (B, d_rgb, N) for the refiner.
        """
        centre = points.mean(dim=1, keepdim=True)
        local = points - centre  # centring makes the features translation invariant
        ray = ray_rotation(centre.squeeze(1).float()) if self.cfg.allocentric else None
        if ray is not None:
            # The points seen looking straight at the object, as the crop shows it: colour and
            # geometry then agree on one frame, the one the rotation is regressed in.
            local = local @ ray.to(local.dtype)
        feat, emb = self.encoder(rgb, local, choose)  # (B, N, C), channels-last
        x0 = shared_mlp(feat, self.fuse)
        unit = local / self.cfg.encoder.point_scale  # PointNet++ groups in unit-scale space
        xyz1, x1 = self.sa1(unit, x0)
        xyz2, x2 = self.sa2(xyz1, x1)
        x1 = self.fp2(xyz1, xyz2, x1, x2)
        x = self.fp1(unit, xyz1, x0, x1)  # (B, N, d) pixel-wise fused features
        b, n, _ = x.shape
        if generator is None and not self.training:
            generator = torch.Generator().manual_seed(0)  # same input, same pairs, same pose
        partner = pair_partners(n, b, generator, x.device)
        g = max_over_points(self.pairs(x, gather(x, partner)))  # (B, d_pair)
        h = self.head(g)
        sel = torch.arange(b, device=x.device)
        k = REPRESENTATIONS[self.cfg.rotation]
        R = to_matrix(self.rotation(h).view(b, -1, k)[sel, obj].float(), self.cfg.rotation)
        offset = self.trans(h).view(b, -1, 3)[sel, obj]
        if ray is not None:
            R = ray @ R
            offset = (ray @ offset.float().unsqueeze(-1)).squeeze(-1)
        trans = offset + centre.squeeze(1)
        canon = None
        if self.dcm is not None:
            canon = shared_mlp(x, self.dcm).view(b, n, -1, 3)[sel, :, obj]
        return R, trans, canon, emb


def _rename_legacy(state_dict: dict, prefix: str, *args) -> None:
    """Checkpoints from before the 6D option call the rotation head `quat`."""
    for key in [k for k in state_dict if k.startswith(prefix + "quat.")]:
        state_dict[prefix + "rotation." + key[len(prefix) + 5 :]] = state_dict.pop(key)
