"""The fitter's image terms (paper Eq. 11-12) and the physics term.

The published terms take one point per visible face (its centre) and the face's flat normal. On
this project's meshes (600-1,100 vertices, faces of 10-20 pixels at 256 px) that is too coarse:
the true garment is then not a minimum of the terms (its face centres leave mask pixels 1.3 px
from the nearest centre, and its flat normals differ from the rendered, interpolated ones by 19
degrees on average), so a fit lowers them by sliding faces toward an even spread in the image,
away from the truth. Each visible face is therefore sampled at ``SUBDIVISION**2`` points (the
centres of its regular subdivision), each with the interpolated vertex normal, as the renderer
shades; ``SUBDIVISION = 1`` is the published centre with the flat normal.

- ``L_CD``: the 2D Chamfer distance between the projected samples of the visible faces and the
  mask's foreground pixels: mean squared pixel distance both ways, divided by 5 as the published
  code does. Sample -> mask reads a distance transform of the mask (kornia) bilinearly at the
  projected sample, so it is differentiable; mask -> sample takes each pixel's nearest sample
  (found by a k-d tree, without gradient; the distance to it carries the gradient).
- ``L_normal``: 1 - |cos| between each sample's normal and the normal map at its pixel
  (bilinear, kornia-style ``grid_sample``), and between each mask pixel's normal and its nearest
  sample's normal (both ways).
- physics: :func:`sim.physics_energy` (strain, bending, gravity, collision with the body) of the
  deformed mesh against the garment's rest pattern.

Gradients reach only the vertices of visible faces; visibility comes from the renderer, without
gradient, each iteration.

Dimensions: V vertices, F faces, P visible faces, S samples, M mask pixels, H x W image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

CD_SCALE = 5.0
"""The published code divides the pixel Chamfer distance by 5."""

SUBDIVISION = 3
"""Samples per visible face: the centres of its SUBDIVISION x SUBDIVISION regular subdivision."""


def subdivision_weights(n: int) -> np.ndarray:
    """Barycentric weights (n * n, 3) of the centres of the n x n regular subdivision of a
    triangle (n = 1: the centre)."""
    if n < 1:
        raise ValueError(f"subdivision: expected at least 1, got {n}")
    out = []
    for i in range(n):
        for j in range(n - i):
            out.append(((i + 1 / 3) / n, (j + 1 / 3) / n))          # upward sub-triangle
            if i + j < n - 1:
                out.append(((i + 2 / 3) / n, (j + 2 / 3) / n))      # downward sub-triangle
    w = np.array(out)
    return np.concatenate([1 - w.sum(1, keepdims=True), w], 1)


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


def vertex_normals(x: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Area-weighted unit vertex normals (V, 3) of positions (V, 3), as the renderer shades."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    fn = torch.linalg.cross(b - a, c - a)
    vn = torch.zeros_like(x).index_add_(0, faces.reshape(-1), fn.repeat_interleave(3, 0))
    return vn / vn.norm(dim=1, keepdim=True).clamp_min(1e-12)


def image_losses(x_world: torch.Tensor, faces: torch.Tensor, visible: np.ndarray, camera,
                 target: ImageTarget, subdivision: int = SUBDIVISION) -> dict[str, torch.Tensor]:
    """``cd`` and ``normal`` of a deformed garment (V, 3) [m, world] with ``visible`` (F,) bool
    faces, seen by ``camera``; every visible face sampled at ``subdivision**2`` points."""
    from scipy.spatial import cKDTree

    vis = torch.from_numpy(np.flatnonzero(visible))
    if len(vis) == 0:
        zero = x_world.sum() * 0
        return {"cd": zero + float(target.pixels.shape[0]), "normal": zero + 1.0}
    if subdivision == 1:
        centres, normals = face_centres_normals(x_world, faces[vis])
    else:
        w = torch.as_tensor(subdivision_weights(subdivision), dtype=x_world.dtype)
        centres = torch.einsum("sk,pkd->psd", w, x_world[faces[vis]]).reshape(-1, 3)
        vn = vertex_normals(x_world, faces)
        normals = torch.einsum("sk,pkd->psd", w, vn[faces[vis]]).reshape(-1, 3)
        normals = normals / normals.norm(dim=1, keepdim=True).clamp_min(1e-12)
    pix = camera.project(centres)                                         # (S, 2)
    n_cam = normals @ torch.as_tensor(camera.rotation, dtype=normals.dtype)
    # sample -> mask: the distance transform at the sample
    d_out = target.lookup(target.distance, pix)[:, 0]
    # mask -> sample: each pixel's nearest sample
    tree = cKDTree(pix.detach().numpy())
    _, near = tree.query(target.pixels.numpy())
    near = torch.from_numpy(np.asarray(near, np.int64))
    near2 = ((target.pixels.to(pix.dtype) - pix[near]) ** 2).sum(1)
    cd = ((d_out ** 2).mean() + near2.mean()) / CD_SCALE
    img_n = target.lookup(target.normals, pix)
    img_n = img_n / img_n.norm(dim=1, keepdim=True).clamp_min(1e-6)
    on_mask = target.lookup(target.mask[None, None].float(), pix)[:, 0] > 0.5
    forward = (1 - (n_cam * img_n.to(n_cam.dtype)).sum(1).abs())[on_mask]
    if len(forward) == 0:
        forward = n_cam.sum() * 0 + torch.ones(1, dtype=n_cam.dtype)
    backward = 1 - (n_cam[near] * target.pixel_normals.to(n_cam.dtype)).sum(1).abs()
    return {"cd": cd, "normal": 0.5 * (forward.mean() + backward.mean())}
