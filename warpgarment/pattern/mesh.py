"""Panel meshing: boundary samples at a target spacing, a layer of points half a spacing inside
them, a triangular lattice further in, Delaunay triangles kept where they lie in the panel, and
Laplacian smoothing of the interior (twice, re-triangulating). This replaces the published
method's lattice snapping + remesh: it gives the two sides of a seam the same boundary samples
by construction, which is what sewing needs.

Dimensions: P points, F faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

from ..geometry import distance_to_outline, inside_polygon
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


def edge_pieces(curve: np.ndarray, spacing: float) -> int:
    """Pieces an edge polyline (M, 2) is cut into at a spacing: the fewest no longer than it."""
    length = float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())
    return max(1, int(np.ceil(length / spacing - 1e-9)))


def _resample(curve: np.ndarray, n: int) -> np.ndarray:
    """n + 1 points along a polyline (M, 2) at equal arc length, its ends included (a straight
    edge's exactly as an outline segment is cut, so that the same outline meshes the same)."""
    if len(curve) == 2:
        a, b = curve
        return np.array([a + (b - a) * k / n for k in range(n + 1)])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    at = np.linspace(0.0, arc[-1], n + 1)
    return np.stack([np.interp(at, arc, curve[:, j]) for j in range(2)], axis=1)


def segment_pieces(a: np.ndarray, b: np.ndarray, spacing: float) -> int:
    """Pieces an outline segment from ``a`` to ``b`` is cut into at a spacing."""
    return max(1, int(np.ceil(np.linalg.norm(b - a) / spacing - 1e-9)))


def mesh_panel(panel: Panel, spacing: float, *, smoothing: int = 6,
               counts: dict | None = None, split: set | None = None) -> PanelMesh:
    """Mesh a panel with edges of about ``spacing`` [m].

    An outline segment i is cut into ``counts[i]`` pieces (default :func:`segment_pieces`). A
    panel with ``curves`` (a specification's) has each edge k cut into ``counts[k]`` equal
    pieces along its arc (default :func:`edge_pieces`; the two sides of a stitch are given one
    count), ``segments`` per edge, and faces that follow its outline's orientation (clockwise:
    facing -z of its frame). A clockwise panel is meshed as its reversed, counter-clockwise
    outline, so that it gives the same mesh as a back panel of the project's own patterns.
    Chords between the vertices of the edges (or segments) in ``split`` (one side of each
    stitch) are split."""
    if not spacing > 0:
        raise ValueError(f"spacing: expected a positive length, got {spacing!r}")
    if panel.curves is not None:
        return _mesh_curved(panel, spacing, smoothing, counts or {}, split or set())
    poly = panel.outline
    pts, segments = [], []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        n = (counts or {}).get(i) or segment_pieces(a, b, spacing)
        start = len(pts)
        pts += [a + (b - a) * k / n for k in range(n)]
        segments.append(np.arange(start, start + n + 1))
    to_split = [segments[i] for i in sorted(split or ())]
    return _mesh_boundary(np.asarray(pts), poly, segments, spacing, smoothing, to_split,
                          panel.side < 0)


def _mesh_curved(panel, spacing, smoothing, counts, split) -> PanelMesh:
    curves = [np.asarray(c, float) for c in panel.curves]
    n_edges = len(curves)
    order = list(range(n_edges))
    if panel.side < 0:  # mesh the counter-clockwise outline: edges reversed, in reverse order
        order = order[::-1]
        curves = [c[::-1] for c in curves[::-1]]
    pts, segs = [], []
    for j, curve in enumerate(curves):
        k = order[j]
        n = counts.get(k) or edge_pieces(curve, spacing)
        start = len(pts)
        pts += list(_resample(curve, n)[:-1])
        segs.append(np.arange(start, start + n + 1))
    segs[-1][-1] = 0
    poly = np.concatenate([c[:-1] for c in curves])
    to_split = [segs[j] for j in range(n_edges) if order[j] in split]
    m = _mesh_boundary(np.asarray(pts), poly, segs, spacing, smoothing, to_split,
                       panel.side < 0)
    segments = [None] * n_edges
    for j in range(n_edges):
        segments[order[j]] = segs[j][::-1] if panel.side < 0 else segs[j]
    return PanelMesh(m.points, m.faces, tuple(segments))


def _mesh_boundary(boundary, poly, segments, spacing, smoothing, split_segments,
                   flip) -> PanelMesh:
    """Mesh the inside of a counter-clockwise boundary (its samples first); chords split
    between the vertices of ``split_segments`` (None: none); faces flipped when ``flip``."""
    pts = list(boundary)
    boundary_count = len(pts)
    for s in segments:
        s[s == boundary_count] = 0  # the last segment ends at the first point
    lo, hi = poly.min(0), poly.max(0)
    dy = spacing * np.sqrt(3) / 2
    rows = np.arange(lo[1] + dy / 2, hi[1], dy)
    lattice = [np.stack([np.arange(lo[0] + (k % 2) * spacing / 2, hi[0], spacing),
                         np.full(len(np.arange(lo[0] + (k % 2) * spacing / 2, hi[0], spacing)),
                                 y)], 1) for k, y in enumerate(rows)]
    lattice = np.concatenate(lattice) if lattice else np.zeros((0, 2))
    if len(lattice):
        keep = inside_polygon(lattice, poly) & (distance_to_outline(lattice, poly) > 0.9 * spacing)
        lattice = lattice[keep]
    # a layer of points half a spacing inside the outline: every boundary edge then gets a
    # triangle of its own, and no edge is drawn between two boundary vertices across a corner
    # (welded to the same edge of the twin panel, such an edge would have four faces)
    layer = _boundary_layer(np.asarray(pts), poly, spacing)
    points = np.concatenate([np.asarray(pts), layer, lattice])
    for round_ in range(3):  # triangulate, smooth the interior, triangulate the smoothed points
        tri = _triangulate(points, poly, spacing)
        if round_ < 2:
            points = _smooth(points, tri, boundary_count, smoothing)

    if split_segments:
        # a chord left at a sharp corner between two seam vertices would be welded to the same
        # chord of the front twin (an edge of four faces): split it on the back panel (on one
        # side of each stitch of a specification)
        on_seam = np.zeros(len(points), bool)
        for seg in split_segments:
            on_seam[seg] = True
        points, tri = _split_chords(points, tri, boundary_count, on_seam)
    if flip:
        tri = tri[:, [0, 2, 1]]
    return PanelMesh(points, tri.astype(np.int64), tuple(segments))


def _split_chords(points, tri, boundary_count, on_seam):
    """Split each edge between two non-neighbouring seam vertices at its middle."""
    for _ in range(4):
        edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), 1)
        uniq = np.unique(edges, axis=0)
        gap = np.abs(uniq[:, 0] - uniq[:, 1])
        chord = (uniq < boundary_count).all(1) & (gap != 1) & (gap != boundary_count - 1) & \
            on_seam[uniq[:, 0]] & on_seam[uniq[:, 1]]
        if not chord.any():
            break
        a, b = uniq[np.flatnonzero(chord)[0]]
        m = len(points)
        points = np.concatenate([points, (points[a] + points[b])[None] / 2])
        on_seam = np.append(on_seam, False)
        new = []
        for t in tri:
            if a in t and b in t:  # two halves, each keeping the triangle's winding
                new.append([m if v == a else v for v in t])
                new.append([m if v == b else v for v in t])
            else:
                new.append(list(t))
        tri = np.asarray(new, dtype=np.int64)
    return points, tri


