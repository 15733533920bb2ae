"""Any sewn garment cut into its category's canonical ISP panels: the ISP data step.

ISP learns one front and one back panel per category (the jacket: two front halves), drawn in
the pattern space of :mod:`warpgarment.pattern` (metres, the front view, the body's own
heights). A garment sewn from other panels (a gored skirt, a template's sleeves and yokes, any
specification) is turned into those panels at rest on the canonical body by :func:`cut`:

1. Sides. The cut surface is the body's coronal mid-surface: z halfway between the canonical
   body's front and back at each (x, y) of the front view (:class:`SideField`; beyond the body's
   silhouette, the nearest silhouette cell's), so that it runs along the side plane of the torso
   and legs and along the middle of the arms. A source panel lying mostly on one side
   (all but :data:`STRADDLE` of its area) goes whole to that side, so existing side, shoulder and
   sleeve seams near the cut stay where they are; a panel that straddles (a side gore, a whole
   sleeve) is split along the surface, its triangles cut where the surface crosses them.
2. Flattening. Each canonical panel (its source pieces joined by their seams) is laid flat by
   as-rigid-as-possible parameterisation (:func:`~warpgarment.geometry.arap`), each triangle's
   target its own rest triangle (the cloth's sewing coordinates), started from each piece's
   coordinates placed over the front view. The area and edge-length distortion are reported.
3. Placement. A canonical panel made of the project's own front-view panels keeps their
   coordinates exactly; any other is placed by the rigid motion that best lays it over the
   front view of its rest positions, weighted towards cloth that faces the viewer, and an open
   front's half is turned so that its opening stands upright at u = 0. Where a trouser's two
   legs then lie nearer each other than :data:`LEG_GAP` (wide legs hang against each other),
   the panel is flattened again with its inseams held off the centre line.
4. Labels (:mod:`.seam_labels`). A boundary between two canonical panels is a seam (``side``,
   ``top`` above the arm's axis and across the shoulder, ``inseam`` / ``outseam`` for
   trousers, ``_l`` for +x); a free boundary keeps the source's label where the source has
   one of :data:`~warpgarment.pattern.pattern.FREE` (the project's own patterns) and otherwise
   is named by where its loop lies on the body (waist, hem, neck, cuff, armhole, a jacket's
   opening).

The cut keeps the cloth: the returned garment is the source mesh with the cut triangles split
(its sewing coordinates, the simulator's rest metric, interpolated exactly on the split edges),
and :class:`Canonical` holds, beside it, the canonical pattern and each face's canonical panel
and coordinates: the arrays ISP trains on.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..geometry import arap, distortion, polygon_area, rigid_fit
from ..pattern.mesh import triangle_angles
from ..pattern.pattern import Panel, Pattern
from .seam_labels import arm_axis, free_labels, seam_kinds, seam_label

CANONICAL_PANELS: dict[str, tuple[tuple[str, int], ...]] = {
    "shirt": (("front", 1), ("back", -1)),
    "skirt": (("front", 1), ("back", -1)),
    "trousers": (("front", 1), ("back", -1)),
    "dress": (("front", 1), ("back", -1)),
    "jacket": (("front_l", 1), ("front_r", 1), ("back", -1)),
}
"""The panels ISP learns per category: (name, side), side +1 in front of the body."""

STRADDLE = 0.3
"""A source panel is split only when each side of the cut surface holds at least this fraction
of its rest area; otherwise it goes whole to the side holding most of it. (Measured behind the
surface: 2-10% of the project's own front panels, 23-25% of an open jacket's loose halves; in
front of it: 37-51% of a gored skirt's side gores.)"""

SNAP = 0.2
"""Where the cut surface crosses a triangle edge closer than this fraction of the edge to a
vertex, the cut passes through the vertex instead (no sliver triangles)."""

ARAP_ITERATIONS = 60
"""Local-global iterations of :func:`arap`."""

CELL = 0.01
"""Cell size [m] of the side field's front-view grid."""

LEG_GAP = 0.04
"""Least distance [m] between a trouser's two inseams in its flattened panels (wide legs hang
against each other, and a panel whose legs touch has no inseam in its outline)."""

LEG_SLOPE = 0.5
"""Near the crotch the two inseams may come nearer: each at least this times the depth under
the crotch off the centre line."""

PIN_ROUNDS = 4
"""Most rounds of flattening with pins (each round also holds what the last one broke)."""

@dataclass(frozen=True)
class SideField:
    """The canonical body's coronal mid-surface over a front-view grid: ``value(points)`` is
    z - z_mid(x, y) [m] (positive in front)."""

    origin: np.ndarray
    """(2,) x, y of cell (0, 0)'s corner [m]."""
    mid: np.ndarray
    """(X, Y) z halfway between the body's front and back [m]."""

    @classmethod
    def of(cls, body, cell: float = CELL, smooth: float = 2.0) -> SideField:
        from scipy.ndimage import distance_transform_edt, gaussian_filter

        v = np.asarray(body.vertices, np.float64)
        f = np.asarray(body.faces)
        pts = np.concatenate([v, v[f].mean(1)])
        lo = pts[:, :2].min(0) - 0.5
        idx = np.floor((pts[:, :2] - lo) / cell).astype(np.int64)
        shape = tuple(idx.max(0) + 1 + int(np.ceil(0.5 / cell)))
        zmin = np.full(shape, np.inf)
        zmax = np.full(shape, -np.inf)
        np.minimum.at(zmin, (idx[:, 0], idx[:, 1]), pts[:, 2])
        np.maximum.at(zmax, (idx[:, 0], idx[:, 1]), pts[:, 2])
        empty = ~np.isfinite(zmin)
        mid = np.zeros(shape)
        mid[~empty] = (zmin[~empty] + zmax[~empty]) / 2
        _, (ii, jj) = distance_transform_edt(empty, return_indices=True)
        mid = mid[ii, jj]
        if smooth > 0:
            mid = gaussian_filter(mid, smooth, mode="nearest")
        return cls(lo, mid)

    def value(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, np.float64)
        g = (p[:, :2] - self.origin) / CELL - 0.5
        i0 = np.clip(np.floor(g).astype(np.int64), 0, np.array(self.mid.shape) - 2)
        t = np.clip(g - i0, 0.0, 1.0)
        m = self.mid
        a = m[i0[:, 0], i0[:, 1]] * (1 - t[:, 1]) + m[i0[:, 0], i0[:, 1] + 1] * t[:, 1]
        b = m[i0[:, 0] + 1, i0[:, 1]] * (1 - t[:, 1]) + m[i0[:, 0] + 1, i0[:, 1] + 1] * t[:, 1]
        return p[:, 2] - (a * (1 - t[:, 0]) + b * t[:, 0])


@dataclass(frozen=True, eq=False)
class Canonical:
    """A garment in its category's canonical panels."""

    garment: object
    """The source garment with the cut triangles split (:class:`~warpgarment.garment.Garment`):
    the same cloth, its own sewing coordinates and panels."""
    pattern: Pattern
    """The canonical panels (:data:`CANONICAL_PANELS`): outlines [m] in the category's UV frame,
    counter-clockwise in the front view, a seam or free label per segment."""
    face_uv: np.ndarray
    """Canonical coordinates of each face corner of ``garment`` [m], (F, 3, 2)."""
    panel_ids: np.ndarray
    """Canonical panel of each face, (F,) into ``pattern.panels``."""
    report: dict = field(default_factory=dict)
    """``split_panels`` (source panels cut), ``area_distortion`` (sum |A_flat - A_rest| /
    sum A_rest), ``edge_distortion`` (mean |l_flat / l_rest - 1|), ``edge_distortion_p95``,
    ``holes`` (inner boundary loops left out of an outline), ``placement`` per panel."""

    @property
    def panel_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.pattern.panels)


