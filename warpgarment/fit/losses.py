"""The fitter's image terms (paper Eq. 11-12) and the physics term.

- ``L_CD``: the 2D Chamfer distance between the projected centres of the visible faces and the
  mask's foreground pixels: mean squared pixel distance both ways, divided by 5 as the published
  code does. Centre -> mask reads a distance transform of the mask (kornia) bilinearly at the
  projected centre, so it is differentiable; mask -> centre takes each pixel's nearest centre.
- ``L_normal``: 1 - |cos| between each visible face's normal and the normal map at its centre's
  pixel (bilinear, kornia-style ``grid_sample``), and between each mask pixel's normal and its
  nearest visible face's normal (both ways).
- physics: :func:`sim.physics_energy` (strain, bending, gravity, collision with the body) of the
  deformed mesh against the garment's rest pattern.

Gradients reach only the projected centres and normals of visible faces; visibility comes from
the renderer, without gradient, each iteration.

Dimensions: V vertices, F faces, P visible faces, M mask pixels, H x W image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

CD_SCALE = 5.0
"""The published code divides the pixel Chamfer distance by 5."""


@dataclass
class ImageTarget:
    """One image's observations, ready for the losses."""

    normals: torch.Tensor        # (1, 3, H, W) camera-frame normals (0 off the mask)
    mask: torch.Tensor           # (H, W) bool
    distance: torch.Tensor       # (1, 1, H, W) distance [px] to the nearest mask pixel
    pixels: torch.Tensor         # (M, 2) mask pixel centres (column, row) [px]
    pixel_normals: torch.Tensor  # (M, 3)
    width: int
    height: int

    @classmethod
    def from_maps(cls, normal_map: np.ndarray, mask: np.ndarray) -> ImageTarget:
        import kornia

        m = np.asarray(mask, bool)
        if not m.any():
            raise ValueError("mask: it is empty (no garment pixel)")
        n = torch.from_numpy(np.where(m[..., None], normal_map, 0.0).astype(np.float32))
        n = n.permute(2, 0, 1)[None]
        mt = torch.from_numpy(m.astype(np.float32))[None, None]
        dist = kornia.contrib.distance_transform(mt, kernel_size=3)
        rows, cols = np.nonzero(m)
        pixels = torch.from_numpy(np.stack([cols + 0.5, rows + 0.5], 1).astype(np.float32))
        return cls(n, torch.from_numpy(m), dist, pixels,
                   n[0, :, rows, cols].T.contiguous(), m.shape[1], m.shape[0])

    def lookup(self, image: torch.Tensor, pix: torch.Tensor) -> torch.Tensor:
        """Bilinear lookup of an image (1, C, H, W) at pixel coordinates (P, 2), (P, C)."""
        g = torch.stack([2 * pix[:, 0] / self.width - 1, 2 * pix[:, 1] / self.height - 1], -1)
        out = F.grid_sample(image, g[None, :, None, :].to(image.dtype), mode="bilinear",
                            padding_mode="border", align_corners=False)
        return out[0, :, :, 0].T


def face_centres_normals(x: torch.Tensor, faces: torch.Tensor):
    """Face centres (F, 3) and unit normals (F, 3) of positions (V, 3)."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    n = torch.linalg.cross(b - a, c - a)
    return (a + b + c) / 3, n / n.norm(dim=1, keepdim=True).clamp_min(1e-12)


def image_losses(x_world: torch.Tensor, faces: torch.Tensor, visible: np.ndarray, camera,
                 target: ImageTarget) -> dict[str, torch.Tensor]:
    """``cd`` and ``normal`` of a deformed garment (V, 3) [m, world] with ``visible`` (F,) bool
    faces, seen by ``camera``."""
    vis = torch.from_numpy(np.flatnonzero(visible))
    if len(vis) == 0:
        zero = x_world.sum() * 0
        return {"cd": zero + float(target.pixels.shape[0]), "normal": zero + 1.0}
    centres, normals = face_centres_normals(x_world, faces[vis])
    pix = camera.project(centres)                                         # (P, 2)
    n_cam = normals @ torch.as_tensor(camera.rotation, dtype=normals.dtype)
    # centre -> mask: the distance transform at the centre
    d_out = target.lookup(target.distance, pix)[:, 0]
    # mask -> centre: each pixel's nearest centre
    dist2 = torch.cdist(target.pixels.to(pix.dtype), pix) ** 2            # (M, P)
    near2, near = dist2.min(1)
    cd = ((d_out ** 2).mean() + near2.mean()) / CD_SCALE
    img_n = target.lookup(target.normals, pix)
    img_n = img_n / img_n.norm(dim=1, keepdim=True).clamp_min(1e-6)
    on_mask = target.lookup(target.mask[None, None].float(), pix)[:, 0] > 0.5
    forward = (1 - (n_cam * img_n.to(n_cam.dtype)).sum(1).abs())[on_mask]
    if len(forward) == 0:
        forward = n_cam.sum() * 0 + torch.ones(1, dtype=n_cam.dtype)
    backward = 1 - (n_cam[near] * target.pixel_normals.to(n_cam.dtype)).sum(1).abs()
    return {"cd": cd, "normal": 0.5 * (forward.mean() + backward.mean())}
