"""ISP training data from a ``warpgarment synth`` folder: per garment, its true panels (the pattern
regenerated from the sample's design on the canonical body), signed distances and seam labels at
sample points of UV space, and rest positions at points on its panels.

UV space is the pattern space of :mod:`warpgarment.pattern` (metres, the front view, the body's own
heights); the front side holds the panels with ``side`` +1, the back side those with -1. An open
front's two halves (``front_l``, ``front_r``: the jacket) meet at u = 0 in the pattern but hang
apart on the body, so the prior's UV layout moves them :data:`OPEN_FRONT_GAP` apart
(:func:`layout_offsets`): the signed distance then shows the opening, and the atlas and D map the
two centre edges to their own places.

Dimensions: G garments, S = 2 sides (front, back), Q sample points, L seam labels.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SIDES = (1, -1)
"""Front, back."""

OPEN_FRONT_GAP = 0.04
"""How far [m] the prior's UV layout moves each half of an open front away from u = 0 (the
opening is twice this wide in the layout)."""
OPEN_FRONT = {"front_l": 1.0, "front_r": -1.0}
"""The halves of an open front and the direction along u each is moved in the layout."""


def layout_offsets(panel_names) -> np.ndarray:
    """Where each panel lies in the prior's UV layout relative to its pattern coordinates,
    (P, 2) [m]: an open front's halves move :data:`OPEN_FRONT_GAP` apart, the rest stay."""
    return np.array([[OPEN_FRONT.get(str(n), 0.0) * OPEN_FRONT_GAP, 0.0] for n in panel_names])


def to_layout(face_uv: np.ndarray, panel_ids: np.ndarray, panel_names) -> np.ndarray:
    """Face corner UVs (F, 3, 2) or per-point UVs (Q, 2) of the panels ``panel_ids`` moved
    into the prior's layout."""
    off = layout_offsets(panel_names)[np.asarray(panel_ids)]
    return np.asarray(face_uv, np.float64) + (off[:, None] if np.ndim(face_uv) == 3 else off)


def pattern_in_layout(pattern):
    """The pattern with each panel's outline moved into the prior's layout."""
    from dataclasses import replace

    off = layout_offsets([p.name for p in pattern.panels])
    if not off.any():
        return pattern
    return replace(pattern, panels=tuple(replace(p, outline=p.outline + o)
                                         for p, o in zip(pattern.panels, off)))


@dataclass(frozen=True)
class GarmentRecord:
    """One training garment: its pattern and rest mesh (from its first sample)."""

    id: str
    split: str
    pattern: object
    rest_positions: np.ndarray
    faces: np.ndarray
    face_uv: np.ndarray
    panel_ids: np.ndarray


def labels_of(records) -> tuple[str, ...]:
    """The seam and boundary labels of the records' patterns (sorted)."""
    return tuple(sorted({lab for r in records for p in r.pattern.panels for lab in p.labels}))


_CANON: dict = {}


def canonical_body():
    """The canonical Anny body the priors' rest states are draped on (built once)."""
    if "body" not in _CANON:
        from ..body import body_model

        _CANON["body"] = body_model("anny").body()
    return _CANON["body"]