def is_canonical(pattern: Pattern) -> bool:
    """Whether a pattern already is its category's canonical panels (the project's own
    two-panel patterns, an open jacket's three)."""
    want = CANONICAL_PANELS.get(pattern.category)
    return (want is not None and pattern.frame == "body" and pattern.front_view
            and tuple((p.name, p.side) for p in pattern.panels) == want)


# --- the cut ---------------------------------------------------------------------------------

def _source_edge_labels(garment, faces, face_uv, panel_ids, edges) -> list[str]:
    """The source pattern's label of each boundary edge (face index, corner k: the edge from
    corner k to k + 1), by the nearest outline segment of its panel at its midpoint."""
    pattern = garment.pattern
    index = {p.name: i for i, p in enumerate(pattern.panels)}
    out = []
    for f, k in edges:
        name = garment.panel_names[panel_ids[f]]
        panel = pattern.panels[index[name]] if name in index else None
        if panel is None:
            out.append("open")
            continue
        m = (face_uv[f, k] + face_uv[f, (k + 1) % 3]) / 2
        a, b = panel.outline, np.roll(panel.outline, -1, axis=0)
        d = b - a
        t = np.clip(((m - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-300), 0, 1)
        dist = np.linalg.norm(m - (a + t[:, None] * d), axis=1)
        out.append(panel.labels[int(dist.argmin())])
    return out


def _split(garment, value: np.ndarray, cut_faces: np.ndarray, face_side: np.ndarray):
    """The garment's mesh with every triangle of ``cut_faces`` (F,) bool split where ``value``
    (V,) changes sign (and any triangle sharing a split edge split at the same point): (faces,
    face_uv, source panel ids, face side, rest positions, positions, uv, face map, seam edges)."""
    faces = np.asarray(garment.faces, np.int64)
    face_uv = np.asarray(garment.face_uv, np.float64)
    rest = np.asarray(garment.rest_positions, np.float64)
    pos = np.asarray(garment.positions, np.float64)
    uv = np.asarray(garment.uv, np.float64)
    f = value.copy()
    # snap: a crossing near a vertex moves onto the vertex
    cut_v = np.zeros(len(rest), bool)
    cut_v[faces[cut_faces].reshape(-1)] = True
    for k in range(3):
        a, b = faces[cut_faces, k], faces[cut_faces, (k + 1) % 3]
        fa, fb = f[a], f[b]
        cross = fa * fb < 0
        t = np.where(cross, fa / np.where(cross, fa - fb, 1.0), 0.5)
        f[a[cross & (t < SNAP)]] = 0.0
        f[b[cross & (t > 1 - SNAP)]] = 0.0
    sign = np.where(cut_v, np.sign(f), 0).astype(np.int64)
    new_index: dict = {}
    extra_rest, extra_pos, extra_uv = [], [], []
    for fi in np.flatnonzero(cut_faces):
        for k in range(3):
            a, b = faces[fi, k], faces[fi, (k + 1) % 3]
            if sign[a] * sign[b] < 0:
                key = (min(a, b), max(a, b))
                if key not in new_index:
                    t = f[a] / (f[a] - f[b])
                    new_index[key] = (len(rest) + len(extra_rest), a, b, t)
                    extra_rest.append(rest[a] + t * (rest[b] - rest[a]))
                    extra_pos.append(pos[a] + t * (pos[b] - pos[a]))
                    extra_uv.append(uv[a] + t * (uv[b] - uv[a]))
    out_faces, out_uv, out_src, out_side = [], [], [], []
    for fi in range(len(faces)):
        poly, poly_uv, poly_sign = [], [], []
        for k in range(3):
            a, b = faces[fi, k], faces[fi, (k + 1) % 3]
            poly.append(a)
            poly_uv.append(face_uv[fi, k])
            poly_sign.append(sign[a] if cut_faces[fi] else 0)
            key = (min(a, b), max(a, b))
            if key in new_index:
                nid, a0, _, t = new_index[key]
                tt = t if a0 == a else 1 - t
                poly.append(nid)
                poly_uv.append(face_uv[fi, k] + tt * (face_uv[fi, (k + 1) % 3] - face_uv[fi, k]))
                poly_sign.append(0)
        poly_uv = np.asarray(poly_uv)
        if len(poly) == 3:
            parts = [(list(range(3)), face_side[fi])]
        elif cut_faces[fi] and 1 in poly_sign and -1 in poly_sign:
            zeros = [i for i, s in enumerate(poly_sign) if s == 0]
            i0, i1 = zeros[0], zeros[-1]
            n = len(poly)
            chain_a = [(i0 + j) % n for j in range((i1 - i0) % n + 1)]
            chain_b = [(i1 + j) % n for j in range((i0 - i1) % n + 1)]
            sa = 1 if any(poly_sign[i] > 0 for i in chain_a) else -1
            parts = [(chain_a, sa), (chain_b, -sa)]
        else:
            parts = [(list(range(len(poly))), face_side[fi] if not cut_faces[fi] else
                      (1 if max(poly_sign) > 0 else -1))]
        for chain, side in parts:
            for tri in _fan(chain, poly_uv):
                out_faces.append([poly[i] for i in tri])
                out_uv.append(poly_uv[list(tri)])
                out_src.append(fi)
                out_side.append(side)
    faces2 = np.asarray(out_faces, np.int64)
    src = np.asarray(out_src, np.int64)
    seams = []
    for a, b in np.asarray(garment.seam_edges, np.int64):
        key = (min(a, b), max(a, b))
        if key in new_index:
            nid = new_index[key][0]
            seams += [(a, nid), (nid, b)]
        else:
            seams.append((a, b))
    def cat(x, extra):
        return np.concatenate([x, np.asarray(extra).reshape(-1, x.shape[1])]) if extra else x

    return (faces2, np.asarray(out_uv), np.asarray(garment.panel_ids)[src],
            np.asarray(out_side, np.int64), cat(rest, extra_rest), cat(pos, extra_pos),
            cat(uv, extra_uv), src, np.asarray(seams, np.int64).reshape(-1, 2))


def _fan(chain: list, poly_uv: np.ndarray) -> list:
    """Triangles of a convex polygon given as indices, in order: of its triangulations by a
    fan from one corner (a quad's two diagonals), the one whose largest angle is smallest.
    (The polygon's corners may lie on straight lines, where a neighbour's split point lies on
    a triangle's edge: a fan through two such neighbours is flat, its largest angle 180
    degrees.)"""
    n = len(chain)
    if n == 3:
        return [tuple(chain)]
    options = [[(chain[j], chain[(j + i) % n], chain[(j + i + 1) % n]) for i in range(1, n - 1)]
               for j in range(n if n > 4 else 2)]
    largest = [triangle_angles(poly_uv, np.asarray(tris)).max() for tris in options]
    return options[int(np.argmin(largest))]


def _boundary(faces: np.ndarray, sel: np.ndarray):
    """Boundary loops of the faces ``sel``: lists of (face, corner k) whose edge k -> k + 1 has
    no opposite within them, chained head to tail."""
    directed = {}
    for fi in sel:
        for k in range(3):
            directed[(faces[fi, k], faces[fi, (k + 1) % 3])] = (fi, k)
    nxt = {}
    for (a, b), fk in directed.items():
        if (b, a) not in directed:
            nxt.setdefault(a, []).append((b, fk))
    loops, used = [], set()
    for start in list(nxt):
        for b0, fk0 in nxt[start]:
            if fk0 in used:
                continue
            loop, a, b, fk = [], start, b0, fk0
            while fk not in used:
                used.add(fk)
                loop.append(fk)
                a = b
                options = [o for o in nxt.get(a, []) if o[1] not in used]
                if not options:
                    break
                b, fk = options[0]
            loops.append(loop)
    return loops


def cut(garment, body, category: str | None = None, *, straddle: float = STRADDLE,
        iterations: int = ARAP_ITERATIONS) -> Canonical:
    """A garment draped at rest on the canonical ``body`` cut into its category's canonical
    panels (the module's steps 1-4). ``garment``: a :class:`~warpgarment.garment.Garment` (its
    sewing coordinates give the cloth's rest shape; the project's patterns or a
    specification's); ``category`` defaults to its pattern's."""
    from ..body.measure import measure

    category = category or garment.pattern.category
    if category not in CANONICAL_PANELS:
        raise ValueError(f"category {category!r}: expected one of {sorted(CANONICAL_PANELS)}")
    m = measure(body)
    arm = arm_axis(body)
    field_ = SideField.of(body)
    rest = np.asarray(garment.rest_positions, np.float64)
    faces = np.asarray(garment.faces, np.int64)
    pid = np.asarray(garment.panel_ids, np.int64)
    value = field_.value(rest)
    centroid_side = field_.value(rest[faces].mean(1))
    area3 = 0.5 * np.linalg.norm(np.cross(rest[faces[:, 1]] - rest[faces[:, 0]],
                                          rest[faces[:, 2]] - rest[faces[:, 0]]), axis=1)
    face_side = np.where(centroid_side >= 0, 1, -1)
    cut_faces = np.zeros(len(faces), bool)
    split_panels = []
    for p in np.unique(pid):
        sel = pid == p
        front = float(area3[sel & (face_side > 0)].sum() / max(area3[sel].sum(), 1e-300))
        if min(front, 1 - front) >= straddle:
            cut_faces |= sel
            split_panels.append(garment.panel_names[p])
        else:
            face_side[sel] = 1 if front >= 0.5 else -1
    (faces2, face_uv2, pid2, side2, rest2, pos2, uv2, src,
     seams2) = _split(garment, value, cut_faces, face_side)
    stiff = None if garment.face_stiffness is None else np.asarray(garment.face_stiffness)[src]
    cut_garment = replace(garment, faces=faces2, uv=uv2, face_uv=face_uv2, panel_ids=pid2,
                          seam_edges=seams2, rest_positions=rest2, positions=pos2,
                          face_stiffness=stiff,
                          report={**garment.report, "canonical_split": split_panels})

    wanted = CANONICAL_PANELS[category]
    canon = _canonical_ids(wanted, faces2, side2, rest2)
    # labels of the source's free boundary (the whole garment's boundary)
    boundary_loops = _boundary(faces2, np.arange(len(faces2)))
    free_edges = [fk for loop in boundary_loops for fk in loop]
    src_labels = dict(zip(free_edges, _source_edge_labels(
        garment, faces2, face_uv2, pid2, free_edges)))
    free_label = free_labels(category, boundary_loops, src_labels, faces2, rest2, field_, m)
    kinds = seam_kinds(category, faces2, canon, free_label, rest2, m, arm)

    if missing := [name for ci, (name, _) in enumerate(wanted) if not (canon == ci).any()]:
        raise ValueError(f"{category} garment: no cloth for its canonical panel {missing[0]!r}")
    out_uv, placements, panels, flats, targets, holes = np.zeros_like(face_uv2), {}, [], [], [], 0
    for ci, (name, side) in enumerate(wanted):
        sel = np.flatnonzero(canon == ci)
        flat, verts, tri, target, placements[name] = _lay_flat(
            garment, category, faces2, face_uv2, pid2, rest2, side, sel, kinds, free_label,
            iterations)
        out_uv[sel] = flat[tri]
        flats.append(flat[tri])
        targets.append(target)
        outline, labels, inner = _outline(faces2, sel, flat, verts, free_label, kinds, rest2,
                                          category, m, arm)
        holes += inner
        panels.append(Panel(name, outline, labels, side))
    report = {"split_panels": split_panels, **distortion(np.concatenate(flats),
                                                         np.concatenate(targets)),
              "holes": holes, "placement": placements}
    design = dict(garment.pattern.design)
    pattern = Pattern(category, design, tuple(panels), garment.pattern.seed,
                      dict(garment.pattern.measurements))
    return Canonical(cut_garment, pattern, out_uv, canon, report)


def _canonical_ids(wanted, faces: np.ndarray, side: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Each face's canonical panel (index into ``wanted``, the category's (name, side) pairs):
    by its side, and for a left or right half (``_l``: x >= 0) by its centroid's x."""
    canon = np.full(len(faces), -1, np.int64)
    for ci, (name, s) in enumerate(wanted):
        sel = side == s
        if name.endswith("_l") or name.endswith("_r"):
            x = rest[faces].mean(1)[:, 0]
            sel &= (x >= 0) if name.endswith("_l") else (x < 0)
        canon[sel & (canon < 0)] = ci
    return canon


def _vertex_normals(x, faces, count):
    n = np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]])
    out = np.zeros((count, 3))
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)


