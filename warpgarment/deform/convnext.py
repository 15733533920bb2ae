"""Small ConvNeXt image encoders with four feature levels (strides 4, 8, 16, 32).

Written here rather than taken from timm: timm imports torchvision, and the package index holds
torchvision only as builds for CUDA torch; with the CPU torch 2.13.0 this project installs, its
extension fails to load (``operator torchvision::nms does not exist``) and ``import timm`` fails,
while a torchvision that pip may pick instead (0.29+) pulls a multi-GB CUDA torch. The
architectures are timm's ``convnext_atto`` / ``femto`` / ``pico`` / ``zepto_rms`` as published
(Liu et al. 2022; the small variants by R. Wightman), and the parameter names are those of timm's
``features_only`` models, so weights carry over in both directions.

A stage: (for stages 1-3) a norm and a 2 x 2 stride-2 convolution, then blocks of

    x + gamma * fc2(GELU(fc1(norm(dwconv7x7(x)))))

with 1 x 1 convolutions for fc1 / fc2 (4x wide) and a per-channel layer scale gamma (initial
1e-6). The stem is a 4 x 4 stride-4 convolution and a norm. Norms are a layer norm over the
channels per pixel, or (``*_rms``) a scaling by the channels' standard deviation without centring
or bias.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

ARCHITECTURES: dict[str, tuple[tuple[int, ...], tuple[int, ...], str]] = {
    "convnext_zepto_rms": ((2, 2, 4, 2), (32, 64, 128, 256), "rms"),
    "convnext_atto": ((2, 2, 6, 2), (40, 80, 160, 320), "layer"),
    "convnext_femto": ((2, 2, 6, 2), (48, 96, 192, 384), "layer"),
    "convnext_pico": ((2, 2, 6, 2), (64, 128, 256, 512), "layer"),
}
"""name -> (blocks per stage, channels per stage, norm)."""


class LayerNorm2d(nn.Module):
    """Layer norm over the channels of each pixel of (B, C, H, W)."""

    def __init__(self, channels: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(channels))
        self.bias = nn.Parameter(torch.zeros(channels))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.layer_norm(x.permute(0, 2, 3, 1), self.weight.shape, self.weight, self.bias,
                         self.eps)
        return x.permute(0, 3, 1, 2)


class SimpleNorm2d(nn.Module):
    """x / sqrt(var over channels of x + eps) * weight, per pixel of (B, C, H, W): scaled by the
    channels' (unbiased) standard deviation but not centred, as timm's ``*_rms`` ConvNeXts."""

    def __init__(self, channels: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(channels))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x * torch.rsqrt(torch.var(x, dim=1, keepdim=True) + self.eps)
        return x * self.weight[None, :, None, None]


def _norm(kind: str, channels: int) -> nn.Module:
    return SimpleNorm2d(channels) if kind == "rms" else LayerNorm2d(channels)


class _Mlp(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.fc1 = nn.Conv2d(channels, 4 * channels, 1)
        self.fc2 = nn.Conv2d(4 * channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.gelu(self.fc1(x)))


class Block(nn.Module):
    def __init__(self, channels: int, norm: str, layer_scale: float = 1e-6) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.full((channels,), layer_scale))
        self.conv_dw = nn.Conv2d(channels, channels, 7, padding=3, groups=channels)
        self.norm = _norm(norm, channels)
        self.mlp = _Mlp(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.mlp(self.norm(self.conv_dw(x)))
        return x + y * self.gamma[None, :, None, None]


class Stage(nn.Module):
    def __init__(self, cin: int, cout: int, blocks: int, norm: str, first: bool) -> None:
        super().__init__()
        self.downsample = nn.Identity() if first else nn.Sequential(
            _norm(norm, cin), nn.Conv2d(cin, cout, 2, stride=2))
        self.blocks = nn.Sequential(*[Block(cout, norm) for _ in range(blocks)])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.blocks(self.downsample(x))


class ConvNeXtFeatures(nn.Module):
    """A ConvNeXt trunk returning the output of each of its four stages."""

    def __init__(self, name: str, in_channels: int) -> None:
        super().__init__()
        if name not in ARCHITECTURES:
            raise ValueError(f"encoder {name!r}: expected one of {sorted(ARCHITECTURES)}")
        depths, dims, norm = ARCHITECTURES[name]
        self.name = name
        self.channels = list(dims)
        """Channels of the four feature levels."""
        self.stem_0 = nn.Conv2d(in_channels, dims[0], 4, stride=4)
        self.stem_1 = _norm(norm, dims[0])
        for i, depth in enumerate(depths):
            self.add_module(f"stages_{i}", Stage(dims[max(i - 1, 0)], dims[i], depth, norm,
                                                 i == 0))
        self.apply(_init)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.stem_1(self.stem_0(x))
        out = []
        for i in range(4):
            x = getattr(self, f"stages_{i}")(x)
            out.append(x)
        return out


def _init(m: nn.Module) -> None:
    if isinstance(m, nn.Conv2d):
        nn.init.trunc_normal_(m.weight, std=0.02)
        nn.init.zeros_(m.bias)