def read_garments(data: Path, category: str, splits=("train",)) -> list[GarmentRecord]:
    """The garments of ``category`` in a synth folder, one record each, in id order, their
    patterns and face UVs in the prior's layout (:func:`pattern_in_layout`).

    ``splits`` selects by the manifest's split; ``None`` takes every garment.
    """
    from ..body.measure import measure
    from ..pattern import make_pattern
    from ..synth import read_manifest
    from ..synth.factory import canonical_pattern

    data = Path(data)
    rows = read_manifest(data)
    if not rows:
        raise ValueError(f"--data {data}: no manifest.jsonl with samples (not a synth folder?)")
    firsts: dict[str, dict] = {}
    for row in sorted(rows.values(), key=lambda r: r["id"]):
        if row.get("category") != category or "rejected" in row:
            continue
        if splits is not None and row.get("split") not in splits:
            continue
        firsts.setdefault(row["garment"], row)
    m = measure(canonical_body())
    out = []
    for gid, row in sorted(firsts.items()):
        path = data / row["id"] / "sample.npz"
        if not path.is_file():
            continue
        with np.load(path, allow_pickle=False) as d:
            pattern = canonical_pattern(d, category)
            if pattern is not None:  # cut into the canonical panels when it was made
                panel_ids = d["canon_panel_ids"].astype(np.int64)
                face_uv = d["canon_face_uv"]
                names = [p.name for p in pattern.panels]
            else:
                design = json.loads(str(d["design"]))
                pattern = make_pattern(category, m, **design)
                panel_ids = d["panel_ids"].astype(np.int64)
                face_uv = d["face_uv"]
                names = [p.name for p in pattern.panels]
                if [str(n) for n in d["panel_names"]] != names:
                    raise ValueError(f"{path}: panels {list(d['panel_names'])} differ from its "
                                     f"design's {names}")
            out.append(GarmentRecord(gid, row["split"], pattern_in_layout(pattern),
                                     d["rest_positions"].astype(np.float64),
                                     d["faces"].astype(np.int64),
                                     to_layout(face_uv, panel_ids, names), panel_ids))
    return out


def side_panels(pattern, side: int):
    return [p for p in pattern.panels if p.side == side]


def signed_distance(points: np.ndarray, panels) -> np.ndarray:
    """Signed distance [m] of points (Q, 2) to the union of panels (negative inside), (Q,)."""
    from ..geometry import distance_to_outline, inside_polygon

    inside = np.zeros(len(points), bool)
    dist = np.full(len(points), np.inf)
    for p in panels:
        inside |= inside_polygon(points, p.outline)
        dist = np.minimum(dist, distance_to_outline(points, p.outline))
    return np.where(inside, -dist, dist)


def nearest_label(points: np.ndarray, panels, labels: tuple[str, ...]) -> np.ndarray:
    """Index into ``labels`` of the nearest outline segment's label of each point, (Q,)."""
    best = np.full(len(points), np.inf)
    out = np.zeros(len(points), np.int64)
    for p in panels:
        a, b = p.outline, np.roll(p.outline, -1, axis=0)
        d = b - a
        t = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300),
                    0, 1)
        dist = np.linalg.norm(points[:, None] - (a + t[..., None] * d), axis=-1)   # (Q, P)
        k = dist.argmin(1)
        near = dist[np.arange(len(points)), k]
        seg = np.array([labels.index(lab) for lab in p.labels])
        better = near < best
        out[better] = seg[k[better]]
        best = np.minimum(best, near)
    return out


def occupancy(panels, lattice: np.ndarray) -> np.ndarray:
    """Whether each lattice point (..., 2) is inside the panels, (...) bool."""
    from ..geometry import inside_polygon

    flat = lattice.reshape(-1, 2)
    inside = np.zeros(len(flat), bool)
    for p in panels:
        inside |= inside_polygon(flat, p.outline)
    return inside.reshape(lattice.shape[:-1])


def surface_points(record: GarmentRecord, side: int, count: int, rng) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Points on a side's panels, uniform by pattern area: (uv (count, 2), rest xyz (count, 3))."""
    sides = np.array([p.side for p in record.pattern.panels])
    faces = np.flatnonzero(sides[record.panel_ids] == side)
    uv = record.face_uv[faces]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    r = rng.random((count, 2))
    flip = r.sum(1) > 1
    r[flip] = 1 - r[flip]
    w = np.stack([1 - r.sum(1), r[:, 0], r[:, 1]], 1)
    xyz = record.rest_positions[record.faces[faces[pick]]]
    return (np.einsum("qk,qkd->qd", w, uv[pick]), np.einsum("qk,qkd->qd", w, xyz))