def _triangulate(points, poly, spacing):
    """Delaunay triangles of the points whose centroid lies in the panel, counter-clockwise."""
    tri = Delaunay(points).simplices
    tri = tri[inside_polygon(points[tri].mean(1), poly)]
    e1 = points[tri[:, 1]] - points[tri[:, 0]]
    e2 = points[tri[:, 2]] - points[tri[:, 0]]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    tri[area < 0] = tri[area < 0][:, [0, 2, 1]]
    return tri[np.abs(area) > 1e-4 * spacing**2]


def _boundary_layer(boundary: np.ndarray, poly: np.ndarray, spacing: float) -> np.ndarray:
    """Points at half a spacing inside each boundary vertex, kept where they are inside the
    panel, clear of the outline and of each other."""
    prev_pt, next_pt = np.roll(boundary, 1, axis=0), np.roll(boundary, -1, axis=0)

    def inward(d):  # left normal of a counter-clockwise outline's direction
        n = np.stack([-d[:, 1], d[:, 0]], 1)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    n = inward(boundary - prev_pt) + inward(next_pt - boundary)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    cand = boundary + 0.5 * spacing * n
    ok = inside_polygon(cand, poly) & (distance_to_outline(cand, poly) > 0.3 * spacing)
    kept = []
    for p in cand[ok]:
        if all(np.linalg.norm(p - q) > 0.45 * spacing for q in kept[-8:]):
            kept.append(p)
    return np.asarray(kept).reshape(-1, 2)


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