def _start(tri, face_uv, pid, rest, n):
    """ARAP's start and targets for one canonical panel: each source piece's sewing coordinates
    laid over the front view of its rest positions by a rigid motion (a reflection where the
    piece faces the other way), averaged where pieces meet; each triangle's target its sewing
    triangle, mirrored with its piece."""
    start = np.zeros((n, 2))
    count = np.zeros(n)
    target = np.asarray(face_uv, np.float64).copy()
    for p in np.unique(pid):
        fs = np.flatnonzero(pid == p)
        vs, loc = np.unique(tri[fs], return_inverse=True)
        s = np.zeros((len(vs), 2))
        s[loc.reshape(-1)] = face_uv[fs].reshape(-1, 2)
        r, t, _ = rigid_fit(s, rest[vs, :2], reflect=True)
        if np.linalg.det(r) < 0:
            target[fs, :, 0] *= -1
        start[vs] += s @ r.T + t
        count[vs] += 1
    return start / count[:, None], target


def _lay_flat(garment, category, faces, face_uv, pid, rest, side, sel, kinds, free_label,
              iterations):
    """Steps 2 and 3 for the canonical panel of the faces ``sel`` (on ``side``): (flat (n, 2),
    its vertices (n,) into ``rest``, the faces as (F', 3) indices into ``flat``, their targets
    (F', 3, 2), the placement). A trouser panel whose legs lie too near each other is flattened
    again with its inseams held apart (:func:`_leg_pins`, :func:`arap`'s pins)."""
    verts, local = np.unique(faces[sel], return_inverse=True)
    tri = local.reshape(-1, 3)
    own_frame = {p.name for p in garment.pattern.panels
                 if garment.pattern.frame == "body" and p.rotation is None}
    if {garment.panel_names[p] for p in np.unique(pid[sel])} <= own_frame:
        # the project's front-view panels: their own coordinates, a flat layout already
        target = face_uv[sel]
        start = np.zeros((len(verts), 2))
        start[tri.reshape(-1)] = target.reshape(-1, 2)
        flat = arap(tri, target, start, iterations)
        r, t, res = rigid_fit(flat, start)
        placement = {"by": "own coordinates", "residual_m": round(res, 5)}
        return flat @ r.T + t, verts, tri, target, placement
    start, target = _start(tri, face_uv[sel], pid[sel], rest[verts], len(verts))
    flat = arap(tri, target, start, iterations)
    # placed over the front view, weighted towards cloth that faces the viewer
    normals = _vertex_normals(rest, faces[sel], len(rest))[verts]
    facing = np.clip(normals[:, 2] * side, 0.0, None) ** 2
    r, t, res = rigid_fit(flat, rest[verts, :2], facing + 1e-6)
    flat = flat @ r.T + t
    placement = {"by": "front view", "residual_m": round(res, 5)}
    held = {}
    mine = set(sel.tolist())
    edges = [fk for fk in free_label if free_label[fk].startswith("opening") and fk[0] in mine]
    if len(edges) >= 2:  # an open front's half: its opening (the edges' starts) upright at
        ids = np.searchsorted(verts, [faces[f, k] for f, k in edges])  # u = 0, as the own are
        r2, t2 = upright(flat[ids])
        flat = flat @ r2.T + t2
        placement["by"] = "front view, opening at u = 0"
    for _ in range(PIN_ROUNDS):
        new = _leg_pins(flat, verts, kinds, held) if category == "trousers" else {}
        if not new:
            break
        held.update(new)
        keys = list(held)
        flat = arap(tri, target, flat, iterations, (np.array([i for i, _ in keys]),
                                                    np.zeros(len(keys), np.int64),
                                                    np.array([held[k] for k in keys])))
    return flat, verts, tri, target, placement


