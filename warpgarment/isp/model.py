"""The ISP networks: per side (front, back) a pattern MLP (signed distance to the panel outline and
seam-label logits over UV space) and an atlas MLP (UV -> 3D rest position on the canonical body),
both conditioned on a garment's latent code.

Inputs are (10 u, 10 v) [u, v in metres of pattern space] and the latent z, as published. The
sizes are smaller than the published ones (256 wide) and the activation is ReLU rather than
Softplus(beta=100) (which it approximates): on this CPU a Softplus costs four times a 128-wide
linear layer, fwd + bwd. See :class:`ISPConfig`.

Dimensions: B garments, Q points, Z latent size, L labels.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class ISPConfig:
    """Network sizes of one category's prior."""

    latent: int = 32
    width: int = 128
    shared: int = 3
    """Pattern MLP: shared layers before the input is concatenated back."""
    sdf_layers: int = 3
    label_layers: int = 2
    atlas_layers: int = 6
    """Atlas MLP layers (the input is concatenated back at the middle one)."""

    def to_dict(self) -> dict:
        return asdict(self)


def _mlp(inputs: int, width: int, layers: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for k in range(layers):
        mods += [nn.Linear(inputs if k == 0 else width, width), nn.ReLU()]
    return nn.Sequential(*mods)


class PatternMLP(nn.Module):
    """(uv, z) -> (signed distance [m], label logits)."""

    def __init__(self, config: ISPConfig, labels: int) -> None:
        super().__init__()
        n_in = 2 + config.latent
        self.shared = _mlp(n_in, config.width, config.shared)
        self.sdf = nn.Sequential(_mlp(config.width + n_in, config.width, config.sdf_layers),
                                 nn.Linear(config.width, 1))
        self.label = nn.Sequential(_mlp(config.width + n_in, config.width, config.label_layers),
                                   nn.Linear(config.width, labels))

    def forward(self, uv: torch.Tensor, z: torch.Tensor, labels: bool = True):
        """uv (B, Q, 2) [m], z (B, Z) -> sdf (B, Q) [m], logits (B, Q, L) (None without
        ``labels``: the label branch is skipped)."""
        x = torch.cat([10 * uv, z[:, None].expand(-1, uv.shape[1], -1)], -1)
        h = torch.cat([self.shared(x), x], -1)
        return self.sdf(h)[..., 0] / 10, (self.label(h) if labels else None)


class AtlasMLP(nn.Module):
    """(uv, z) -> rest position [m]: (u, v, 0) plus a learned offset."""

    def __init__(self, config: ISPConfig) -> None:
        super().__init__()
        n_in = 2 + config.latent
        first = config.atlas_layers // 2
        self.first = _mlp(n_in, config.width, first)
        self.second = nn.Sequential(_mlp(config.width + n_in, config.width,
                                         config.atlas_layers - first),
                                    nn.Linear(config.width, 3))

    def forward(self, uv: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """uv (B, Q, 2), z (B, Z) -> xyz (B, Q, 3) [m]."""
        x = torch.cat([10 * uv, z[:, None].expand(-1, uv.shape[1], -1)], -1)
        out = self.second(torch.cat([self.first(x), x], -1)) / 10
        return out + torch.nn.functional.pad(uv, (0, 1))


class ISPNet(nn.Module):
    """Both sides' pattern and atlas MLPs of one category."""

    def __init__(self, config: ISPConfig, labels: int) -> None:
        super().__init__()
        self.config = config
        self.pattern = nn.ModuleList([PatternMLP(config, labels) for _ in range(2)])
        self.atlas = nn.ModuleList([AtlasMLP(config) for _ in range(2)])
