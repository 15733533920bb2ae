"""Sewing: a pattern's panels meshed side by side with the vertex pairs of each stitch (a
front-view pattern's stitches are its seam labels, :meth:`~warpgarment.pattern.Pattern.seams`),
placed flat around a body to start the drape, and welded into one mesh.

Dimensions: V vertices, F faces, S seam pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body.measure import measure
from .body.types import PART_NAMES, Body
from .geometry import polyline_length
from .pattern.frames import FRAMES, REF_SHOULDER, REF_SLEEVE_X, REF_WAIST_Y
from .pattern.mesh import edge_pieces, mesh_panel, segment_pieces, triangle_angles
from .pattern.pattern import Pattern


@dataclass(frozen=True)
class Sewing:
    """A pattern's meshed panels side by side, and the vertex pairs of its seams."""

    points: np.ndarray   # (V, 2) pattern coordinates, panels side by side in one index space
    faces: np.ndarray
    panel_ids: np.ndarray
    vertex_panels: np.ndarray  # (V,) the panel of each vertex
    seams: np.ndarray    # (S, 2) vertex pairs
    seam_edges: np.ndarray


MAX_ANGLE = 130.0
"""Largest triangle angle [deg] a sewn garment may have."""


def sew(pattern: Pattern, spacing: float) -> Sewing:
    """Mesh every panel and pair the vertices of each seam's two sides.

    A mesh whose welded seams would not be manifold or consistently oriented, or with an angle
    above :data:`MAX_ANGLE` (rare, at sharp pattern corners), is made again at a slightly smaller
    spacing, up to four times; the same pattern and spacing always give the same mesh.
    """
    problem = ""
    for attempt in range(5):
        sewing, problem = _sew_once(pattern, spacing * 0.96**attempt)
        if not problem:
            return sewing
    raise ValueError(f"pattern {pattern.category}: sewing at spacing {spacing} failed: {problem}")


def _sew_once(pattern: Pattern, spacing: float):
    sewing = _sew(pattern, spacing)
    _, faces, _, _, _ = weld(sewing, np.zeros((len(sewing.points), 3)))
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, counts = np.unique(np.sort(directed, 1), axis=0, return_counts=True)
    if (counts > 2).any():
        return sewing, f"{int((counts > 2).sum())} edge(s) of more than two faces"
    _, runs = np.unique(directed, axis=0, return_counts=True)
    if (runs > 1).any():  # two faces running the same way along an edge: one of them flipped
        return sewing, f"{int((runs > 1).sum())} edge(s) whose faces are not consistently oriented"
    largest = float(triangle_angles(sewing.points, sewing.faces).max())
    if largest > MAX_ANGLE:
        return sewing, f"a triangle angle of {largest:.1f} degrees"
    return sewing, ""


def _edge(panel, e: int) -> np.ndarray:
    """Edge ``e`` of a panel as a polyline: its curve, or its outline segment."""
    if panel.curves is not None:
        return panel.curves[e]
    return panel.outline[[e, (e + 1) % len(panel.outline)]]


def _pieces(panel, e: int, spacing: float) -> tuple[int, float]:
    """(Pieces at ``spacing``, length [m]) of a panel's edge, as :func:`mesh_panel` cuts it."""
    curve = _edge(panel, e)
    if panel.curves is None:
        return segment_pieces(curve[0], curve[1], spacing), float(np.linalg.norm(curve[1] -
                                                                                 curve[0]))
    return edge_pieces(curve, spacing), polyline_length(curve)


def _sew(pattern: Pattern, spacing: float) -> Sewing:
    """Mesh the panels and pair the vertices of each stitch (:meth:`Pattern.seams`): both sides
    of a stitch get one count of pieces (the larger of the two at ``spacing``; a one-to-many
    stitch's long edge the sum of its parts'), and chords are split on its second side."""
    stitches = pattern.seams()
    panels = pattern.panels
    counts: dict = {}
    split: dict = {}
    for st in stitches:
        pa, ea = st.a
        _, length_a = _pieces(panels[pa], ea, spacing)
        parts = [_pieces(panels[q], e, spacing) for q, e in st.b]
        total = sum(length for _, length in parts)
        for (q, e), (own, length) in zip(st.b, parts):
            n = max(own, int(np.ceil(length_a * (length / total) / spacing - 1e-9)), 1)
            counts.setdefault(q, {})[e] = n
            split.setdefault(q, set()).add(e)
        counts.setdefault(pa, {})[ea] = sum(counts[q][e] for q, e in st.b)
    meshes = [mesh_panel(p, spacing, counts=counts.get(k, {}), split=split.get(k, set()))
              for k, p in enumerate(panels)]
    offsets = np.cumsum([0] + [len(m.points) for m in meshes])
    pairs, seam_edges = [], []
    for st in stitches:
        pa, ea = st.a
        a = meshes[pa].segments[ea] + offsets[pa]
        start = 0
        for q, e in st.b:
            b = meshes[q].segments[e] + offsets[q]
            n = len(b) - 1
            pairs += list(zip(a[start:start + n + 1], b if st.along else b[::-1]))
            seam_edges += list(zip(b[:-1], b[1:]))
            start += n
        seam_edges += list(zip(a[:-1], a[1:]))
    return Sewing(
        points=np.concatenate([m.points for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        panel_ids=np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(meshes)]),
        vertex_panels=np.concatenate([np.full(len(m.points), k) for k, m in enumerate(meshes)]),
        seams=np.unique(np.asarray(pairs, dtype=np.int64), axis=0),
        seam_edges=np.asarray(seam_edges, dtype=np.int64).reshape(-1, 2))


