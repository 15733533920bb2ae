"""Panel meshing: boundary samples at a target spacing, a triangular lattice inside, Delaunay
triangles kept where they lie in the panel, then Laplacian smoothing of the interior.

Dimensions: P points, F faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

from .pattern import Panel


@dataclass(frozen=True)
class PanelMesh:
    """A meshed panel."""

    points: np.ndarray
    """Pattern coordinates [m], (P, 2)."""
    faces: np.ndarray
    """Triangles, counter-clockwise in the front view for a front panel, clockwise for a back
    panel (so that both face away from the body), (F, 3)."""
    segments: tuple[np.ndarray, ...]
    """Vertex indices along each outline segment, in outline order, endpoints included."""


def _inside(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0 + 1e-300) + x0)
    return crosses.sum(1) % 2 == 1


def _distance_to_outline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    t = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0, 1)
    closest = a + t[..., None] * d
    return np.linalg.norm(points[:, None] - closest, axis=-1).min(1)


def mesh_panel(panel: Panel, spacing: float, *, smoothing: int = 6) -> PanelMesh:
    """Mesh a panel with edges of about ``spacing`` [m]."""
    if not spacing > 0:
        raise ValueError(f"spacing: expected a positive length, got {spacing!r}")
    poly = panel.outline
    pts, segments = [], []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing - 1e-9)))
        start = len(pts)
        pts += [a + (b - a) * k / n for k in range(n)]
        segments.append(np.arange(start, start + n + 1))
    boundary_count = len(pts)
    for s in segments:
        s[s == boundary_count] = 0  # the last segment ends at the first point
    lo, hi = poly.min(0), poly.max(0)
    if panel.side < 0:
        # shift the back panels' lattice, so that a chord the triangulation draws between two
        # seam vertices at a concave corner is not drawn on the twin panel too (welded, the two
        # would give an edge of four faces)
        lo = lo + [spacing / 3, spacing / 5]
    dy = spacing * np.sqrt(3) / 2
    rows = np.arange(lo[1] + dy / 2, hi[1], dy)
    lattice = [np.stack([np.arange(lo[0] + (k % 2) * spacing / 2, hi[0], spacing),
                         np.full(len(np.arange(lo[0] + (k % 2) * spacing / 2, hi[0], spacing)),
                                 y)], 1) for k, y in enumerate(rows)]
    lattice = np.concatenate(lattice) if lattice else np.zeros((0, 2))
    if len(lattice):
        keep = _inside(lattice, poly) & (_distance_to_outline(lattice, poly) > 0.6 * spacing)
        lattice = lattice[keep]
    points = np.concatenate([np.asarray(pts), lattice])
    tri = Delaunay(points).simplices
    tri = tri[_inside(points[tri].mean(1), poly)]
    # drop slivers spanning a concave corner (all three on the boundary, centroid near it)
    area = 0.5 * np.cross(points[tri[:, 1]] - points[tri[:, 0]], points[tri[:, 2]] - points[tri[:, 0]])
    tri[area < 0] = tri[area < 0][:, [0, 2, 1]]
    area = np.abs(area)
    tri = tri[area > 1e-4 * spacing**2]
    if panel.side < 0:  # one twin of each seam losing its corner chords is enough
        tri = _flip_chords(points, tri, boundary_count)
    points = _smooth(points, tri, boundary_count, smoothing)
    if panel.side < 0:
        tri = tri[:, [0, 2, 1]]
    return PanelMesh(points, tri.astype(np.int64), tuple(segments))


def _flip_chords(points, tri, boundary_count, rounds: int = 4):
    """Flip every interior edge that joins two non-neighbouring boundary vertices (a chord
    across a concave corner): welded to the same chord of the twin panel, it would be an edge of
    four faces. A flip is made only where it keeps both triangles counter-clockwise."""
    tri = tri.copy()

    def ccw(a, b, c):
        return np.cross(points[b] - points[a], points[c] - points[a]) > 0

    for _ in range(rounds):
        flipped = False
        owner = {}
        for f, t in enumerate(tri):
            for k in range(3):
                owner.setdefault((int(t[k]), int(t[(k + 1) % 3])), []).append((f, int(t[(k + 2) % 3])))
        for (a, b), lst in owner.items():
            if a >= boundary_count or b >= boundary_count or a > b:
                continue
            gap = abs(a - b)
            if gap == 1 or gap == boundary_count - 1 or (b, a) not in owner:
                continue
            (f0, c), (f1, d) = lst[0], owner[(b, a)][0]
            if ccw(c, a, d) and ccw(d, b, c):
                tri[f0] = [c, a, d]
                tri[f1] = [d, b, c]
                flipped = True
        if not flipped:
            break
    return tri


def _smooth(points, faces, fixed_count, iterations):
    """Move each interior vertex towards the mean of its neighbours (boundary vertices fixed)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.sort(edges, 1), axis=0)
    n = len(points)
    count = np.bincount(edges.ravel(), minlength=n).astype(float)
    p = points.copy()
    for _ in range(iterations):
        acc = np.zeros_like(p)
        np.add.at(acc, edges[:, 0], p[edges[:, 1]])
        np.add.at(acc, edges[:, 1], p[edges[:, 0]])
        mean = acc / np.maximum(count, 1)[:, None]
        p[fixed_count:] = 0.5 * p[fixed_count:] + 0.5 * mean[fixed_count:]
    return p


def triangle_angles(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angles of each triangle [deg], (F, 3); points may be 2D or 3D."""
    p = points[faces]
    out = []
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        cos = (a * b).sum(1) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1),
                                           1e-300)
        out.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return np.stack(out, 1)