def _leg_pins(flat, verts, kinds, held) -> dict:
    """The trouser inseam vertices of the layout ``flat`` (indexed like ``verts``) that lie
    nearer the centre line u = 0 than their leg's bound, or across it, and are not ``held``
    yet: {(vertex, 0): the bound's u}. The bound is :data:`LEG_GAP` / 2, nearer the crotch (the
    highest inseam vertex) :data:`LEG_SLOPE` times the depth under it."""
    hand = {}
    for (a, b), kind in kinds.items():
        if kind.startswith("inseam") and np.isin([a, b], verts).all():
            h = 1 if kind.endswith("_l") else -1 if kind.endswith("_r") else 0
            for i in np.searchsorted(verts, [a, b]):
                hand[int(i)] = h or (1 if flat[i, 0] >= 0 else -1)
    if not hand:
        return {}
    crotch = flat[list(hand), 1].max()
    out = {}
    for i, h in hand.items():
        bound = min(LEG_GAP / 2, LEG_SLOPE * (crotch - flat[i, 1]))
        if (i, 0) not in held and bound > 1e-3 and h * flat[i, 0] < bound - 1e-4:
            out[(i, 0)] = h * bound
    return out


def upright(points: np.ndarray):
    """The rotation (2, 2) and translation (2,) that turn the line through ``points`` (K, 2)
    upright and move it to u = 0 (about the points' centre)."""
    c = points.mean(0)
    _, _, vt = np.linalg.svd(points - c)
    d = vt[0] if vt[0, 1] > 0 else -vt[0]
    a = np.arctan2(d[0], d[1])  # the angle from +v to d, counter-clockwise positive
    r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    rc = r @ c
    return r, np.array([-rc[0], c[1] - rc[1]])