@dataclass(frozen=True)
class Table:
    """Training samples of G garments: signed distance / label points and rest-position points."""

    ids: tuple[str, ...]
    labels: tuple[str, ...]
    sdf_uv: np.ndarray       # (G, S, Q, 2)
    sdf: np.ndarray          # (G, S, Q)
    label: np.ndarray        # (G, S, Q) int64
    atlas_uv: np.ndarray     # (G, S, Q2, 2)
    atlas_xyz: np.ndarray    # (G, S, Q2, 3)
    domain: np.ndarray       # (2, 2): lattice lower and upper corners [m]


def build_table(records: list[GarmentRecord], labels: tuple[str, ...], *, domain=None,
                sdf_points: int = 4096, atlas_points: int = 2048, seed: int = 0) -> Table:
    """Sample every garment: half the signed-distance points uniform over the domain, half near
    the panel outlines (1 cm Gaussian jitter); rest positions uniform on the panels."""
    rng = np.random.default_rng(seed)
    if domain is None:
        domain = uv_domain(records)
    lo, hi = domain
    G, S = len(records), len(SIDES)
    sdf_uv = np.zeros((G, S, sdf_points, 2), np.float32)
    sdf = np.zeros((G, S, sdf_points), np.float32)
    label = np.zeros((G, S, sdf_points), np.int64)
    atlas_uv = np.zeros((G, S, atlas_points, 2), np.float32)
    atlas_xyz = np.zeros((G, S, atlas_points, 3), np.float32)
    for g, rec in enumerate(records):
        for s, side in enumerate(SIDES):
            panels = side_panels(rec.pattern, side)
            half = sdf_points // 2
            uniform = lo + rng.random((half, 2)) * (hi - lo)
            outline = np.concatenate([_resample(p.outline, 0.005) for p in panels])
            near = outline[rng.integers(len(outline), size=sdf_points - half)] + \
                rng.normal(scale=0.01, size=(sdf_points - half, 2))
            pts = np.concatenate([uniform, near])
            sdf_uv[g, s] = pts
            sdf[g, s] = signed_distance(pts, panels)
            label[g, s] = nearest_label(pts, panels, labels)
            atlas_uv[g, s], atlas_xyz[g, s] = surface_points(rec, side, atlas_points, rng)
    return Table(tuple(r.id for r in records), labels, sdf_uv, sdf, label, atlas_uv, atlas_xyz,
                 np.asarray(domain, np.float64))


def uv_domain(records: list[GarmentRecord], margin: float = 0.05) -> np.ndarray:
    """The UV box holding every panel of the records, with a margin [m], (2, 2)."""
    pts = np.concatenate([p.outline for r in records for p in r.pattern.panels])
    return np.stack([pts.min(0) - margin, pts.max(0) + margin])


def _resample(outline: np.ndarray, step: float) -> np.ndarray:
    a, b = outline, np.roll(outline, -1, axis=0)
    out = []
    for p, q in zip(a, b):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / step)))
        out.append(p + (q - p) * (np.arange(n) / n)[:, None])
    return np.concatenate(out)


def lattice(domain: np.ndarray, resolution: int) -> np.ndarray:
    """Cell centres of a resolution x resolution lattice over the domain, (R, R, 2): [i, j] is
    row i from the top (highest v), column j from the left (lowest u)."""
    lo, hi = np.asarray(domain, float)
    u = lo[0] + (np.arange(resolution) + 0.5) / resolution * (hi[0] - lo[0])
    v = hi[1] - (np.arange(resolution) + 0.5) / resolution * (hi[1] - lo[1])
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu, vv], -1)


