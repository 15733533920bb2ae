"""The networks of D: two ConvNeXt image encoders (``convnext.py``, timm's architectures and
parameter names, trained from scratch) with multi-scale
features, pixel-aligned sampling of those features at the projected skinned prototype, and a
point MLP with Gaussian activations that predicts, per UV point, an occupancy logit and a
displacement from the skinned prototype.

Per UV point (u, v, side) with skinned prototype position x (camera frame):

    f = [P_n(GN(sample(E_n(normals), pi_front(x)))),
         P_f(GN(sample(E_b(front body), pi_front(x)))),
         P_b(GN(sample(E_b(back body), pi_back(x)))),
         L_uv(10 u, 10 v, side), L_x(x)]
    (logit, d) = MLP(f);   position = x + d / 10

``sample`` reads all four levels bilinearly; GN is a per-point group norm, P a linear projection.
The MLP re-concatenates its input at its middle layer.

Dimensions: B samples, Q points, C feature channels.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .data import CHANNELS, IMAGE_SIZE


@dataclass(frozen=True)
class DeformConfig:
    """Sizes of one category's D (docs/DEFORM.md has the measured trade-off)."""

    normal_encoder: str = "convnext_atto"
    body_encoder: str = "convnext_zepto_rms"
    image_size: int = IMAGE_SIZE
    feature: int = 128
    """Width of each projected image feature (normal, front body, back body)."""
    embed: int = 64
    """Width of the UV and prototype-position embeddings."""
    width: int = 256
    layers: int = 6
    activation_width: float = 0.3
    """Initial width of the Gaussian activations."""

    def to_dict(self) -> dict:
        return asdict(self)


class Gaussian(nn.Module):
    """exp(-x^2 / (2 a^2)) with a learnable width a (one per layer)."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        self.log_width = nn.Parameter(torch.tensor(float(width)).log())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.log_width.exp()
        return torch.exp(-0.5 * (x / a) ** 2)


def _encoder(name: str, channels: int) -> nn.Module:
    from .convnext import ConvNeXtFeatures

    return ConvNeXtFeatures(name, channels)


def sample_features(levels: list[torch.Tensor], pix: torch.Tensor) -> torch.Tensor:
    """Bilinear lookups of feature maps [(B, C_l, H_l, W_l)] at normalised pixel coordinates
    (B, Q, 2) (``grid_sample``'s, ``align_corners=False``; zero outside the image):
    (B, Q, sum C_l)."""
    grid = pix[:, :, None, :].to(levels[0].dtype)
    out = [F.grid_sample(f, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
           for f in levels]
    return torch.cat(out, 1)[..., 0].transpose(1, 2)


class PointNorm(nn.Module):
    """Group norm of each point's feature vector on its own (B, Q, C) -> (B, Q, C)."""

    def __init__(self, channels: int, groups: int = 8) -> None:
        super().__init__()
        self.norm = nn.GroupNorm(groups, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, q, c = x.shape
        return self.norm(x.reshape(b * q, c)).reshape(b, q, c)


class PointHead(nn.Module):
    """The MLP: (point features, uv + side, prototype position) -> (logit (B, Q), displacement
    (B, Q, 3) [m]). This is what the fitter fine-tunes."""

    def __init__(self, config: DeformConfig) -> None:
        super().__init__()
        self.uv_embed = nn.Linear(3, config.embed)
        self.x_embed = nn.Linear(3, config.embed)
        n_in = 3 * config.feature + 2 * config.embed
        self.skip = config.layers // 2
        layers, acts = [], []
        for k in range(config.layers):
            fan_in = n_in if k == 0 else config.width + (n_in if k == self.skip else 0)
            layers.append(nn.Linear(fan_in, config.width))
            acts.append(Gaussian(config.activation_width))
        self.layers = nn.ModuleList(layers)
        self.acts = nn.ModuleList(acts)
        self.out = nn.Linear(config.width, 4)
        with torch.no_grad():  # start from the prototype: small displacements
            self.out.weight.mul_(0.1)
            self.out.bias.zero_()

    def forward(self, features: torch.Tensor, uvs: torch.Tensor, x: torch.Tensor):
        """features (B, Q, 3F), uvs (B, Q, 3) = (u, v [m], side +-1), x (B, Q, 3) [m]."""
        scaled = torch.cat([10 * uvs[..., :2], uvs[..., 2:]], -1)
        inp = torch.cat([features, self.uv_embed(scaled), self.x_embed(x)], -1)
        h = inp
        for k, (lin, act) in enumerate(zip(self.layers, self.acts)):
            if k == self.skip:
                h = torch.cat([h, inp], -1)
            h = act(lin(h))
        out = self.out(h)
        return out[..., 3], out[..., :3] / 10


class DeformNet(nn.Module):
    """Encoders, feature projections and the point head of one category."""

    def __init__(self, config: DeformConfig) -> None:
        super().__init__()
        self.config = config
        self.normal_encoder = _encoder(config.normal_encoder, 4)
        self.body_encoder = _encoder(config.body_encoder, 4)
        cn = sum(self.normal_encoder.channels)
        cb = sum(self.body_encoder.channels)
        self.norms = nn.ModuleList([PointNorm(cn), PointNorm(cb), PointNorm(cb)])
        self.projections = nn.ModuleList([nn.Linear(c, config.feature) for c in (cn, cb, cb)])
        self.head = PointHead(config)

    def encode(self, images: torch.Tensor):
        """Feature pyramids of input images (B, CHANNELS, H, W): (normal, front body, back body),
        each a list of four (B, C_l, H_l, W_l)."""
        if images.ndim != 4 or images.shape[1] != CHANNELS:
            raise ValueError(f"images: expected (B, {CHANNELS}, H, W), got {tuple(images.shape)}")
        b = images.shape[0]
        normal = self.normal_encoder(images[:, :4])
        body = self.body_encoder(torch.cat([images[:, 4:8], images[:, 8:12]]))
        return normal, [f[:b] for f in body], [f[b:] for f in body]

    def point_features(self, pyramids, pix_front: torch.Tensor, pix_back: torch.Tensor):
        """Pixel-aligned features (B, Q, 3F) of points projected at pix_front / pix_back
        (B, Q, 2)."""
        out = []
        for k, (levels, pix) in enumerate(zip(pyramids, (pix_front, pix_front, pix_back))):
            out.append(self.projections[k](self.norms[k](sample_features(levels, pix))))
        return torch.cat(out, -1)

    def forward(self, images, uvs, skin, pix_front, pix_back):
        """Images (B, CHANNELS, H, W); per point uvs (B, Q, 3), skinned prototype (B, Q, 3),
        projections (B, Q, 2) each -> (logit (B, Q), position (B, Q, 3))."""
        feats = self.point_features(self.encode(images), pix_front, pix_back)
        logit, disp = self.head(feats, uvs, skin)
        return logit, skin + disp
