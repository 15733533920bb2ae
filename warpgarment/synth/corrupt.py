"""Estimated-normal imitation: what a monocular normal estimator (ECON-style) gives instead of the
rendered ground truth.

Dimensions: H x W image.

Four effects, each scaled by ``strength`` (1 = typical of such an estimator at 256 px, 0 = none):

- blur: a Gaussian of sigma ``1.5 * strength`` px (drawn within +-30%) over the garment only
  (normalised convolution, so the background does not bleed in): fine wrinkles disappear;
- low-frequency bias: a smooth random rotation field (a 4 x 4 grid of rotations of up to
  ``12 * strength`` degrees, bicubically upsampled) applied to every normal: whole regions lean
  the wrong way, as estimators do on loose cloth;
- angular noise: per-pixel rotations of ``1.5 * strength`` degrees (standard deviation per
  axis), smoothed over about a pixel;
- the mask boundary eroded or dilated (equally likely) by ``round(2 * strength)`` px or one
  less; dilated pixels take the blurred normals of their inside neighbours.

Filters and morphology are kornia's, on torch tensors.
"""

from __future__ import annotations

import math

import numpy as np


def _rotate(n, r):
    """Rotate unit vectors n (..., 3) by rotation vectors r (..., 3) (Rodrigues), torch."""
    import torch

    theta = torch.linalg.norm(r, dim=-1, keepdim=True).clamp_min(1e-12)
    k = r / theta
    cos, sin = torch.cos(theta), torch.sin(theta)
    return n * cos + torch.cross(k, n, dim=-1) * sin + k * (k * n).sum(-1, keepdim=True) * (1 - cos)


def corrupt_normals(normal_map: np.ndarray, mask: np.ndarray, rng: np.random.Generator, *,
                    strength: float = 1.0, boundary: bool = True
                    ) -> tuple[np.ndarray, np.ndarray]:
    """An estimated-looking version of a ground-truth normal map.

    Args:
        normal_map: (H, W, 3) float camera-frame unit normals (0 off the garment).
        mask: (H, W) bool, the garment's pixels.
        rng: the draws (seeded by the caller).
        strength: scale of every effect, >= 0.
        boundary: erode or dilate the mask (the fourth effect); False keeps the given mask,
            as when the mask comes from the renderer or a separate segmentation and only the
            normals are estimated (the paper's synthetic evaluation).

    Returns:
        (normals (H, W, 3) float32, unit on the new mask and 0 off it; mask (H, W) bool).
    """
    import kornia
    import torch

    n = np.asarray(normal_map, dtype=np.float32)
    m = np.asarray(mask, dtype=bool)
    if n.ndim != 3 or n.shape[2] != 3:
        raise ValueError(f"normal_map: expected (H, W, 3), got {n.shape}")
    if m.shape != n.shape[:2]:
        raise ValueError(f"mask: expected {n.shape[:2]}, got {m.shape}")
    if not strength >= 0 or not math.isfinite(strength):
        raise ValueError(f"strength: expected a number >= 0, got {strength!r}")
    h, w = m.shape
    if strength == 0 or not m.any():
        return np.where(m[..., None], n, 0.0).astype(np.float32), m.copy()
    nt = torch.from_numpy(np.ascontiguousarray(n)).permute(2, 0, 1)[None]     # (1, 3, H, W)
    mt = torch.from_numpy(m.astype(np.float32))[None, None]                   # (1, 1, H, W)

    # blur inside the garment (normalised convolution)
    sigma = 1.5 * strength * float(rng.uniform(0.7, 1.3))
    size = 2 * int(math.ceil(3 * sigma)) + 1
    blur = kornia.filters.gaussian_blur2d(nt * mt, (size, size), (sigma, sigma))
    weight = kornia.filters.gaussian_blur2d(mt, (size, size), (sigma, sigma))
    smooth = blur / weight.clamp_min(1e-6)
    vec = smooth[0].permute(1, 2, 0)                                          # (H, W, 3)

    # smooth low-frequency rotation field
    grid = torch.from_numpy(rng.normal(size=(1, 3, 4, 4)).astype(np.float32))
    grid = grid / grid.norm(dim=1, keepdim=True).clamp_min(1e-6)
    grid = grid * torch.from_numpy(rng.uniform(0, 1, size=(1, 1, 4, 4)).astype(np.float32))
    field = torch.nn.functional.interpolate(grid, size=(h, w), mode="bicubic",
                                            align_corners=False)
    field = field * math.radians(12.0 * strength)
    vec = _rotate(vec, field[0].permute(1, 2, 0))

    # per-pixel angular noise, lightly smoothed
    noise = torch.from_numpy(rng.normal(size=(1, 3, h, w)).astype(np.float32))
    noise = kornia.filters.gaussian_blur2d(noise, (5, 5), (1.0, 1.0))
    noise = noise / noise.std().clamp_min(1e-6)
    vec = _rotate(vec, noise[0].permute(1, 2, 0) * math.radians(1.5 * strength))

    # the boundary, eroded or dilated by a pixel or two
    radius = max(0, int(round(2 * strength)) - int(rng.integers(0, 2)))
    new_mask = mt
    if radius > 0 and boundary:
        kernel = torch.ones(2 * radius + 1, 2 * radius + 1)
        if rng.random() < 0.5:
            new_mask = kornia.morphology.erosion(mt, kernel)
        else:
            new_mask = kornia.morphology.dilation(mt, kernel)
    out_mask = new_mask[0, 0].numpy() > 0.5
    vec = vec / vec.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    out = vec.numpy().astype(np.float32)
    # a dilated pixel beyond the blur's reach: the nearest normal is the mask's own edge average
    far = out_mask & (weight[0, 0].numpy() < 1e-4)
    if far.any():
        out[far] = n[m].mean(0) / max(np.linalg.norm(n[m].mean(0)), 1e-6)
    out[~out_mask] = 0.0
    return out, out_mask
