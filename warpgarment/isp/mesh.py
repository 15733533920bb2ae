"""Panels from a predicted signed distance and labels, and the sewn garment they make.

The zero level of each side's signed distance is traced on a lattice (OpenCV contours of the inside
cells), every contour point is moved onto the zero level by Newton steps on the network itself,
and labelled by its arg-max seam label (a running mode along the outline removes single-point
flicker). Runs of one label become the outline's segments; a seam run found on both sides (the
panels are drawn in the same front view, so a seam lies at the same place on both) is replaced on
both by the mean of the two, so the two sides of every seam have the same geometry. An open
front (the jacket) is traced as its two largest regions, moved back from the prior's layout to
the pattern's coordinates before the seams are matched. The outlines
then go through the pattern pipeline's own mesher and sewing (:func:`warpgarment.sewing.sew`),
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


def trace(inside: np.ndarray, lattice: np.ndarray, count: int = 1, opening: int = 0):
    """The outline (C, 2) [m] of the largest inside region of a lattice mask (R, R) bool,
    counter-clockwise in UV (v up), at the inside cells' centres; with ``count`` > 1 a list of
    the ``count`` largest regions' outlines, largest first. ``opening`` > 0: the mask opened
    by a square of that many cells first (what is thinner than it goes)."""
    mask = inside.astype(np.uint8)
    if opening > 0:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((opening, opening), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    contours = sorted((c for c in contours if cv2.contourArea(c) > 0), key=cv2.contourArea,
                      reverse=True)
    if len(contours) < count:
        found = f"{len(contours)} inside regions" if contours else "no inside region"
        raise ValueError(f"panel: the predicted signed distance has {found}; expected {count}")
    out = []
    for c in contours[:count]:
        c = c[:, 0, :]                                          # (C, 2) as (column, row)
        pts = lattice[c[:, 1], c[:, 0]]
        out.append(pts[::-1] if _area(pts) < 0 else pts)
    return out[0] if count == 1 else out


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


def one_run_per_seam(rs: list, seam_ids) -> list:
    """Runs (of :func:`runs`) in which no label of ``seam_ids`` occurs twice: while one does,
    its shortest run goes to its longer neighbour. A seam is the one run of its label on each
    side; a label the label field draws in pieces (an inseam's hand changing back and forth
    near the crotch) would otherwise not be sewn at all."""
    rs = list(rs)
    while len(rs) > 1:
        count = {}
        for r in rs:
            count[r[0]] = count.get(r[0], 0) + 1
        twice = [k for k, r in enumerate(rs) if r[0] in seam_ids and count[r[0]] > 1]
        if not twice:
            break
        k = min(twice, key=lambda i: rs[i][2] - rs[i][1])
        before, after = rs[k - 1], rs[(k + 1) % len(rs)]
        lab = before[0] if before[2] - before[1] >= after[2] - after[1] else after[0]
        rs[k] = (lab, rs[k][1], rs[k][2])
        merged = [rs[0]]
        for r in rs[1:]:
            if r[0] == merged[-1][0]:
                merged[-1] = (r[0], merged[-1][1], r[2])
            else:
                merged.append(r)
        if len(merged) > 1 and merged[-1][0] == merged[0][0]:  # the last run wraps into the first
            first = merged.pop(0)
            merged[-1] = (first[0], merged[-1][1], merged[-1][2] + (first[2] - first[1]))
        rs = merged
    return rs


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
             labels: tuple[str, ...], free_label: str, *, sides=None, tolerance: float = SIMPLIFY,
             min_edge: float = 0.0) -> list[tuple[np.ndarray, tuple[str, ...]]]:
    """Panel outlines with a label per segment, both sides of each seam made identical.

    Args:
        contours: per panel the outline points (C, 2) [m], on the zero level.
        point_labels: per panel the label index of each point (C,).
        labels: the category's label names.
        free_label: the label given to a seam run found on one side only (it cannot be sewn).
        sides: per panel its side, 0 (front) or 1 (back); None: one panel per side, front then
            back. A seam joins the one run of its label on each side, or the two runs of a
            label found on two panels of one side only (a closed jacket's centre front).
        tolerance, min_edge: of :func:`simplify`.
    """
    sides = list(range(len(contours))) if sides is None else [int(s) for s in sides]
    if len(sides) != len(contours) or sorted(set(sides)) != [0, 1]:
        raise ValueError(f"sides {sides}: expected 0 or 1 for each of the {len(contours)} "
                         "contours, both sides present")
    seam_ids = {k for k, lab in enumerate(labels) if lab not in FREE}
    panel_runs = [one_run_per_seam(runs(lab), seam_ids) for lab in point_labels]
    names = [[labels[r[0]] for r in rs] for rs in panel_runs]
    # corners: the transition into each run, keyed by (label before, label after), kept where
    # the key is unique on its side
    corners: list[dict] = [{}, {}]
    for s in (0, 1):
        found = [((nm[k - 1], nm[k]), pts[r[1] % len(pts)])
                 for pts, rs, nm, ps in zip(contours, panel_runs, names, sides) if ps == s
                 for k, r in enumerate(rs)]
        keys = [key for key, _ in found]
        corners[s] = {key: pt for key, pt in found if keys.count(key) == 1}
    shared = {key: (corners[0][key] + corners[1][key]) / 2 for key in corners[0]
              if key in corners[1]}
    seams, within, pairs = seam_pairs(names, sides)
    lines: list[list[np.ndarray]] = []
    for pts, rs, nm in zip(contours, panel_runs, names):
        panel_lines = []
        for k, (_, a, b) in enumerate(rs):
            line = _polyline(pts, a, b).copy()
            start_key, end_key = (nm[k - 1], nm[k]), (nm[k], nm[(k + 1) % len(rs)])
            if start_key in shared:
                line[0] = shared[start_key]
            if end_key in shared:
                line[-1] = shared[end_key]
            panel_lines.append(line)
        lines.append(panel_lines)
    for lab, (pf, kf), (pb, kb), way in pairs:
        f, b = lines[pf][kf], lines[pb][kb][::way]
        count = max(len(f), len(b), 2)
        mean = (_resample(f, count) + _resample(b, count)) / 2
        # a corner found on one side only (its neighbouring run differs between the sides) is
        # moved to the mean too, in the neighbouring runs as well, so that no outline turns back
        # on itself where one side's seam would otherwise end at the other side's corner
        for p, k, line in ((pf, kf, mean), (pb, kb, mean[::way])):
            n = len(lines[p])
            lines[p][k] = line.copy()
            if n > 1:
                lines[p][(k + 1) % n][0] = line[-1]
                lines[p][k - 1][-1] = line[0]
    out = []
    for panel_lines, nm in zip(lines, names):
        pts, segs = [], []
        for line, lab in zip(panel_lines, nm):
            lab = lab if lab in FREE or lab in seams or lab in within else free_label
            poly = simplify(line, tolerance, min_edge)
            pts.append(poly[:-1])
            segs += [lab] * (len(poly) - 1)
        out.append((np.concatenate(pts), tuple(segs)))
    return out


def seam_pairs(names: list[list[str]], sides: list[int]):
    """The seams of panels whose runs are labelled ``names`` (per panel, in outline order) on
    ``sides`` (0 front, 1 back): (the labels found once on each side, {label: its two (panel,
    run)} for a seam within one side, [(label, (panel, run), (panel, run), way)] for every
    seam, ``way`` -1 where the two runs go opposite ways)."""
    side_names = [[n for k, nm in enumerate(names) if sides[k] == s for n in nm] for s in (0, 1)]
    seams = {lab for lab in side_names[0] if lab not in FREE and side_names[0].count(lab) == 1
             and side_names[1].count(lab) == 1}
    # a seam within one side (a closed jacket's front halves, along the centre): one run on
    # each of two panels of that side, none on the other
    within = {lab: [(k, nm.index(lab)) for k, nm in enumerate(names) if lab in nm]
              for s in (0, 1) for lab in side_names[s] if lab not in FREE
              and side_names[s].count(lab) == 2 and lab not in side_names[1 - s]}
    within = {lab: at for lab, at in within.items() if len(at) == 2}

    def where(lab, side):
        return next((k, nm.index(lab)) for k, nm in enumerate(names)
                    if sides[k] == side and lab in nm)

    pairs = [(lab, where(lab, 0), where(lab, 1), 1) for lab in sorted(seams)]
    # two panels of one side both run counter-clockwise: along the edge they share, opposite ways
    pairs += [(lab, at[0], at[1], -1) for lab, at in within.items()]
    return seams, within, pairs


def pattern_from_outlines(category: str, panels, design: dict | None = None, *,
                          names=("front", "back"), sides=(1, -1)) -> Pattern:
    """A Pattern from :func:`outlines`: one Panel per (outline, labels), named ``names``, on
    ``sides`` (+1 front, -1 back)."""
    if not len(panels) == len(names) == len(sides):
        raise ValueError(f"{len(panels)} outlines for panels {list(names)} on sides "
                         f"{list(sides)}")
    return Pattern(category, dict(design or {}),
                   tuple(Panel(n, o, lab, s) for (o, lab), n, s in zip(panels, names, sides)))
