"""The ISP table's geometry helpers against plain reference loops."""

import numpy as np

from warpgarment.isp.data import interpolate_in_faces


def test_interpolation_in_faces_takes_each_points_first_face():
    """Against a face-by-face loop: a lattice over a grid of split squares (points on shared
    edges and corners), overlapping random triangles and a degenerate one, and points outside."""
    rng = np.random.default_rng(0)
    xs = np.linspace(0.0, 1.0, 6)
    corners = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1)
    tri = []
    for i in range(5):
        for j in range(5):
            a, b, c, d = corners[i, j], corners[i + 1, j], corners[i + 1, j + 1], corners[i, j + 1]
            tri += [(a, b, c), (a, c, d)]
    tri += [tuple(rng.uniform(-0.2, 1.2, (3, 2))) for _ in range(30)]
    tri += [((0.3, 0.3), (0.6, 0.6), (0.9, 0.9))]  # no area: never hit
    face_uv = np.array(tri, float)
    face_xyz = rng.normal(size=(len(face_uv), 3, 3))
    points = np.concatenate([np.stack(np.meshgrid(*[np.linspace(-0.3, 1.3, 33)] * 2), -1)
                             .reshape(-1, 2), rng.uniform(-0.3, 1.3, (500, 2))])

    want, want_hit = np.zeros((len(points), 3)), np.zeros(len(points), bool)
    for f, (a, b, c) in enumerate(face_uv):
        (x1, y1), (x2, y2) = b - a, c - a
        det = x1 * y2 - y1 * x2
        if abs(det) <= 1e-14:
            continue
        d = points - a
        w1 = (d[:, 0] * y2 - d[:, 1] * x2) / det
        w2 = (x1 * d[:, 1] - y1 * d[:, 0]) / det
        w = np.stack([1 - w1 - w2, w1, w2], 1)
        lo, hi = face_uv[f].min(0), face_uv[f].max(0)
        new = ((w >= -1e-9).all(1) & (points >= lo).all(1) & (points <= hi).all(1) & ~want_hit)
        want[new] = w[new] @ face_xyz[f]
        want_hit |= new
    got, hit = interpolate_in_faces(points, face_uv, face_xyz)
    np.testing.assert_array_equal(hit, want_hit)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert 0 < hit.mean() < 1