def _outline(faces, sel, flat, verts, free_label, kinds, rest, category, m, arm):
    """The outer boundary loop of the faces ``sel`` in flattened coordinates ``flat`` (indexed
    like ``verts``), counter-clockwise, and its labels; and how many inner loops were left."""
    loops = _boundary(faces, sel)
    where = {v: i for i, v in enumerate(verts)}
    best, best_area = None, 0.0
    for loop in loops:
        pts = np.array([flat[where[faces[f, k]]] for f, k in loop])
        a = abs(polygon_area(pts))
        if a > best_area:
            best, best_area = loop, a
    pts = np.array([flat[where[faces[f, k]]] for f, k in best])
    labels = []
    for f, k in best:
        a, b = faces[f, k], faces[f, (k + 1) % 3]
        if (f, k) in free_label:
            labels.append(free_label[(f, k)])
        elif (min(a, b), max(a, b)) in kinds:
            kind = kinds[(min(a, b), max(a, b))]
            labels.append(kind if kind.endswith(("_l", "_r")) else
                          kind + ("_l" if rest[a, 0] + rest[b, 0] >= 0 else "_r"))
        else:
            labels.append(seam_label(category, (rest[a] + rest[b]) / 2, m, arm))
    if polygon_area(pts) < 0:
        pts = pts[::-1]
        labels = labels[::-1]
        # after reversing, segment i runs from pts[i] to pts[i + 1]: shift the labels by one
        labels = labels[1:] + labels[:1]
    # start at the start of a run (the hem's, where there is one), so that no label's run
    # wraps past the first point: the sewing pairs a seam's segments in outline order
    starts = [i for i in range(len(labels)) if labels[i] != labels[i - 1]] or [0]
    first = next((i for i in starts if labels[i].startswith("hem")), starts[0])
    return (np.roll(pts, -first, axis=0), tuple(labels[first:] + labels[:first]),
            len(loops) - 1)