def place(sewing: Sewing, pattern: Pattern, body: Body, gap: float = 0.03) -> np.ndarray:
    """3D start positions of a pattern's meshed panels around a body, (V, 3).

    A front-view pattern's panels lie flat in front of (or behind) the body at the heights and
    sides their pattern coordinates give, the panels of one side together. A placed pattern's
    panels are placed one by one: the templates were placed around their generator's body (a
    T-pose, its waist at :data:`~warpgarment.pattern.frames.REF_WAIST_Y`); each panel keeps its
    rotation and is moved with the whole garment so that that waist lands on this body's waist
    and the generator's torso middle on this body's (skirts and trousers then start at the
    waist, tops at the shoulders, trouser legs on the legs). A sleeve panel (its centre out
    beyond :data:`~warpgarment.pattern.frames.REF_SLEEVE_X`, above the waist) is turned about
    the shoulder, from the T-pose's horizontal arm onto this body's arm direction. Then each
    panel, or side, is moved horizontally, out along its normal (its outline's front), until
    the body points behind it (those whose projection lies in its bounding box, 2 cm taller,
    the head left out) are ``gap`` [m] behind its plane."""
    from .body.measure import joint_position

    m = measure(body)
    panels = pattern.panels
    if pattern.front_view:
        groups = [[k for k, p in enumerate(panels) if p.side == side] for side in (1, -1)]
    else:
        groups = [[k] for k in range(len(panels))]
    mapped = pattern.frame in FRAMES  # the project's own placed patterns are placed on it
    offset = np.zeros(3)
    if mapped:
        ref_waist, ref_z = FRAMES[pattern.frame]
        offset = np.array([0.0, m.waist_y - ref_waist, m.centre_z - ref_z])
    t_pose = pattern.frame == "spec"  # the newer frame's sleeves already hang in an A-pose
    v = body.vertices[~np.isin(body.parts, [PART_NAMES.index("head")])]
    x = np.zeros((len(sewing.points), 3))
    for group in filter(None, groups):
        panel = panels[group[0]]
        sel = np.isin(sewing.vertex_panels, group)
        uv = sewing.points[sel]
        if panel.rotation is None:
            rot, t = np.eye(3), np.zeros(3)
        else:
            rot, t = np.asarray(panel.rotation, float), np.asarray(panel.translation, float)
        centre = rot @ np.r_[uv.mean(0), 0.0] + t
        if t_pose and abs(centre[0]) > REF_SLEEVE_X and centre[1] > REF_WAIST_Y + 0.1:
            sign = 1.0 if centre[0] > 0 else -1.0
            pivot = np.array([sign * REF_SHOULDER[0], REF_SHOULDER[1], REF_SHOULDER[2]])
            shoulder = joint_position(body, "shoulder_l" if sign > 0 else "shoulder_r")
            ax, ay = m.arm_direction
            angle = sign * np.arctan2(ay, ax)  # from +-x down to the arm
            c, s_ = np.cos(angle), np.sin(angle)
            turn = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
            rot, t = turn @ rot, shoulder + turn @ (t - pivot)
        else:
            t = t + offset
        normal = rot @ np.array([0.0, 0.0, float(panel.side)])
        local = (v - t) @ rot  # body points in the panel's frame
        lo, hi = uv.min(0), uv.max(0)
        near = (local[:, 0] > lo[0]) & (local[:, 0] < hi[0]) & \
            (local[:, 1] > lo[1] - 0.02) & (local[:, 1] < hi[1] + 0.02)
        # moved horizontally (a flared panel tilted outwards keeps its height), by what puts
        # its plane gap in front of the furthest body point behind it
        push = normal * [1.0, 0.0, 1.0]
        if np.linalg.norm(push) < 0.3:  # a panel lying nearly flat: along its normal
            push = normal
        push = push / np.linalg.norm(push)
        if near.any():
            t = t + (float(((v[near] - t) @ normal).max()) + gap) / float(push @ normal) * push
        x[sel] = np.c_[uv, np.zeros(len(uv))] @ rot.T + t
    return x


def weld(sewing: Sewing, x: np.ndarray):
    """Weld each seam pair into one vertex: (positions, faces, face corner uv, uv, seam edges)."""
    n = len(sewing.points)
    parent = np.arange(n)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in sewing.seams:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    root = np.array([find(i) for i in range(n)])
    keep, new_index = np.unique(root, return_inverse=True)
    counts = np.bincount(new_index, minlength=len(keep)).astype(float)
    pos = np.zeros((len(keep), 3))
    np.add.at(pos, new_index, x)
    pos /= counts[:, None]
    faces = new_index[sewing.faces]
    edges = np.unique(np.sort(new_index[sewing.seam_edges], 1), axis=0)
    return pos, faces, sewing.points[sewing.faces], sewing.points[keep], edges
