"""Garments: sewing a pattern's meshed panels, draping them on a rest-pose body, and the Garment.

Dimensions: V vertices, F faces, E seam edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import sim

from .body.measure import measure
from .body.types import PART_NAMES, Body
from .pattern.mesh import mesh_panel, triangle_angles
from .pattern.pattern import FREE, Pattern, make_pattern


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

    @property
    def vertex_count(self) -> int:
        return int(self.rest_positions.shape[0])

    def cloth(self, material: sim.Material | None = None) -> sim.Cloth:
        """The garment's rest data for the physics and the simulator."""
        return sim.Cloth.from_pattern(self.uv, self.faces, material=material,
                                      face_uv=self.face_uv)


@dataclass(frozen=True)
class _Sewing:
    points: np.ndarray   # (V, 2) pattern coordinates, panels side by side in one index space
    faces: np.ndarray
    panel_ids: np.ndarray
    sides: np.ndarray    # (V,) +1 front / -1 back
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
    meshes = [mesh_panel(p, spacing) for p in pattern.panels]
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
    sewing = _Sewing(
        points=np.concatenate([m.points for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        panel_ids=np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(meshes)]),
        sides=np.concatenate([np.full(len(m.points), p.side) for p, m in zip(pattern.panels,
                                                                            meshes)]),
        seams=seams, seam_edges=np.asarray(seam_edges, dtype=np.int64).reshape(-1, 2))
    _, faces, _, _, _ = _merge(sewing, np.zeros((len(sewing.points), 3)))
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts > 2).any():
        return sewing, f"{int((counts > 2).sum())} edge(s) of more than two faces"
    largest = float(triangle_angles(sewing.points, sewing.faces).max())
    if largest > MAX_ANGLE:
        return sewing, f"a triangle angle of {largest:.1f} degrees"
    return sewing, ""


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


def _merge(sewing: _Sewing, x: np.ndarray):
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


def drape(pattern: Pattern, body: Body, *, spacing: float = 0.02, material=None,
          max_iters: int = 400, settle_iterations: int = 150, settle_frames: int = 60,
          settle_damping: float = 2.0,
          progress=None) -> Garment:
    """Sew a pattern around a rest-pose body and let it settle: the rest Garment.

    The panels start flat in front of and behind the body; seam springs close the seams with
    gravity off, the seams are welded, and the sewn garment settles under gravity.
    """
    material = material or sim.Material.snug()
    sewing = sew(pattern, spacing)
    x0 = place(sewing, body)
    collider = body.collider(query_radius=0.05)
    cloth = sim.Cloth.from_pattern(sewing.points, sewing.faces, material=material)
    s = sim.Simulator(cloth, x0, collider, seams=sewing.seams, gravity=0.0, seam_stiffness=2e3,
                      friction=0.0)
    gap, it = float("inf"), 0
    for it in range(1, max_iters + 1):
        s.solve_static(max_iters=1, sweeps=8, step=0.05)
        gap = float(s.seam_gaps().max())
        if progress is not None:
            progress(it, max_iters, gap)
        if gap < 5e-4:
            break
    pos, faces, face_uv, uv, seam_edges = _merge(sewing, s.x.numpy())
    garment_cloth = sim.Cloth.from_pattern(uv, faces, material=material, face_uv=face_uv)
    # settle: first the potential alone (frictionless, so that it is a fast descent), then the
    # heavily damped dynamics of the simulator the garment will be animated with, friction on,
    # until nothing moves
    static = sim.Simulator(garment_cloth, pos, collider, friction=0.0)
    static.solve_static(max_iters=settle_iterations, sweeps=8, tol=1e-5)
    settle = sim.Simulator(garment_cloth, static.x, collider, dt=1.0 / 30.0, damping=settle_damping)
    still = 0
    for _ in range(settle_frames):
        still = still + 1 if settle.step().max_speed < 3e-3 else 0
        if still >= 3:
            break
    settle.solve_static(max_iters=30, sweeps=8, tol=1e-6)  # resolve contact to within tolerance
    rest = settle.x.numpy().copy()
    report = {
        "sewing_iterations": it, "largest_seam_gap_before_welding": gap,
        "settle_iterations": static.static_iterations,
        "settle_frames": settle.frame,
        "settle_final_speed_m_s": settle.history[-1].max_speed if settle.history else 0.0,
        "vertices": len(rest), "faces": len(faces),
        "largest_penetration": float(settle.penetration().max()),
        "pattern_area": pattern.area,
        "draped_area": float(_area(rest, faces)),
        "largest_angle_pattern_deg": float(triangle_angles(face_uv.reshape(-1, 2),
                                                           np.arange(3 * len(faces)).reshape(-1, 3)).max()),
    }
    report["area_ratio"] = report["draped_area"] / report["pattern_area"]
    return Garment(category=pattern.category, faces=faces, uv=uv, face_uv=face_uv,
                   panel_ids=sewing.panel_ids, panel_names=tuple(p.name for p in pattern.panels),
                   seam_edges=seam_edges, rest_positions=rest, positions=rest.copy(),
                   pattern=pattern, report=report)


def _area(x, faces):
    return 0.5 * np.linalg.norm(np.cross(x[faces[:, 1]] - x[faces[:, 0]],
                                         x[faces[:, 2]] - x[faces[:, 0]]), axis=1).sum()


def make_garment(category: str, body: Body, *, seed=None, spacing: float = 0.02, progress=None,
                 **design) -> Garment:
    """Design (by seed and/or parameters), mesh, sew and drape a garment on a rest-pose body."""
    return drape(make_pattern(category, measure(body), seed=seed, **design), body,
                 spacing=spacing, progress=progress)
