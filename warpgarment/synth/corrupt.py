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

Three families of such errors (:data:`ERRORS`, :func:`estimated_normals`): ``estimator`` is the
above at strength 1; ``wide`` draws each effect's size independently over a wider range and adds
the errors of today's estimators and segmenters that ``estimator`` lacks (an over-smooth look,
a boundary that wanders in and out along its length, pixels missing from the mask's edge and
spurious ones beside it), for training; ``other`` is a separately written imitation (whole-image
blur, a tilt of about 0.1 rad that varies linearly and in one slow wave across the image,
unsmoothed pixel noise, the mask one pixel eroded or dilated), never trained on, for measuring
how a model does under errors it has not seen.
"""

from __future__ import annotations

import math

import numpy as np

ERRORS = ("estimator", "wide", "other")
"""The families of estimated-normal errors (:func:`estimated_normals`)."""


def _rotate(n, r):
    """Rotate unit vectors n (..., 3) by rotation vectors r (..., 3) (Rodrigues), torch."""
    import torch

    theta = torch.linalg.norm(r, dim=-1, keepdim=True).clamp_min(1e-12)
    k = r / theta
    cos, sin = torch.cos(theta), torch.sin(theta)
    return n * cos + torch.cross(k, n, dim=-1) * sin + k * (k * n).sum(-1, keepdim=True) * (1 - cos)


def _masked_blur(nt, mt, sigma: float):
    """((H, W, 3) the normals (1, 3, H, W) blurred inside the mask (1, 1, H, W) by a Gaussian of
    ``sigma`` px, normalised so the background does not bleed in; the blurred mask)."""
    import kornia

    size = 2 * int(math.ceil(3 * sigma)) + 1
    blur = kornia.filters.gaussian_blur2d(nt * mt, (size, size), (sigma, sigma))
    weight = kornia.filters.gaussian_blur2d(mt, (size, size), (sigma, sigma))
    smooth = blur / weight.clamp_min(1e-6)
    return smooth[0].permute(1, 2, 0), weight


def _tilt_field(rng, h: int, w: int, cells: int, degrees: float):
    """(H, W, 3) rotation vectors: a ``cells`` x ``cells`` grid of random rotations of up to
    ``degrees``, bicubically upsampled."""
    import torch

    grid = torch.from_numpy(rng.normal(size=(1, 3, cells, cells)).astype(np.float32))
    grid = grid / grid.norm(dim=1, keepdim=True).clamp_min(1e-6)
    grid = grid * torch.from_numpy(rng.uniform(0, 1, size=(1, 1, cells, cells))
                                   .astype(np.float32))
    field = torch.nn.functional.interpolate(grid, size=(h, w), mode="bicubic",
                                            align_corners=False)
    field = field * math.radians(degrees)
    return field[0].permute(1, 2, 0)


def _pixel_noise(rng, h: int, w: int, sigma: float):
    """(H, W, 3) unit-variance per-pixel noise, smoothed by a Gaussian of ``sigma`` px."""
    import kornia
    import torch

    noise = torch.from_numpy(rng.normal(size=(1, 3, h, w)).astype(np.float32))
    noise = kornia.filters.gaussian_blur2d(noise, (5, 5), (sigma, sigma))
    noise = noise / noise.std().clamp_min(1e-6)
    return noise[0].permute(1, 2, 0)


def _checked(normal_map, mask) -> tuple[np.ndarray, np.ndarray]:
    """(normals (H, W, 3) float32, mask (H, W) bool), or ValueError naming the bad one."""
    n = np.asarray(normal_map, dtype=np.float32)
    m = np.asarray(mask, dtype=bool)
    if n.ndim != 3 or n.shape[2] != 3:
        raise ValueError(f"normal_map: expected (H, W, 3), got {n.shape}")
    if m.shape != n.shape[:2]:
        raise ValueError(f"mask: expected {n.shape[:2]}, got {m.shape}")
    return n, m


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

    n, m = _checked(normal_map, mask)
    if not strength >= 0 or not math.isfinite(strength):
        raise ValueError(f"strength: expected a number >= 0, got {strength!r}")
    h, w = m.shape
    if strength == 0 or not m.any():
        return np.where(m[..., None], n, 0.0).astype(np.float32), m.copy()
    nt = torch.from_numpy(np.ascontiguousarray(n)).permute(2, 0, 1)[None]     # (1, 3, H, W)
    mt = torch.from_numpy(m.astype(np.float32))[None, None]                   # (1, 1, H, W)

    # blur inside the garment (normalised convolution)
    vec, weight = _masked_blur(nt, mt, 1.5 * strength * float(rng.uniform(0.7, 1.3)))
    # smooth low-frequency rotation field
    vec = _rotate(vec, _tilt_field(rng, h, w, 4, 12.0 * strength))
    # per-pixel angular noise, lightly smoothed
    vec = _rotate(vec, _pixel_noise(rng, h, w, 1.0) * math.radians(1.5 * strength))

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


def estimated_normals(normal_map: np.ndarray, mask: np.ndarray, rng: np.random.Generator, *,
                      errors: str = "estimator", boundary: bool = True
                      ) -> tuple[np.ndarray, np.ndarray]:
    """An estimated-looking version of a ground-truth normal map with one family's errors
    (:data:`ERRORS`; see the module's docstring); arguments and result as
    :func:`corrupt_normals`'s."""
    if errors not in ERRORS:
        raise ValueError(f"errors {errors!r}: expected one of {', '.join(ERRORS)}")
    if errors == "estimator":
        return corrupt_normals(normal_map, mask, rng, boundary=boundary)
    n, m = _checked(normal_map, mask)
    if not m.any():
        return np.zeros_like(n), m.copy()
    return (_wide if errors == "wide" else _other)(n, m, rng, boundary)


def _wide(n: np.ndarray, m: np.ndarray, rng: np.random.Generator, boundary: bool):
    """The ``wide`` family: each effect's size drawn on its own, over a wider range than
    ``estimator``'s, and the errors that family lacks."""
    import torch

    h, w = m.shape
    nt = torch.from_numpy(np.ascontiguousarray(n)).permute(2, 0, 1)[None]
    mt = torch.from_numpy(m.astype(np.float32))[None, None]
    # blur of 0.3 to 4 px (log-uniform); sometimes the over-smooth look of a learned estimator:
    # a much wider blur mixed in, which flattens folds but keeps the silhouette
    vec, _ = _masked_blur(nt, mt, float(np.exp(rng.uniform(np.log(0.3), np.log(4.0)))))
    if rng.random() < 0.35:
        wide, _ = _masked_blur(nt, mt, float(rng.uniform(6.0, 10.0)))
        vec = vec + float(rng.uniform(0.3, 0.8)) * (wide - vec)
        vec = vec / vec.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    # regions leaning the wrong way: a grid of 2 to 6 cells, up to 25 degrees
    cells = int(rng.choice([2, 3, 4, 6]))
    vec = _rotate(vec, _tilt_field(rng, h, w, cells, float(rng.uniform(0.0, 25.0))))
    # angular noise up to 3 degrees, smoothed over 0.5 to 1.5 px
    sigma = float(rng.uniform(0.5, 1.5))
    vec = _rotate(vec, _pixel_noise(rng, h, w, sigma) * math.radians(rng.uniform(0.0, 3.0)))
    vec = vec / vec.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    out = vec.numpy().astype(np.float32)
    new = _segmenter_mask(m, rng) if boundary else m.copy()
    return _filled(out, m, new), new


def _segmenter_mask(m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A segmenter's mask of the garment ``m``: grown or shrunk by up to 3 px, its boundary
    wandering in and out by up to 3 px along its length, and up to four small discs on the
    boundary cut out of it or added to it."""
    import cv2

    h, w = m.shape
    u8 = m.astype(np.uint8)
    inside = cv2.distanceTransform(u8, cv2.DIST_L2, 3)
    outside = cv2.distanceTransform(1 - u8, cv2.DIST_L2, 3)
    signed = np.where(m, inside - 0.5, 0.5 - outside)          # > 0 inside [px]
    cells = int(rng.integers(3, 9))
    wander = cv2.resize(rng.normal(size=(cells, cells)).astype(np.float32), (w, h),
                        interpolation=cv2.INTER_CUBIC)
    wander *= float(rng.uniform(0.0, 3.0)) / max(float(np.abs(wander).max()), 1e-6)
    new = signed + float(rng.uniform(-3.0, 3.0)) + wander > 0
    edge = np.argwhere(m & (inside <= 1.5))
    for _ in range(int(rng.integers(0, 5))):
        if not len(edge):
            break
        cy, cx = edge[int(rng.integers(len(edge)))]
        r = float(rng.uniform(2.0, 6.0))
        yy, xx = np.ogrid[:h, :w]
        disc = (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
        new = new & ~disc if rng.random() < 0.5 else new | disc
    return new


def _filled(out: np.ndarray, m: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``out`` on the mask ``new``: pixels outside the garment's own mask ``m`` take the normal
    of its nearest pixel; 0 off ``new``."""
    import cv2

    grown = new & ~m
    if grown.any():
        _, labels = cv2.distanceTransformWithLabels((~m).astype(np.uint8), cv2.DIST_L2, 5,
                                                    labelType=cv2.DIST_LABEL_PIXEL)
        source = np.argwhere(m)                 # the label of a zero pixel, in scan order
        lookup = np.zeros(labels.max() + 1, np.int64)
        lookup[labels[m]] = np.arange(len(source))
        ys, xs = np.nonzero(grown)
        nearest = source[lookup[labels[ys, xs]]]
        out[ys, xs] = out[nearest[:, 0], nearest[:, 1]]
    out[~new] = 0.0
    return out


def _other(n: np.ndarray, m: np.ndarray, rng: np.random.Generator, boundary: bool):
    """The ``other`` family, written apart from the two above (OpenCV and numpy): a 1 px blur
    of the whole image, a tilt of about 0.1 rad about an in-plane axis that varies linearly and
    in one slow wave across the image, unsmoothed noise of 0.05 on each component, the mask one
    pixel eroded or dilated."""
    import cv2

    h, w = m.shape
    out = cv2.GaussianBlur(np.where(m[..., None], n, 0.0).astype(np.float32), (0, 0), 1.0)
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    u, v = xx / w - 0.5, yy / h - 0.5
    a, b = rng.normal(size=2)
    phase = float(rng.uniform(0, 2 * np.pi))
    angle = 0.1 * (0.6 * (a * u + b * v) / max(np.hypot(a, b), 1e-6) * 2
                   + 0.4 * np.sin(2 * np.pi * (u * a - v * b) / max(np.hypot(a, b), 1e-6)
                                  + phase))
    axis = rng.normal(size=3)
    axis[2] = 0.0
    axis /= max(float(np.linalg.norm(axis)), 1e-6)
    r = angle[..., None] * axis                                   # rotation vectors (H, W, 3)
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    k = r / np.maximum(theta, 1e-12)
    out = (out * np.cos(theta) + np.cross(k, out) * np.sin(theta)
           + k * (k * out).sum(-1, keepdims=True) * (1 - np.cos(theta)))
    out = out + rng.normal(scale=0.05, size=out.shape)
    out = (out / np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-6)).astype(np.float32)
    new = m.copy()
    if boundary:
        cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        op = cv2.erode if rng.random() < 0.5 else cv2.dilate
        new = op(m.astype(np.uint8), cross) > 0
    return _filled(out, m, new), new
