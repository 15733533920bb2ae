"""Small geometry shared across rooms: 2D triangle and polygon areas, points in polygons, 3D
triangles laid flat, rigid fits and as-rigid-as-possible flattening of 2D point sets.

Dimensions: F triangles, N polygon corners, P points.
"""

from __future__ import annotations

import numpy as np


def signed_areas(tri2d: np.ndarray) -> np.ndarray:
    """Signed areas of 2D triangles (F, 3, 2), positive counter-clockwise, (F,)."""
    a, b, c = tri2d[:, 0], tri2d[:, 1], tri2d[:, 2]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))


def polygon_area(p: np.ndarray) -> float:
    """Signed area of the closed polygon ``p`` (N, 2) (shoelace), positive counter-clockwise."""
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def flat_triangles(p: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Each 3D triangle of ``p`` (F, 3, 3) laid flat by an isometry, (F, 3, 2): corner 0 at
    the origin, corner 1 on +x, corner 2 on the side of ``sign`` (F,) (+1: counter-clockwise)."""
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    l1 = np.maximum(np.linalg.norm(e1, axis=1), 1e-12)
    x2 = np.einsum("fi,fi->f", e2, e1) / l1
    y2 = np.linalg.norm(np.cross(e1, e2), axis=1) / l1
    out = np.zeros(p.shape[:2] + (2,))
    out[:, 1, 0] = l1
    out[:, 2, 0], out[:, 2, 1] = x2, sign * y2
    return out


def inside_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Whether each point (P, 2) lies inside the closed polygon ``poly`` (N, 2) (even-odd rule),
    (P,) bool."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0 + 1e-300) + x0)
    return crosses.sum(1) % 2 == 1


def distance_to_outline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Each point's (P, 2) distance to the closed polygon ``poly``'s (N, 2) outline, (P,)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    t = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0, 1)
    closest = a + t[..., None] * d
    return np.linalg.norm(points[:, None] - closest, axis=-1).min(1)


def self_intersection(q: np.ndarray):
    """The first pair of non-adjacent segments of the closed polygon ``q`` that cross, or None."""
    a, b = q, np.roll(q, -1, axis=0)
    n = len(q)
    d = b - a
    # segment i vs j: solve a_i + s d_i = a_j + t d_j
    den = d[:, None, 0] * d[None, :, 1] - d[:, None, 1] * d[None, :, 0]
    r = a[None, :, :] - a[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (r[..., 0] * d[None, :, 1] - r[..., 1] * d[None, :, 0]) / den
        t = (r[..., 0] * d[:, None, 1] - r[..., 1] * d[:, None, 0]) / den
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    far = (np.abs(i - j) > 1) & (np.abs(i - j) < n - 1) & (i < j)
    eps = 1e-9  # closed segments: non-adjacent ones of a simple polygon do not even touch
    length = np.linalg.norm(d, axis=1)
    crossing = np.abs(den) > 1e-9 * length[:, None] * length[None, :]  # not parallel
    hit = far & crossing & (s >= -eps) & (s <= 1 + eps) & (t >= -eps) & (t <= 1 + eps)
    if not hit.any():
        return None
    k = np.argwhere(hit)[0]
    return int(k[0]), int(k[1])


def polyline_length(curve: np.ndarray) -> float:
    """Length of the open polyline ``curve`` (N, 2 or 3)."""
    return float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())


def rigid_fit(src: np.ndarray, dst: np.ndarray, weights=None, reflect: bool = False):
    """The rotation R (D, D) and translation t (D,) minimising sum w |R src + t - dst|^2 for
    points (N, D) in 2D or 3D (``reflect``: R may be a reflection too): (R, t, weighted RMS
    residual)."""
    w = np.ones(len(src)) if weights is None else np.asarray(weights, np.float64)
    w = w / max(w.sum(), 1e-300)
    ms, md = w @ src, w @ dst
    h = ((src - ms) * w[:, None]).T @ (dst - md)
    u, _, vt = np.linalg.svd(h)
    d = np.eye(src.shape[1])
    if not reflect and np.linalg.det(vt.T @ u.T) < 0:
        d[-1, -1] = -1
    r = vt.T @ d @ u.T
    t = md - r @ ms
    res = float(np.sqrt(w @ ((src @ r.T + t - dst) ** 2).sum(1)))
    return r, t, res


PIN = 100.0
"""Weight of an :func:`arap` pin, in units of a vertex's mean cotangent weight."""


def arap(tri: np.ndarray, target: np.ndarray, start: np.ndarray,
         iterations: int = 60, pins=None) -> np.ndarray:
    """As-rigid-as-possible flattening: 2D coordinates (n, 2) for the vertices of triangles
    ``tri`` (F, 3) whose triangles are as near rotations of ``target`` (F, 3, 2, each triangle's
    wanted shape, oriented as ``start``'s) as a flat sheet allows; cotangent-weighted
    local-global iterations from ``start`` (n, 2), which weakly holds the sheet in place.
    ``pins``: (vertices (K,), axes (K,) 0 or 1, values (K,)), coordinates held (softly, with
    :data:`PIN` times the mean cotangent weight of a vertex) at the given values."""
    from scipy.sparse import coo_matrix, diags
    from scipy.sparse.linalg import splu

    n = len(start)
    q = np.asarray(target, np.float64)
    cot = np.zeros((len(tri), 3))
    for k in range(3):
        a, b = q[:, (k + 1) % 3] - q[:, k], q[:, (k + 2) % 3] - q[:, k]
        cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
        cot[:, k] = np.clip(np.einsum("fi,fi->f", a, b) / np.maximum(cross, 1e-15), 1e-3, 1e3)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, w = tri[:, (k + 1) % 3], tri[:, (k + 2) % 3], 0.5 * cot[:, k]
        rows += [i, j, i, j]
        cols += [j, i, i, j]
        vals += [-w, -w, w, w]
    lap = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                     shape=(n, n)).tocsc()
    weak = 1e-6 * float(lap.diagonal().mean())
    u = np.asarray(start, np.float64).copy()
    pin = weak * u
    held = np.zeros((n, 2))
    if pins is not None:
        idx, axes, values = (np.asarray(x) for x in pins)
        strong = PIN * float(lap.diagonal().mean())
        np.add.at(held, (idx, axes), strong)
        np.add.at(pin, (idx, axes), strong * values.astype(np.float64))
    solves = [splu((lap + diags(weak + held[:, a], format="csc")).tocsc()) for a in (0, 1)]
    dq = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)
    dq_inv = np.linalg.inv(dq + 1e-15 * np.eye(2))
    for _ in range(iterations):
        du = np.stack([u[tri[:, 1]] - u[tri[:, 0]], u[tri[:, 2]] - u[tri[:, 0]]], axis=2)
        w_, _, vt = np.linalg.svd(du @ dq_inv)
        flip = np.linalg.det(w_ @ vt) < 0
        w_[flip, :, 1] *= -1
        r = w_ @ vt
        rhs = pin.copy()
        for k in range(3):
            i, j, w = tri[:, (k + 1) % 3], tri[:, (k + 2) % 3], 0.5 * cot[:, k]
            e = np.einsum("fab,fb->fa", r, q[:, (k + 1) % 3] - q[:, (k + 2) % 3])
            np.add.at(rhs, i, w[:, None] * e)
            np.add.at(rhs, j, -w[:, None] * e)
        u = np.stack([solves[0].solve(rhs[:, 0]), solves[1].solve(rhs[:, 1])], axis=1)
    return u


def distortion(flat: np.ndarray, target: np.ndarray) -> dict:
    """Area and edge-length distortion of flattened triangles (F, 3, 2) against their targets
    (F, 3, 2)."""
    a_f, a_t = np.abs(signed_areas(flat)), np.abs(signed_areas(target))
    lf = np.linalg.norm(flat - np.roll(flat, -1, axis=1), axis=2).reshape(-1)
    lt = np.linalg.norm(target - np.roll(target, -1, axis=1), axis=2).reshape(-1)
    e = np.abs(lf / np.maximum(lt, 1e-12) - 1)
    return {"area_distortion": float(np.abs(a_f - a_t).sum() / max(a_t.sum(), 1e-300)),
            "edge_distortion": float(e.mean()),
            "edge_distortion_p95": float(np.percentile(e, 95))}
