"""Garments: sewing a pattern's meshed panels, draping them on a rest-pose body, and the Garment.

Dimensions: V vertices, F faces, E seam edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import sim

from .body.measure import measure
from .body.types import PART_NAMES, Body
from .geometry import polyline_length
from .pattern.frames import FRAMES, REF_SHOULDER, REF_SLEEVE_X, REF_WAIST_Y, placed
from .pattern.grading import waist_distance
from .pattern.mesh import mesh_panel, triangle_angles
from .pattern.pattern import FREE, WAISTED, Pattern, make_pattern


@dataclass(frozen=True, eq=False)
class Garment:
    """A sewn garment: one manifold mesh with its pattern coordinates and panels."""

    category: str
    faces: np.ndarray
    """Triangles, (F, 3) int64, facing away from the body."""
    uv: np.ndarray
    """Pattern coordinates of each vertex [m], (V, 2) (a seam vertex takes its first panel's)."""
    face_uv: np.ndarray
    """Pattern coordinates of each face corner [m], (F, 3, 2): the rest metric."""
    panel_ids: np.ndarray
    """Panel of each face, (F,) int64."""
    panel_names: tuple[str, ...]
    seam_edges: np.ndarray
    """Mesh edges that lie on a seam, (E, 2) int64."""
    rest_positions: np.ndarray
    """Draped rest state [m], (V, 3)."""
    positions: np.ndarray
    """Deformed state [m], (V, 3) (the rest state until something moves it)."""
    pattern: Pattern
    report: dict = field(default_factory=dict)
    """Draping diagnostics."""
    face_stiffness: np.ndarray | None = None
    """Stiffness multiplier of each face (a waistband's faces are stiffer), (F,); None: 1."""

    @property
    def vertex_count(self) -> int:
        return int(self.rest_positions.shape[0])

    def cloth(self, material: sim.Material | None = None) -> sim.Cloth:
        """The garment's rest data for the physics and the simulator."""
        return sim.Cloth.from_pattern(self.uv, self.faces, material=material,
                                      face_uv=self.face_uv, face_stiffness=self.face_stiffness)


@dataclass(frozen=True)
class _Sewing:
    points: np.ndarray   # (V, 2) pattern coordinates, panels side by side in one index space
    faces: np.ndarray
    panel_ids: np.ndarray
    sides: np.ndarray    # (V,) +1 front / -1 back (a specification's pattern: panel index)
    seams: np.ndarray    # (S, 2) vertex pairs
    seam_edges: np.ndarray


MAX_ANGLE = 130.0
"""Largest triangle angle [deg] a sewn garment may have."""


def sew(pattern: Pattern, spacing: float) -> _Sewing:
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


def _sew_stitched(pattern: Pattern, spacing: float) -> _Sewing:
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
    return _Sewing(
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
        for (i, na), (j, nb) in zip(sa, sb):
            if na != nb:
                counts[ka][i] = counts[kb][j] = max(na, nb)
    return counts


def _sew_labels(pattern: Pattern, spacing: float) -> _Sewing:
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
        if len(sa) != len(sb) or any(len(a) != len(b) for a, b in zip(sa, sb)):
            raise ValueError(f"pattern {pattern.category}: the two sides of seam {label!r} differ")
        for a, b in zip(sa, sb):
            pairs += list(zip(a, b))
    seams = np.unique(np.asarray(pairs, dtype=np.int64), axis=0)
    return _Sewing(
        points=np.concatenate([m.points for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        panel_ids=np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(meshes)]),
        sides=np.concatenate([np.full(len(m.points), p.side) for p, m in zip(pattern.panels,
                                                                            meshes)]),
        seams=seams, seam_edges=np.asarray(seam_edges, dtype=np.int64).reshape(-1, 2))


def place(sewing: _Sewing, body: Body, gap: float = 0.03) -> np.ndarray:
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


def place_stitched(sewing: _Sewing, pattern: Pattern, body: Body,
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


def weld(sewing: _Sewing, x: np.ndarray):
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


WAISTBAND_WIDTH = 0.03
"""Width [m] of the waistband strip along a skirt's or trousers' waist edge."""
WAISTBAND_STIFFNESS = 100.0
"""Stiffness multiplier of a waistband's faces: an interfaced woven band, close to inextensible
next to SNUG's soft knit, which alone stretches over the hips and lets the garment sit low."""


def waistband_faces(pattern: Pattern, face_uv: np.ndarray, panel_ids: np.ndarray,
                    width: float = WAISTBAND_WIDTH) -> np.ndarray:
    """Faces of a waistband, (F,) bool: a specification's panels named ``wb...`` or
    ``...waistband...``; else, for :data:`WAISTED` categories, the faces with a corner within
    ``width`` of a waist edge (:func:`waist_edges`)."""
    names = [p.name.lower() for p in pattern.panels]
    band = np.array([n.startswith("wb") or "waistband" in n for n in names])
    if band.any():
        return band[panel_ids]
    out = np.zeros(len(face_uv), bool)
    if pattern.category not in WAISTED:
        return out
    dist = waist_distance(pattern, face_uv, panel_ids)
    return (dist.reshape(-1, 3) < width).any(1)


def waist_drop(garment: Garment, body: Body) -> float | None:
    """How far [m] the waist edge rests below its designed height (median over its vertices;
    None: no waist edge). Designed: the pattern's own heights (the project's patterns), or a
    specification's placement moved onto the body (:func:`place_stitched`'s waist offset)."""
    pattern = garment.pattern
    if pattern.category not in WAISTED:
        return None
    dist = waist_distance(pattern, garment.face_uv, garment.panel_ids)
    on = np.flatnonzero(dist < 1e-7)
    if len(on) == 0:
        return None
    corner_panel = np.repeat(garment.panel_ids, 3)[on]
    uv = garment.face_uv.reshape(-1, 2)[on]
    if pattern.stitches is None:
        designed = uv[:, 1]
    else:
        shift = (measure(body).waist_y - FRAMES[pattern.frame][0] if pattern.frame in FRAMES
                 else 0.0)
        designed = np.array([placed(pattern.panels[k], q[None])[0, 1]
                             for k, q in zip(corner_panel, uv)]) + shift
    rested = garment.rest_positions[garment.faces.reshape(-1)[on], 1]
    return float(np.median(designed - rested))


REST_CHECKS = 3
"""Most times a drape's rest is checked by a new simulator (10 frames moving no vertex more
than ``still``), settling on from where it moved when it does not pass."""
COARSE_SPACING = 0.04
"""Mesh spacing [m] of the coarse drape that finer drapes start from."""


def hem_evenness(garment: Garment, directions: int = 16) -> float:
    """Spread [m] of a skirt's or dress's hem height around the body: the standard deviation,
    over ``directions`` equal sectors around the vertical axis through the centre of the
    garment's lowest 10 cm, of the lowest point in each of the hem (the open boundary of
    lowest mean height, each of its edges sampled 8 times, so that a sector narrower than the
    mesh spacing still holds points of it). Two flared panels hang in side "wings" (their hem
    high in front and behind), gores fall evenly around."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    x = garment.rest_positions
    edges = np.sort(garment.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    border = unique[count == 1]
    if len(border) == 0:
        raise ValueError(f"hem_evenness: the {garment.category} has no open boundary (no hem)")
    n = len(x)
    _, label = connected_components(coo_matrix((np.ones(len(border)), border.T), (n, n)),
                                    directed=False)
    loop = label[border[:, 0]]
    heights = [x[border[loop == k]][..., 1].mean() for k in np.unique(loop)]
    hem = border[loop == np.unique(loop)[int(np.argmin(heights))]]
    t = np.linspace(0.0, 1.0, 8, endpoint=False)[None, :, None]
    points = (x[hem[:, 0], None] * (1 - t) + x[hem[:, 1], None] * t).reshape(-1, 3)
    low = x[x[:, 1] < x[:, 1].min() + 0.1]
    centre = (low.max(0) + low.min(0)) / 2
    angle = np.arctan2(points[:, 0] - centre[0], points[:, 2] - centre[2])
    bins = np.minimum(((angle + np.pi) / (2 * np.pi) * directions).astype(int), directions - 1)
    return float(np.std([points[bins == b, 1].min() for b in range(directions)
                         if (bins == b).any()]))


def hem_opening(garment: Garment) -> float:
    """How far a skirt's or dress's hem opens around the body [m]: the perimeter of the convex
    hull, seen from above, of the garment's lowest 10 cm. A flare that falls around the body
    opens wide; one that collapses into flat folds at two side seams does not."""
    import cv2

    x = garment.rest_positions
    low = x[x[:, 1] < x[:, 1].min() + 0.1][:, [0, 2]].astype(np.float32)
    return float(cv2.arcLength(cv2.convexHull(low), True))


def drape(pattern: Pattern, body: Body, *, spacing: float = 0.02, material=None,
          max_iters: int = 400, settle_iterations: int = 150, settle_frames: int = 300,
          settle_damping: float = 3.0, settle_dt: float = 1.0 / 15.0, still: float = 1e-3,
          waistband: float | None = WAISTBAND_STIFFNESS, progress=None) -> Garment:
    """Sew a pattern around a rest-pose body and let it come to rest: the rest Garment.

    The panels start flat in front of and behind the body; seam springs close the seams with
    gravity off, the seams are welded, and a frictionless static solve takes the sewn garment
    down onto the body. It then settles in the simulator it will be animated with (friction on):
    first with extra damping (``settle_damping`` [1/s]) and frames of ``settle_dt`` [s] (twice the
    animation's by default: implicit Euler is stable there, and the settling takes fewer
    frames), then with the simulator's own damping at 30 fps, each until no vertex moves more
    than ``still`` [m] over 10 frames (or for ``settle_frames`` frames). The second phase
    catches what the extra damping only slows down (a fold about to snap onto the body). A new
    simulator then checks the rest (:data:`REST_CHECKS`), so that animating the result from
    rest, nothing moves until the body does. (Most drapes come to rest
    within 150 frames of each; skirt templates graded to a snug waist slide and swing into
    place for 226-252, and were still moving 3-6 mm over 10 frames at a cap of 150.)

    A mesh finer than :data:`COARSE_SPACING` is not sewn from flat panels: the garment is draped
    at that spacing first, and the fine mesh starts from it, each vertex placed by its pattern
    coordinates in the coarse panel's triangles, so that most of the slow, garment-wide settling
    (sliding and swinging) is done on a few hundred vertices.

    A waistband (:func:`waistband_faces`) is ``waistband`` times stiffer than the rest (None:
    no waistband, every face of the material).

    ``progress(stage, i, n, value)`` is called with stage "sewing" (value: the largest seam gap
    [m]) and "settling" (value: the largest motion over the last 10 frames [m]); stages of the
    coarse drape end in " (coarse)".
    """
    material = material or sim.Material.snug()
    collider = body.collider(query_radius=0.05)
    sewing = sew(pattern, spacing)
    coarse = None
    if spacing < COARSE_SPACING * 0.99:
        coarse = drape(pattern, body, spacing=COARSE_SPACING, material=material,
                       max_iters=max_iters, settle_iterations=settle_iterations,
                       settle_frames=settle_frames, settle_damping=settle_damping,
                       settle_dt=settle_dt, still=still, waistband=waistband,
                       progress=None if progress is None else
                       (lambda stage, *args: progress(f"{stage} (coarse)", *args)))
        pos, faces, face_uv, uv, seam_edges = weld(sewing, np.zeros((len(sewing.points), 3)))
        pos = _transfer(coarse, faces, face_uv, sewing.panel_ids)
        it, gap = 0, coarse.report["largest_seam_gap_before_welding"]
    else:
        x, it, gap = _sew_closed(sewing, pattern, body, collider, material, max_iters, progress)
        pos, faces, face_uv, uv, seam_edges = weld(sewing, x)
    stiffness = None
    if waistband is not None:
        band = waistband_faces(pattern, face_uv, sewing.panel_ids)
        if band.any():
            stiffness = np.where(band, float(waistband), 1.0)
    garment_cloth = sim.Cloth.from_pattern(uv, faces, material=material, face_uv=face_uv,
                                           face_stiffness=stiffness)
    static_iterations = 0
    if coarse is None:  # the coarse drape's positions are already on the body
        static = sim.Simulator(garment_cloth, pos, collider, friction=0.0)
        static.solve_static(max_iters=settle_iterations, sweeps=8, tol=1e-5)
        pos, static_iterations = static.x, static.static_iterations
    rest, settle, frames, windows, checks = _settle_to_rest(
        garment_cloth, pos, collider, settle_frames, settle_damping, settle_dt, still, progress)
    report = {
        "sewing_iterations": it, "largest_seam_gap_before_welding": gap,
        "coarse_vertices": coarse.vertex_count if coarse is not None else None,
        "settle_iterations": static_iterations,
        "settle_frames": frames,
        "settle_motion_last_10_frames_m": windows[-1],
        "rest_checks": checks,
        "vertices": len(rest), "faces": len(faces),
        "largest_penetration": float(settle.penetration().max()),
        "pattern_area": pattern.area,
        "draped_area": float(_area(rest, faces)),
        "largest_angle_pattern_deg": float(triangle_angles(
            face_uv.reshape(-1, 2), np.arange(3 * len(faces)).reshape(-1, 3)).max()),
    }
    report["area_ratio"] = report["draped_area"] / report["pattern_area"]
    report["waistband_faces"] = 0 if stiffness is None else int((stiffness != 1.0).sum())
    return Garment(category=pattern.category, faces=faces, uv=uv, face_uv=face_uv,
                   panel_ids=sewing.panel_ids, panel_names=tuple(p.name for p in pattern.panels),
                   seam_edges=seam_edges, rest_positions=rest, positions=rest.copy(),
                   pattern=pattern, report=report, face_stiffness=stiffness)


def _sew_closed(sewing: _Sewing, pattern: Pattern, body: Body, collider, material,
                max_iters: int, progress) -> tuple[np.ndarray, int, float]:
    """:func:`drape`'s sewing: the flat panels placed around the body, the seam springs
    closing the seams with gravity off; (positions, iterations, largest seam gap [m])."""
    x0 = place(sewing, body) if pattern.stitches is None else \
        place_stitched(sewing, pattern, body)
    cloth = sim.Cloth.from_pattern(sewing.points, sewing.faces, material=material)
    s = sim.Simulator(cloth, x0, collider, seams=sewing.seams, gravity=0.0,
                      seam_stiffness=2e3, friction=0.0)
    gap, it, best, stalled = float("inf"), 0, float("inf"), 0
    seam_k = 2e3
    for it in range(1, max_iters + 1):
        s.solve_static(max_iters=1, sweeps=8, step=0.05)
        gap = float(s.seam_gaps().max())
        if progress is not None:
            progress("sewing", it, max_iters, gap)
        if gap < 5e-4:
            break
        # a specification's seam that the cloth holds open (a gathered side pulling back)
        # stalls at a gap set by the springs' stiffness: stiffen them when it stalls
        stalled = stalled + 1 if gap > 0.99 * best else 0
        best = min(best, gap)
        if pattern.stitches is not None and stalled >= 50 and seam_k < 1e5:
            seam_k *= 5.0
            s = sim.Simulator(cloth, s.x.numpy(), collider, seams=sewing.seams,
                              gravity=0.0, seam_stiffness=seam_k, friction=0.0)
            stalled, best = 0, gap
    return s.x.numpy(), it, gap


def _settle_to_rest(cloth, pos, collider, settle_frames: int, settle_damping: float,
                    settle_dt: float, still: float, progress):
    """:func:`drape`'s settling: with extra damping, then at the simulator's own, each until
    10 frames move no vertex more than ``still``; then the rest checked by new simulators.
    Returns (rest positions, the last simulator, frames per phase, the last 10 frames' motion
    per damped phase, checks run)."""
    frames, windows = [], []
    for damping in (settle_damping, None):
        settle = sim.Simulator(cloth, pos, collider,
                               dt=1.0 / 30.0 if damping is None else settle_dt,
                               **({} if damping is None else {"damping": damping}))
        recent = [settle.x.numpy().copy()]
        window = float("inf")
        for frame in range(1, settle_frames + 1):
            settle.step()
            recent = recent[-9:] + [settle.x.numpy().copy()]
            if frame >= 10:
                window = float(np.linalg.norm(recent[-1] - recent[0], axis=1).max())
            if progress is not None:
                progress("settling", frame, settle_frames, window)
            if window < still:
                break
        pos = settle.x
        frames.append(settle.frame)
        windows.append(window)
    rest = settle.x.numpy().copy()
    # at rest for the simulator it will be animated with, which starts with fresh contact
    # state: a vertex the running simulator holds in a tight crease (an armpit) may snap out
    # of it in a new one's first frames; then settling goes on from there
    checks = 0
    for checks in range(1, REST_CHECKS + 1):
        settle = sim.Simulator(cloth, rest, collider, dt=1.0 / 30.0)
        for _ in range(10):
            settle.step()
        moved = float(np.linalg.norm(settle.x.numpy() - rest, axis=1).max())
        if moved < still:
            break
        recent = [settle.x.numpy().copy()]
        for frame in range(1, settle_frames + 1):
            settle.step()
            recent = recent[-9:] + [settle.x.numpy().copy()]
            if frame >= 10 and np.linalg.norm(recent[-1] - recent[0], axis=1).max() < still:
                break
        frames.append(settle.frame)
        rest = settle.x.numpy().copy()
    return rest, settle, frames, windows, checks


def _transfer(coarse: Garment, faces: np.ndarray, face_uv: np.ndarray,
              panel_ids: np.ndarray) -> np.ndarray:
    """3D positions (V, 3) of a finer mesh of the same pattern, from a draped coarse garment.

    Each face corner is located by its pattern coordinates among the coarse triangles of its own
    panel (the one containing it, or for a point just outside the coarse boundary polygon the
    nearest by barycentric coordinates, extrapolated linearly) and takes the barycentric blend of
    that triangle's draped corners; a vertex is the mean of its corners (a welded seam vertex has
    one on each panel, which agree up to the coarse seam's discretisation).
    """
    corners = face_uv.reshape(-1, 2)
    corner_panel = np.repeat(panel_ids, 3)
    out = np.zeros((len(corners), 3))
    for p in np.unique(corner_panel):
        sel = np.flatnonzero(corner_panel == p)
        tri = np.flatnonzero(coarse.panel_ids == p)
        if len(tri) == 0:
            raise ValueError(f"pattern {coarse.category}: panel {p} has no coarse triangles")
        a, b, c = (coarse.face_uv[tri, k] for k in range(3))   # (T, 2) each
        e1, e2 = b - a, c - a
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]        # (T,)
        xyz = coarse.rest_positions[coarse.faces[tri]]         # (T, 3, 3)
        for chunk in np.array_split(sel, max(1, len(sel) * len(tri) // 2_000_000 + 1)):
            d = corners[chunk, None, :] - a[None]              # (n, T, 2)
            w1 = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
            w2 = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
            w0 = 1.0 - w1 - w2
            best = np.minimum(np.minimum(w0, w1), w2).argmax(axis=1)
            rows = np.arange(len(chunk))
            w = np.stack([w0[rows, best], w1[rows, best], w2[rows, best]], axis=1)
            out[chunk] = np.einsum("nk,nkd->nd", w, xyz[best])
    n = int(faces.max()) + 1
    pos = np.zeros((n, 3))
    np.add.at(pos, faces.reshape(-1), out)
    return pos / np.bincount(faces.reshape(-1), minlength=n)[:, None]


def _area(x, faces):
    return 0.5 * np.linalg.norm(np.cross(x[faces[:, 1]] - x[faces[:, 0]],
                                         x[faces[:, 2]] - x[faces[:, 0]]), axis=1).sum()


def make_garment(category: str, body: Body, *, seed=None, spacing: float = 0.02, progress=None,
                 **design) -> Garment:
    """Design (by seed and/or parameters), mesh, sew and drape a garment on a rest-pose body."""
    return drape(make_pattern(category, measure(body), seed=seed, **design), body,
                 spacing=spacing, progress=progress)
