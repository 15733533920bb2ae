"""Re-flattening a garment's pattern from a fitted state, and the 2D measures it uses: each
panel laid out again (as-rigid-as-possible, :func:`flatten_pattern`) so that the fitted shape is
close to the simulator's rest; the strain a state carries (:func:`carried_strain`); the
triangles a fit has collapsed (:func:`collapsed_faces`); the fit's stretch against the pattern
(:func:`pattern_stretch`). Why each choice: docs/FIT.md.

Dimensions: V vertices, F faces.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..geometry import flat_triangles, signed_areas


def pattern_stretch(garment, x: np.ndarray) -> np.ndarray:
    """Area-weighted median stretch of the state ``x`` (V, 3) along the pattern's two axes:
    (2,), the lengths of the deformation gradient's columns (1: at the pattern's length)."""
    p = np.asarray(x, np.float64)[garment.faces]
    ds = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)
    c = np.asarray(garment.face_uv, np.float64)
    dm = np.stack([c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]], axis=2)
    f = ds @ np.linalg.inv(dm)
    area = 0.5 * np.abs(np.linalg.det(dm))
    out = []
    for col in range(2):
        s = np.linalg.norm(f[:, :, col], axis=1)
        order = np.argsort(s)
        cum = np.cumsum(area[order])
        out.append(s[order][min(np.searchsorted(cum, 0.5 * cum[-1]), len(s) - 1)])
    return np.asarray(out)




FLATTEN_ITERATIONS = 30
"""Local-global iterations of :func:`flatten_pattern`."""
WAISTBAND_GRIP = 0.97
"""A re-flattened waistband's faces are shrunk to this fraction of the fitted size (each about
its centre), so that the band grips the body as the factory's bands, cut to the body's girth,
do: at the fitted length a band has no tension and the skirt slides down while settling
(docs/FIT.md)."""


def triangle_frames(garment, x: np.ndarray) -> np.ndarray:
    """Each triangle of the state ``x`` (V, 3) laid flat (:func:`~warpgarment.geometry.
    flat_triangles`, turning as its pattern face does): (F, 2, 2), its two edges from corner 0
    as columns."""
    signed = signed_areas(np.asarray(garment.face_uv, np.float64))
    q = flat_triangles(np.asarray(x, np.float64)[garment.faces], np.where(signed < 0, -1.0, 1.0))
    return np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)


def carried_strain(garment, x: np.ndarray, moved: np.ndarray, power: float = 1.0) -> np.ndarray:
    """How each triangle of ``x`` (V, 3) is stretched in ``moved`` (V, 3): (F, 2, 2), the right
    stretch tensor of the map between their flat frames (:func:`triangle_frames`) raised to
    ``power`` (symmetric, in ``x``'s frames; -1: its inverse). A triangle that ``x`` has
    crushed to a line carries none (the identity)."""
    fx = triangle_frames(garment, x)
    line = np.abs(np.linalg.det(fx)) < 1e-14  # twice the area [m^2]: a crushed triangle
    fx[line] = np.eye(2)
    a = triangle_frames(garment, moved) @ np.linalg.inv(fx)
    a[line] = np.eye(2)
    w, v = np.linalg.eigh(np.swapaxes(a, 1, 2) @ a)
    return np.einsum("fik,fk,fjk->fij", v, np.maximum(w, 1e-12) ** (0.5 * power), v)




COLLAPSED_AREA = 0.2
"""A fitted triangle with less than this fraction of its pattern area is collapsed
(:func:`collapsed_faces`)."""
COLLAPSED_ANGLE = 10.0
"""... or one with a corner under this many degrees (the priors' meshes: 20 or more)."""


def collapsed_faces(garment, x: np.ndarray, ring: bool = True) -> np.ndarray:
    """The faces (F,) bool that the state ``x`` (V, 3) has collapsed: under
    :data:`COLLAPSED_AREA` of their pattern area or with a corner under :data:`COLLAPSED_ANGLE`;
    with ``ring``, and every face sharing a corner with one (a crushed triangle's corner has
    moved its neighbours too).

    Stage B moves vertices freely, and the membrane energy (StVK) costs little when a triangle
    is crushed, so a fit can fold a few triangles flat; flattened from such a triangle, the
    pattern gets a sliver that the simulator may not integrate stably at its time step
    (docs/FIT.md, "Crushed triangles")."""
    p = np.asarray(x, np.float64)[np.asarray(garment.faces)]
    d = np.asarray(garment.face_uv, np.float64)
    area3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    area2 = np.abs(signed_areas(d))
    cos_max = np.full(len(p), -1.0)
    for k in range(3):
        a, b = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        c = np.einsum("fi,fi->f", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-18)
        cos_max = np.maximum(cos_max, c)
    out = (area3 < COLLAPSED_AREA * area2) | (cos_max > np.cos(np.radians(COLLAPSED_ANGLE)))
    if ring and out.any():
        f = np.asarray(garment.faces)
        out = np.isin(f, f[out]).any(axis=1)
    return out


def flatten_pattern(garment, x: np.ndarray, iterations: int = FLATTEN_ITERATIONS,
                    grip: float = WAISTBAND_GRIP, prestress: np.ndarray | None = None,
                    keep: np.ndarray | None = None):
    """The garment with each panel re-flattened from the fitted state ``x`` (V, 3): new pattern
    coordinates that keep the lengths and angles of ``x``'s triangles as far as a flat panel can
    (as-rigid-as-possible parameterisation: cotangent-weighted local-global iterations started at
    the panel's current coordinates, each panel on its own, its orientation kept), so that the
    fitted shape is close to the simulator's rest; and (2,) the area-weighted median stretch of
    ``x`` against the old pattern (:func:`pattern_stretch`), for the record.

    ISP's pattern comes from the latent fitted to D's occupancy and is never refined against the
    image; settled on its own pattern, a fitted garment hangs below the image (docs/FIT.md). The
    outlines are carried over by the piecewise-linear map from the old to the new coordinates.
    The faces of a waistband (``face_stiffness`` above 1) are then shrunk by ``grip`` each
    (:data:`WAISTBAND_GRIP`); the outlines keep the flattened band. ``prestress`` (F, 2, 2):
    a linear map applied to each fitted triangle in its own flat frame (:func:`triangle_frames`)
    before the flattening, e.g. :func:`carried_strain`'s inverse: the pattern then comes out
    shorter where the cloth has to be stretched to carry its weight. ``keep`` (F,) bool: faces
    whose target is their current pattern triangle instead of the fitted one (no prestress),
    e.g. :func:`collapsed_faces`: the fit says nothing of their rest metric. A fitted triangle
    crushed to a line (under a millionth of its pattern area) always is one: it has no shape to
    flatten."""
    x = np.asarray(x, np.float64)
    faces = np.asarray(garment.faces)
    old = np.asarray(garment.face_uv, np.float64)
    new = old.copy()
    pid = np.asarray(garment.panel_ids)
    p3 = x[faces]
    line = 0.5 * np.linalg.norm(np.cross(p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0]), axis=1) < (
        1e-6 * np.abs(signed_areas(old)))
    pattern_shape = line if keep is None else line | np.asarray(keep, bool)
    for p in np.unique(pid):
        sel = np.flatnonzero(pid == p)
        d = old[sel]
        q = flat_triangles(x[faces[sel]], np.where(signed_areas(d) < 0, -1.0, 1.0))
        if prestress is not None:
            # the target triangle: the fitted one mapped by ``prestress`` (F, 2, 2) in its frame
            q = np.einsum("fab,fkb->fka", prestress[sel], q)
        own = pattern_shape[sel]
        q[own] = d[own] - d[own, :1]  # kept at (a translate of) its pattern triangle
        new[sel] = _arap_panel(faces[sel], d, q, iterations)
    uv = np.asarray(garment.uv, np.float64).copy()
    # a vertex's own coordinates come from the corner that held them
    corner = np.linalg.norm(old - uv[faces], axis=2) < 1e-9
    fi, ki = np.nonzero(corner)
    uv[faces[fi, ki]] = new[fi, ki]
    panels = _carried_panels(garment, old, new)
    if garment.face_stiffness is not None and grip != 1.0:
        band = np.asarray(garment.face_stiffness) > 1.0
        centre = new[band].mean(axis=1, keepdims=True)
        new[band] = centre + (new[band] - centre) * grip
    stretch = pattern_stretch(garment, x)
    return replace(garment, uv=uv, face_uv=new,
                   pattern=replace(garment.pattern, panels=panels)), stretch


def _arap_panel(faces: np.ndarray, d: np.ndarray, q: np.ndarray, iterations: int) -> np.ndarray:
    """One panel of :func:`flatten_pattern`: new pattern coordinates (F, 3, 2) of its ``faces``
    (F, 3) whose triangles are as near rotations of the targets ``q`` (F, 3, 2) as a flat panel
    allows, from the current coordinates ``d`` (F, 3, 2); its first vertex held by a stiff
    spring (the panel keeps its place), every vertex very weakly at its start."""
    _, local = np.unique(faces, return_inverse=True)
    tri = local.reshape(-1, 3)
    n = int(tri.max()) + 1
    # the panel's coordinates per vertex (a vertex has one value within a panel)
    u = np.zeros((n, 2))
    u[tri.reshape(-1)] = d.reshape(-1, 2)
    # cotangent weight of each corner's opposite edge (clamped: obtuse corners)
    cot = np.zeros((len(tri), 3))
    for k in range(3):
        a, b = q[:, (k + 1) % 3] - q[:, k], q[:, (k + 2) % 3] - q[:, k]
        cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
        cot[:, k] = np.clip(np.einsum("fi,fi->f", a, b) / np.maximum(cross, 1e-12), 1e-3, 1e3)
    lap = np.zeros((n, n))
    for k in range(3):
        i, j, w = tri[:, (k + 1) % 3], tri[:, (k + 2) % 3], 0.5 * cot[:, k]
        np.add.at(lap, (i, j), -w)
        np.add.at(lap, (j, i), -w)
        np.add.at(lap, (i, i), w)
        np.add.at(lap, (j, j), w)
    hold = 1e3 * float(np.mean(np.diag(lap)))
    lap[0, 0] += hold
    weak = 1e-9 * hold  # a panel in pieces stays solvable
    lap[np.diag_indices(n)] += weak
    chol = np.linalg.cholesky(lap)
    pin = weak * u
    pin[0] += hold * u[0]
    for _ in range(iterations):
        # local: the rotation closest to each triangle's map from its flat 3D shape to u
        du = np.stack([u[tri[:, 1]] - u[tri[:, 0]], u[tri[:, 2]] - u[tri[:, 0]]], axis=2)
        dq = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)
        w_, _, vt = np.linalg.svd(du @ np.linalg.inv(dq))
        r = w_ @ vt
        flip = np.linalg.det(r) < 0
        w_[flip, :, 1] *= -1
        r[flip] = w_[flip] @ vt[flip]
        # global: the coordinates whose edges best match the rotated 3D edges
        rhs = np.zeros((n, 2))
        for k in range(3):
            i, j, w = tri[:, (k + 1) % 3], tri[:, (k + 2) % 3], 0.5 * cot[:, k]
            e = np.einsum("fab,fb->fa", r, q[:, (k + 1) % 3] - q[:, (k + 2) % 3])
            np.add.at(rhs, i, w[:, None] * e)
            np.add.at(rhs, j, -w[:, None] * e)
        rhs += pin
        u = np.linalg.solve(chol.T, np.linalg.solve(chol, rhs))
    return u[tri]