def coverage_maps(records: list[GarmentRecord], domain: np.ndarray, resolution: int):
    """The maximum-coverage map (paper Eq. 5) per side: the mean rest position (S, R, R, 3) over
    the garments whose panels cover each lattice point, and the count of those garments
    (S, R, R). Points no garment covers take the nearest covered point's mean."""
    from scipy.ndimage import distance_transform_edt

    grid = lattice(domain, resolution).reshape(-1, 2)
    total = np.zeros((len(SIDES), len(grid), 3))
    count = np.zeros((len(SIDES), len(grid)))
    for rec in records:
        sides = np.array([p.side for p in rec.pattern.panels])
        for s, side in enumerate(SIDES):
            faces = np.flatnonzero(sides[rec.panel_ids] == side)
            xyz, hit = interpolate_in_faces(grid, rec.face_uv[faces],
                                            rec.rest_positions[rec.faces[faces]])
            total[s, hit] += xyz[hit]
            count[s, hit] += 1
    mean = total / np.maximum(count, 1)[..., None]
    mean = mean.reshape(len(SIDES), resolution, resolution, 3)
    count = count.reshape(len(SIDES), resolution, resolution)
    for s in range(len(SIDES)):
        if (count[s] == 0).any() and (count[s] > 0).any():
            _, (ii, jj) = distance_transform_edt(count[s] == 0, return_indices=True)
            mean[s] = mean[s][ii, jj]
    return mean.astype(np.float32), count.astype(np.int32)


def interpolate_in_faces(points: np.ndarray, face_uv: np.ndarray, face_xyz: np.ndarray):
    """Barycentric interpolation of face corner values at UV points: (values (Q, 3), inside (Q,)).
    A point inside several faces (on a shared edge) takes the first one's values; points outside
    every face get zeros."""
    points = np.asarray(points, np.float64)
    out = np.zeros((len(points), face_xyz.shape[-1]))
    hit = np.zeros(len(points), bool)
    a, b, c = face_uv[:, 0], face_uv[:, 1], face_uv[:, 2]
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    faces = np.flatnonzero(np.abs(det) > 1e-14)
    if len(faces) == 0 or len(points) == 0:
        return out, hit
    # the points binned in square cells about a face's size: each face tests the points of the
    # cells its box touches
    size = float(np.median(np.max(hi[faces] - lo[faces], axis=1)))
    origin = points.min(0)
    size = size if size > 0 else float(np.ptp(points, axis=0).max()) or 1.0
    cells = np.floor((points - origin) / size).astype(np.int64)
    nx, ny = cells.max(0) + 1
    cell = cells[:, 0] * ny + cells[:, 1]
    order = np.argsort(cell, kind="stable")
    start = np.searchsorted(cell[order], np.arange(nx * ny + 1))
    c0 = np.clip(np.floor((lo[faces] - origin) / size).astype(np.int64), 0, [nx - 1, ny - 1])
    c1 = np.clip(np.floor((hi[faces] - origin) / size).astype(np.int64), 0, [nx - 1, ny - 1])
    span = c1 - c0 + 1
    # (face, cell) pairs, then (face, point) pairs
    per_face = span[:, 0] * span[:, 1]
    fi = np.repeat(np.arange(len(faces)), per_face)
    k = np.arange(len(fi)) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    ci = (c0[fi, 0] + k // span[fi, 1]) * ny + c0[fi, 1] + k % span[fi, 1]
    count = start[ci + 1] - start[ci]
    pf = np.repeat(fi, count)
    j = np.arange(len(pf)) - np.repeat(np.cumsum(count) - count, count)
    q = order[np.repeat(start[ci], count) + j]
    f = faces[pf]
    px, py = points[q, 0], points[q, 1]
    box = (px >= lo[f, 0]) & (px <= hi[f, 0]) & (py >= lo[f, 1]) & (py <= hi[f, 1])
    q, f, px, py = q[box], f[box], px[box], py[box]
    dx, dy = px - a[f, 0], py - a[f, 1]
    w1 = (dx * e2[f, 1] - dy * e2[f, 0]) / det[f]
    w2 = (e1[f, 0] * dy - e1[f, 1] * dx) / det[f]
    w0 = 1 - w1 - w2
    inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
    q, f, w = q[inside], f[inside], np.stack([w0, w1, w2], 1)[inside]
    first = np.lexsort((f, q))                               # by point, then face
    keep = first[np.unique(q[first], return_index=True)[1]]  # each point's first face
    q, f, w = q[keep], f[keep], w[keep]
    out[q] = np.einsum("pk,pkd->pd", w, face_xyz[f])
    hit[q] = True
    return out, hit
