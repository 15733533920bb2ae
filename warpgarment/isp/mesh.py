"""Panels from a predicted signed distance and labels, and the sewn garment they make.

The zero level of each side's signed distance is traced on a lattice (OpenCV contours of the inside
cells), every contour point is moved onto the zero level by Newton steps on the network itself,
and labelled by its arg-max seam label (a running mode along the outline removes single-point
flicker). Runs of one label become the outline's segments; a seam run found on both sides (the
panels are drawn in the same front view, so a seam lies at the same place on both) is replaced on
both by the mean of the two, so the two sides of every seam have the same geometry. The outlines
then go through the pattern pipeline's own mesher and sewing (:func:`warpgarment.garment.sew`),
which gives both sides of a seam the same boundary samples and checks that the mesh is manifold,
has no angle above 130 degrees and that each seam joins exactly two panels. This replaces the
published lattice snapping + remesh, for that reason.

Dimensions: R lattice resolution, C contour points, L labels.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..pattern.pattern import FREE, Panel, Pattern

SIMPLIFY = 0.0015
"""Largest distance [m] of a traced outline from its simplified polygon."""


def trace(inside: np.ndarray, lattice: np.ndarray) -> np.ndarray:
    """The outline (C, 2) [m] of the largest inside region of a lattice mask (R, R) bool,
    counter-clockwise in UV (v up), at the inside cells' centres."""
    contours, _ = cv2.findContours(inside.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError("panel: the predicted signed distance has no inside region")
    c = max(contours, key=cv2.contourArea)[:, 0, :]          # (C, 2) as (column, row)
    pts = lattice[c[:, 1], c[:, 0]]
    if _area(pts) < 0:
        pts = pts[::-1]
    return pts


def _area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def runs(labels: np.ndarray, window: int = 7, shortest: int = 4) -> list[tuple[int, int, int]]:
    """Runs of equal labels along a closed outline: [(label, start, stop)] (stop exclusive,
    indices may wrap past C), after a cyclic running mode of ``window`` points and merging runs
    shorter than ``shortest`` points into their longer neighbour."""
    n = len(labels)
    lab = np.asarray(labels).copy()
    half = window // 2
    if n > window:
        idx = (np.arange(n)[:, None] + np.arange(-half, half + 1)[None]) % n
        votes = lab[idx]
        lab = np.array([np.bincount(v).argmax() for v in votes])
    for _ in range(n):
        starts = np.flatnonzero(lab != np.roll(lab, 1))
        if len(starts) <= 1:
            break
        lengths = np.diff(np.append(starts, starts[0] + n))
        k = int(np.argmin(lengths))
        if lengths[k] >= shortest:
            break
        prev_len, next_len = lengths[k - 1], lengths[(k + 1) % len(starts)]
        neighbour = lab[(starts[k] - 1) % n] if prev_len >= next_len else \
            lab[(starts[k] + lengths[k]) % n]
        lab[(starts[k] + np.arange(lengths[k])) % n] = neighbour
    starts = np.flatnonzero(lab != np.roll(lab, 1))
    if len(starts) == 0:
        return [(int(lab[0]), 0, n)]
    ends = np.append(starts[1:], starts[0] + n)
    return [(int(lab[s]), int(s), int(e)) for s, e in zip(starts, ends)]


def _polyline(points: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Points start..stop of a closed outline, the end corner (the next run's start) included."""
    n = len(points)
    return points[np.arange(start, stop + 1) % n]


def _resample(line: np.ndarray, count: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(t, s, line[:, k]) for k in range(2)], 1)


def simplify(line: np.ndarray, tolerance: float = SIMPLIFY, min_edge: float = 0.0) -> np.ndarray:
    """Douglas-Peucker simplification of an open polyline (its ends kept), then interior points
    closer than ``min_edge`` [m] to the previous kept point (or to the end) dropped: short edges
    next to a corner make slivers in the mesher."""
    if len(line) <= 2:
        return line
    scale = 1e4
    keep = cv2.approxPolyDP((line * scale).astype(np.float32)[:, None], tolerance * scale,
                            False)[:, 0]
    # approxPolyDP returns a subset of the input points: map back to full precision
    idx = [int(np.argmin(((line * scale - k) ** 2).sum(1))) for k in keep]
    idx = sorted(set(idx) | {0, len(line) - 1})
    out = [line[idx[0]]]
    for i in idx[1:-1]:
        if np.linalg.norm(line[i] - out[-1]) >= min_edge and \
                np.linalg.norm(line[i] - line[idx[-1]]) >= min_edge:
            out.append(line[i])
    out.append(line[idx[-1]])
    return np.asarray(out)


def outlines(contours: list[np.ndarray], point_labels: list[np.ndarray],
             labels: tuple[str, ...], free_label: str, *, tolerance: float = SIMPLIFY,
             min_edge: float = 0.0) -> list[tuple[np.ndarray, tuple[str, ...]]]:
    """Front and back outlines with a label per segment, both sides of each seam made identical.

    Args:
        contours: per side (front, back) the outline points (C, 2) [m], on the zero level.
        point_labels: per side the label index of each point (C,).
        labels: the category's label names.
        free_label: the label given to a seam run found on one side only (it cannot be sewn).
        tolerance, min_edge: of :func:`simplify`.
    """
    side_runs = [runs(lab) for lab in point_labels]
    names = [[labels[r[0]] for r in rs] for rs in side_runs]
    # corners: the transition into each run, keyed by (label before, label after)
    corners = []
    for pts, rs, nm in zip(contours, side_runs, names):
        keys = [(nm[k - 1], nm[k]) for k in range(len(rs))]
        corners.append({key: pts[r[1] % len(pts)] for key, r in zip(keys, rs)
                        if keys.count(key) == 1})
    shared = {key: (corners[0][key] + corners[1][key]) / 2 for key in corners[0]
              if key in corners[1]}
    seams = {lab for lab in names[0] if lab not in FREE and names[0].count(lab) == 1 and
             names[1].count(lab) == 1}
    lines: list[list[np.ndarray]] = []
    for pts, rs, nm in zip(contours, side_runs, names):
        side_lines = []
        for k, (_, a, b) in enumerate(rs):
            line = _polyline(pts, a, b).copy()
            start_key, end_key = (nm[k - 1], nm[k]), (nm[k], nm[(k + 1) % len(rs)])
            if start_key in shared:
                line[0] = shared[start_key]
            if end_key in shared:
                line[-1] = shared[end_key]
            side_lines.append(line)
        lines.append(side_lines)
    for lab in seams:
        kf, kb = names[0].index(lab), names[1].index(lab)
        f, b = lines[0][kf], lines[1][kb]
        count = max(len(f), len(b), 2)
        mean = (_resample(f, count) + _resample(b, count)) / 2
        mean[0], mean[-1] = f[0], f[-1]   # the shared corners (equal on both sides)
        lines[0][kf] = lines[1][kb] = mean
    out = []
    for side_lines, nm in zip(lines, names):
        pts, segs = [], []
        for line, lab in zip(side_lines, nm):
            lab = lab if lab in FREE or lab in seams else free_label
            poly = simplify(line, tolerance, min_edge)
            pts.append(poly[:-1])
            segs += [lab] * (len(poly) - 1)
        out.append((np.concatenate(pts), tuple(segs)))
    return out


def pattern_from_outlines(category: str, sides, design: dict | None = None) -> Pattern:
    """A two-panel Pattern (front, back) from :func:`outlines`."""
    (front, flab), (back, blab) = sides
    return Pattern(category, dict(design or {}),
                   (Panel("front", front, flab, 1), Panel("back", back, blab, -1)))