def _carried_panels(garment, old: np.ndarray, new: np.ndarray) -> tuple:
    """The pattern's panels with their outlines (or curves) carried by the piecewise-linear map
    from the old pattern coordinates ``old`` (F, 3, 2) to the new ones ``new``."""
    pid = np.asarray(garment.panel_ids)

    def carry(points: np.ndarray, sel: np.ndarray) -> np.ndarray:
        """Points of the old coordinates of panel faces ``sel`` mapped to the new ones."""
        a = old[sel]
        t = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
        inv = np.linalg.inv(t + 1e-15 * np.eye(2))
        lam = np.einsum("fab,pfb->pfa", inv, points[:, None, :] - a[None, :, 0])
        bary = np.concatenate([1 - lam.sum(2, keepdims=True), lam], axis=2)
        best = np.argmax(bary.min(axis=2), axis=1)
        b = np.clip(bary[np.arange(len(points)), best], 0, None)
        b /= b.sum(1, keepdims=True)
        return np.einsum("pk,pkd->pd", b, new[sel][best])

    panels = []
    for k, q_ in enumerate(garment.pattern.panels):
        name = q_.name
        idx = garment.panel_names.index(name) if name in garment.panel_names else k
        sel = np.flatnonzero(pid == idx)
        if not len(sel):
            panels.append(q_)
        elif q_.curves is not None:
            curves = tuple(carry(c, sel) for c in q_.curves)
            panels.append(replace(q_, outline=np.concatenate([c[:-1] for c in curves]),
                                  curves=curves))
        else:
            outline, labels = _carry_outline(q_, old[sel].reshape(-1, 2),
                                             new[sel].reshape(-1, 2), lambda pts: carry(pts, sel))
            panels.append(replace(q_, outline=outline, labels=labels))
    return tuple(panels)


def _carry_outline(panel, old: np.ndarray, new: np.ndarray, carry):
    """A panel's outline in new coordinates: each outline segment becomes the new positions of
    the mesh corners that lay on it (``old`` -> ``new``, (N, 2) each), so that the outline stays
    the boundary of the re-flattened faces; labels repeat over a segment's pieces."""
    o = np.asarray(panel.outline, np.float64)
    scale = float(np.ptp(o, axis=0).max())
    points, labels = [], []
    for i in range(len(o)):
        a, b = o[i], o[(i + 1) % len(o)]
        d = b - a
        t = (old - a) @ d / max(float(d @ d), 1e-24)
        off = np.linalg.norm(old - (a + np.clip(t, 0, 1)[:, None] * d), axis=1)
        on = (off < 1e-7 * scale) & (t > 1e-9) & (t < 1 - 1e-9)
        tt, idx = np.unique(np.round(t[on], 12), return_index=True)
        start = np.linalg.norm(old - a, axis=1) < 1e-7 * scale
        points.append(new[np.argmax(start)] if start.any() else carry(a[None])[0])
        points.extend(new[np.flatnonzero(on)[idx]])
        labels.extend([panel.labels[i]] * (1 + len(tt)))
    return np.asarray(points), tuple(labels)
