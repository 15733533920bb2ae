"""Sewing: a pattern's panels meshed side by side with the vertex pairs of each seam (the
project's own patterns pair seams by label, a specification's by its stitches), placed flat
around a body to start the drape, and welded into one mesh.

Dimensions: V vertices, F faces, S seam pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body.measure import measure
from .body.types import PART_NAMES, Body
from .geometry import polyline_length
from .pattern.frames import FRAMES, REF_SHOULDER, REF_SLEEVE_X, REF_WAIST_Y
from .pattern.mesh import mesh_panel, triangle_angles
from .pattern.pattern import FREE, Pattern


@dataclass(frozen=True)
class Sewing:
    """A pattern's meshed panels side by side, and the vertex pairs of its seams."""

    points: np.ndarray   # (V, 2) pattern coordinates, panels side by side in one index space
    faces: np.ndarray
    panel_ids: np.ndarray
    sides: np.ndarray    # (V,) +1 front / -1 back (a specification's pattern: panel index)
    seams: np.ndarray    # (S, 2) vertex pairs
    seam_edges: np.ndarray


MAX_ANGLE = 130.0
"""Largest triangle angle [deg] a sewn garment may have."""


def sew(pattern: Pattern, spacing: float) -> Sewing:
    """Mesh every panel and pair the vertices of each seam's two sides.

    A mesh whose welded seams would not be manifold, or with an angle above :data:`MAX_ANGLE`
    (rare, at sharp pattern corners), is made again at a slightly smaller spacing, up to four
    times; the same pattern and spacing always give the same mesh.
    """
    problem = ""
    for attempt in range(5):
        sewing, problem = _sew_once(pattern, spacing * 0.96**attempt)
        if not problem:
            return sewing
    raise ValueError(f"pattern {pattern.category}: sewing at spacing {spacing} failed: {problem}")


def _sew_once(pattern: Pattern, spacing: float):
    if pattern.stitches is not None:
        sewing = _sew_stitched(pattern, spacing)
    else:
        sewing = _sew_labels(pattern, spacing)
    _, faces, _, _, _ = weld(sewing, np.zeros((len(sewing.points), 3)))
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts > 2).any():
        return sewing, f"{int((counts > 2).sum())} edge(s) of more than two faces"
    largest = float(triangle_angles(sewing.points, sewing.faces).max())
    if largest > MAX_ANGLE:
        return sewing, f"a triangle angle of {largest:.1f} degrees"
    return sewing, ""


def _sew_stitched(pattern: Pattern, spacing: float) -> Sewing:
    """Mesh a specification's panels and pair the vertices of each stitch: both sides of a
    stitch get one count of pieces (the larger of the two at ``spacing``; a one-to-many
    stitch's long edge the sum of its parts'), chords are split on the second side."""
    from .pattern.mesh import edge_pieces

    counts: dict = {}
    split: dict = {}
    for st in pattern.stitches:
        pa, ea = st.a
        curve_a = pattern.panels[pa].curves[ea]
        lengths = [polyline_length(pattern.panels[q].curves[e]) for q, e in st.b]
        share = polyline_length(curve_a) / sum(lengths)
        parts = []
        for (q, e), length in zip(st.b, lengths):
            n = max(edge_pieces(pattern.panels[q].curves[e], spacing),
                    int(np.ceil(length * share / spacing - 1e-9)), 1)
            counts.setdefault(q, {})[e] = n
            split.setdefault(q, set()).add(e)
            parts.append(n)
        counts.setdefault(pa, {})[ea] = sum(parts)
    meshes = [mesh_panel(p, spacing, counts=counts.get(k, {}), split=split.get(k, set()))
              for k, p in enumerate(pattern.panels)]
    offsets = np.cumsum([0] + [len(m.points) for m in meshes])
    pairs, seam_edges = [], []
    for st in pattern.stitches:
        pa, ea = st.a
        a = meshes[pa].segments[ea] + offsets[pa]
        start = 0
        for q, e in st.b:
            b = meshes[q].segments[e] + offsets[q]
            n = len(b) - 1
            pairs += list(zip(a[start:start + n + 1], b[::-1]))
            seam_edges += list(zip(b[:-1], b[1:]))
            start += n
        seam_edges += list(zip(a[:-1], a[1:]))
    return Sewing(
        points=np.concatenate([m.points for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        panel_ids=np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(meshes)]),
        sides=np.concatenate([np.full(len(m.points), k) for k, m in enumerate(meshes)]),
        seams=np.unique(np.asarray(pairs, dtype=np.int64), axis=0),
        seam_edges=np.asarray(seam_edges, dtype=np.int64).reshape(-1, 2))


def _seam_counts(pattern: Pattern, spacing: float) -> list[dict]:
    """Pieces of each seam segment of each panel: the larger of the two sides' own counts, so
    that the two sides of a seam whose lengths differ a little (a traced ISP outline) are cut
    alike; ``{}`` where both agree already (the same mesh as without)."""
    from .pattern.mesh import segment_pieces

    segs: dict[str, dict[int, list]] = {}
    for k, p in enumerate(pattern.panels):
        n = len(p.outline)
        for i, label in enumerate(p.labels):
            if label not in FREE:
                segs.setdefault(label, {}).setdefault(k, []).append(
                    (i, segment_pieces(p.outline[i], p.outline[(i + 1) % n], spacing)))
    counts: list[dict] = [{} for _ in pattern.panels]
    for by_panel in segs.values():
        if len(by_panel) != 2 or len({len(v) for v in by_panel.values()}) != 1:
            continue  # a design error, reported by the sewing
        (ka, sa), (kb, sb) = by_panel.items()
        if pattern.panels[ka].side == pattern.panels[kb].side:  # opposite ways (_sew_labels)
            sb = sb[::-1]
        for (i, na), (j, nb) in zip(sa, sb):
            if na != nb:
                counts[ka][i] = counts[kb][j] = max(na, nb)
    return counts


