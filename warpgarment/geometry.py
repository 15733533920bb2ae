"""Small geometry shared across rooms: 2D triangle and polygon areas, 3D triangles laid flat.

Dimensions: F triangles, N polygon corners, P points.
"""

from __future__ import annotations

import numpy as np


def signed_areas(tri2d: np.ndarray) -> np.ndarray:
    """Signed areas of 2D triangles (F, 3, 2), positive counter-clockwise, (F,)."""
    a, b, c = tri2d[:, 0], tri2d[:, 1], tri2d[:, 2]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))


def polygon_area(p: np.ndarray) -> float:
    """Signed area of the closed polygon ``p`` (N, 2) (shoelace), positive counter-clockwise."""
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def flat_triangles(p: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Each 3D triangle of ``p`` (F, 3, 3) laid flat by an isometry, (F, 3, 2): corner 0 at
    the origin, corner 1 on +x, corner 2 on the side of ``sign`` (F,) (+1: counter-clockwise)."""
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    l1 = np.maximum(np.linalg.norm(e1, axis=1), 1e-12)
    x2 = np.einsum("fi,fi->f", e2, e1) / l1
    y2 = np.linalg.norm(np.cross(e1, e2), axis=1) / l1
    out = np.zeros(p.shape[:2] + (2,))
    out[:, 1, 0] = l1
    out[:, 2, 0], out[:, 2, 1] = x2, sign * y2
    return out


def inside_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Whether each point (P, 2) lies inside the closed polygon ``poly`` (N, 2) (even-odd rule),
    (P,) bool."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0 + 1e-300) + x0)
    return crosses.sum(1) % 2 == 1


def distance_to_outline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Each point's (P, 2) distance to the closed polygon ``poly``'s (N, 2) outline, (P,)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    t = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0, 1)
    closest = a + t[..., None] * d
    return np.linalg.norm(points[:, None] - closest, axis=-1).min(1)


def polyline_length(curve: np.ndarray) -> float:
    """Length of the open polyline ``curve`` (N, 2 or 3)."""
    return float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())
