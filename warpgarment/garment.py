"""Garments: draping a sewn pattern on a rest-pose body (:mod:`.sewing` meshes and sews it), the
Garment it makes, its waistband, and measures of a drape (its waist's drop, its hem).

Dimensions: V vertices, F faces, E seam edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import sim

from .body.measure import measure
from .body.types import Body
from .pattern.frames import FRAMES, placed
from .pattern.grading import waist_distance
from .pattern.mesh import triangle_angles
from .pattern.pattern import WAISTBAND_WIDTH, WAISTED, Pattern, make_pattern
from .sewing import Sewing, place, sew, weld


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
    specification's placement moved onto the body (the waist offset of
    :func:`~warpgarment.sewing.place`)."""
    pattern = garment.pattern
    if pattern.category not in WAISTED:
        return None
    dist = waist_distance(pattern, garment.face_uv, garment.panel_ids)
    on = np.flatnonzero(dist < 1e-7)
    if len(on) == 0:
        return None
    corner_panel = np.repeat(garment.panel_ids, 3)[on]
    uv = garment.face_uv.reshape(-1, 2)[on]
    if pattern.front_view:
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


def _sew_closed(sewing: Sewing, pattern: Pattern, body: Body, collider, material,
                max_iters: int, progress) -> tuple[np.ndarray, int, float]:
    """:func:`drape`'s sewing: the flat panels placed around the body, the seam springs
    closing the seams with gravity off; (positions, iterations, largest seam gap [m])."""
    x0 = place(sewing, pattern, body)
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
        if not pattern.front_view and stalled >= 50 and seam_k < 1e5:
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


def settle_again(garment: Garment, body: Body, *, material=None, settle_frames: int = 300,
                 settle_damping: float = 3.0, settle_dt: float = 1.0 / 15.0,
                 still: float = 1e-3) -> Garment:
    """A draped garment whose cloth changed (its mesh re-cut into other panels,
    :func:`warpgarment.isp.canonical.cut`: the same rest metric, but new triangles and bending
    hinges, so no longer in equilibrium) brought to rest on ``body`` again as :func:`drape`
    settles (the same phases and checks); the report adds ``resettle_frames`` and
    ``resettle_move_m`` (the largest move)."""
    from dataclasses import replace

    cloth = garment.cloth(material or sim.Material.snug())
    rest, last, frames, _, checks = _settle_to_rest(
        cloth, garment.rest_positions, body.collider(query_radius=0.05), settle_frames,
        settle_damping, settle_dt, still, None)
    move = float(np.linalg.norm(rest - garment.rest_positions, axis=1).max())
    report = {**garment.report, "resettle_frames": frames, "resettle_rest_checks": checks,
              "resettle_move_m": move, "largest_penetration": float(last.penetration().max())}
    return replace(garment, rest_positions=rest, positions=rest.copy(), report=report)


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