def _sew_labels(pattern: Pattern, spacing: float) -> Sewing:
    counts = _seam_counts(pattern, spacing)
    meshes = [mesh_panel(p, spacing, counts=c) for p, c in zip(pattern.panels, counts)]
    offsets = np.cumsum([0] + [len(m.points) for m in meshes])
    occurrences: dict[str, list] = {}
    seam_edges = []
    for k, (panel, m) in enumerate(zip(pattern.panels, meshes)):
        for label, seg in zip(panel.labels, m.segments):
            if label in FREE:
                continue
            occurrences.setdefault(label, []).append((k, seg + offsets[k]))
            seam_edges += list(zip(seg[:-1] + offsets[k], seg[1:] + offsets[k]))
    pairs = []
    for label, occ in occurrences.items():
        by_panel: dict[int, list] = {}
        for k, seg in occ:
            by_panel.setdefault(k, []).append(seg)
        if len(by_panel) != 2:  # a design error, not a meshing accident
            raise ValueError(f"pattern {pattern.category}: seam {label!r} is on "
                             f"{len(by_panel)} panels; a seam joins exactly two")
        (ka, sa), (kb, sb) = by_panel.items()
        # a front and a back panel are drawn alike (both seen from the front) and run along a
        # seam together; two panels on one side (a closed jacket's front halves) both run
        # counter-clockwise, so along the edge they share in opposite directions
        if pattern.panels[ka].side == pattern.panels[kb].side:
            sb = [b[::-1] for b in sb[::-1]]
        if len(sa) != len(sb) or any(len(a) != len(b) for a, b in zip(sa, sb)):
            raise ValueError(f"pattern {pattern.category}: the two sides of seam {label!r} differ")
        for a, b in zip(sa, sb):
            pairs += list(zip(a, b))
    seams = np.unique(np.asarray(pairs, dtype=np.int64), axis=0)
    return Sewing(
        points=np.concatenate([m.points for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        panel_ids=np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(meshes)]),
        sides=np.concatenate([np.full(len(m.points), p.side) for p, m in zip(pattern.panels,
                                                                            meshes)]),
        seams=seams, seam_edges=np.asarray(seam_edges, dtype=np.int64).reshape(-1, 2))


def place(sewing: Sewing, body: Body, gap: float = 0.03) -> np.ndarray:
    """3D start positions: each panel flat, in front of (or behind) the body at the heights and
    sides its pattern coordinates give, clear of the body by ``gap`` [m]."""
    v = body.vertices
    keep = ~np.isin(body.parts, [PART_NAMES.index("head")])
    x = np.zeros((len(sewing.points), 3))
    x[:, :2] = sewing.points
    for side in (1, -1):
        sel = sewing.sides == side
        lo, hi = sewing.points[sel].min(0), sewing.points[sel].max(0)
        near = keep & (v[:, 1] > lo[1] - 0.02) & (v[:, 1] < hi[1] + 0.02) & \
            (v[:, 0] > lo[0]) & (v[:, 0] < hi[0])
        z = v[near, 2].max() + gap if side > 0 else v[near, 2].min() - gap
        x[sel, 2] = z
    return x


def place_stitched(sewing: Sewing, pattern: Pattern, body: Body,
                   gap: float = 0.03) -> np.ndarray:
    """3D start positions of a specification's panels on a body, (V, 3).

    The templates were placed around their generator's body (a T-pose, its waist at
    :data:`~warpgarment.pattern.frames.REF_WAIST_Y`); each panel keeps its rotation and is moved
    with the whole garment so that that waist lands on this body's waist and the generator's
    torso middle on this body's (skirts and trousers then start at the waist, tops at the
    shoulders, trouser legs on the legs). A sleeve panel (its centre out beyond
    :data:`~warpgarment.pattern.frames.REF_SLEEVE_X`, above the waist) is turned about the
    shoulder, from the T-pose's horizontal arm onto this body's arm direction. Then every panel
    is moved horizontally, out along its normal (its outline's front), until the body points
    behind it (those whose projection lies in its bounding box, 2 cm taller, the head left out)
    are ``gap`` behind its plane, as the project's own front and back panels are placed."""
    from .body.measure import joint_position

    m = measure(body)
    mapped = pattern.frame in FRAMES  # the project's own stitched patterns are placed on it
    offset = np.zeros(3)
    if mapped:
        ref_waist, ref_z = FRAMES[pattern.frame]
        offset = np.array([0.0, m.waist_y - ref_waist, m.centre_z - ref_z])
    t_pose = pattern.frame == "spec"  # the newer frame's sleeves already hang in an A-pose
    v = body.vertices[~np.isin(body.parts, [PART_NAMES.index("head")])]
    x = np.zeros((len(sewing.points), 3))
    for k, panel in enumerate(pattern.panels):
        sel = sewing.sides == k
        uv = sewing.points[sel]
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
