"""Independent pure-torch implementations of the physics terms, for tests and benchmarks.

Written from the formulas in the foundation issue, without reading sim's kernels: triangles'
rest frames, hinges and masses are rebuilt here from the raw rest mesh.
"""

import numpy as np
import torch

GRAVITY = 9.81


def rest_data(rest, faces, *, pattern: bool = False):
    """Dm^-1 (F,2,2), rest areas (F,) from a 3D rest mesh or a 2D pattern; float64 tensors."""
    rest = torch.as_tensor(np.asarray(rest, dtype=np.float64))
    f = torch.as_tensor(np.asarray(faces, dtype=np.int64))
    if pattern:
        rest = torch.cat([rest, torch.zeros(len(rest), 1, dtype=rest.dtype)], dim=1)
    p0, p1, p2 = rest[f[:, 0]], rest[f[:, 1]], rest[f[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    if pattern:
        dm = torch.stack([e1[:, :2], e2[:, :2]], dim=2)
    else:
        # Gram-matrix route: any 2D frame gives the same strain; take Cholesky of [e1 e2]^T [e1 e2]
        gram = torch.stack([torch.stack([(e1 * e1).sum(1), (e1 * e2).sum(1)], 1),
                            torch.stack([(e1 * e2).sum(1), (e2 * e2).sum(1)], 1)], 1)
        dm = torch.linalg.cholesky(gram).transpose(1, 2)
    area = 0.5 * torch.linalg.det(dm).abs()
    return torch.linalg.inv(dm), area


def hinges_naive(faces):
    """(opp0, a, b, opp1) for every interior edge a->b of face 0, by a dictionary walk."""
    half = {}
    for tri in np.asarray(faces).tolist():
        for k in range(3):
            half[(tri[k], tri[(k + 1) % 3])] = tri[(k + 2) % 3]
    out = []
    for (a, b), opp in half.items():
        if (b, a) in half and a < b:
            out.append((opp, a, b, half[(b, a)]))
    return np.asarray(out, dtype=np.int64).reshape(-1, 4)


def strain(x, faces, dm_inv, area, mu, lam, h):
    f = torch.as_tensor(np.asarray(faces, dtype=np.int64))
    ds = torch.stack([x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]]], dim=2)
    F = ds @ dm_inv.to(x.dtype)
    G = 0.5 * (F.transpose(1, 2) @ F - torch.eye(2, dtype=x.dtype))
    tr = G.diagonal(dim1=1, dim2=2).sum(1)
    psi = mu * (G * G).sum((1, 2)) + 0.5 * lam * tr**2
    return (area.to(x.dtype) * h * psi).sum()


def dihedral(x, hinges):
    hg = torch.as_tensor(hinges)
    x0, x1, x2, x3 = (x[hg[:, k]] for k in range(4))
    n0 = torch.nn.functional.normalize(torch.cross(x2 - x1, x0 - x1, dim=1), dim=1)
    n1 = torch.nn.functional.normalize(torch.cross(x1 - x2, x3 - x2, dim=1), dim=1)
    e = torch.nn.functional.normalize(x2 - x1, dim=1)
    return torch.atan2((e * torch.cross(n0, n1, dim=1)).sum(1), (n0 * n1).sum(1))


def bend(x, hinges, rest_x, faces, kb, *, flat: bool = False, rest_area=None, scale=None):
    """sum s kb lbar^2 / (4 (A0 + A1)) (theta - theta_rest)^2 / 2 (``scale`` s per hinge)."""
    hg = torch.as_tensor(hinges)
    rest_x = torch.as_tensor(np.asarray(rest_x, dtype=np.float64))
    if rest_x.shape[1] == 2:
        rest_x = torch.cat([rest_x, torch.zeros(len(rest_x), 1, dtype=rest_x.dtype)], 1)
    lbar = (rest_x[hg[:, 2]] - rest_x[hg[:, 1]]).norm(dim=1)
    a0 = 0.5 * torch.cross(rest_x[hg[:, 1]] - rest_x[hg[:, 0]], rest_x[hg[:, 2]] - rest_x[hg[:, 0]],
                           dim=1).norm(dim=1)
    a1 = 0.5 * torch.cross(rest_x[hg[:, 1]] - rest_x[hg[:, 3]], rest_x[hg[:, 2]] - rest_x[hg[:, 3]],
                           dim=1).norm(dim=1)
    k = kb * lbar**2 / (4 * (a0 + a1))
    if scale is not None:
        k = k * torch.as_tensor(np.asarray(scale, dtype=np.float64))
    theta0 = torch.zeros_like(lbar) if flat else dihedral(rest_x, hinges)
    d = dihedral(x, hinges) - theta0.to(x.dtype)
    return (0.5 * k.to(x.dtype) * d**2).sum()


def hinge_faces(hinges, faces):
    """The two faces of each hinge (o0, a, b, o1): those holding {o0, a, b} and {o1, a, b}."""
    index = {frozenset(map(int, f)): k for k, f in enumerate(np.asarray(faces))}
    return np.array([[index[frozenset((int(h[0]), int(h[1]), int(h[2])))],
                      index[frozenset((int(h[3]), int(h[1]), int(h[2])))]]
                     for h in np.asarray(hinges)], dtype=np.int64).reshape(-1, 2)


def vertex_masses(faces, area, vertex_count, area_density):
    f = torch.as_tensor(np.asarray(faces, dtype=np.int64))
    m = torch.zeros(vertex_count, dtype=torch.float64)
    m.index_add_(0, f.reshape(-1), (area_density * area / 3).repeat_interleave(3))
    return m


def gravity(x, masses):
    return GRAVITY * (masses.to(x.dtype) * x[:, 1]).sum()


def point_triangle_distance(x, a, b, c):
    """Unsigned distance (P, T) from points (P,3) to triangles (T,3) each, by projection and edges."""
    a, b, c = a[None], b[None], c[None]
    n = torch.cross(b - a, c - a, dim=-1)
    n = n / n.norm(dim=-1, keepdim=True)
    xp = x[:, None, :].expand(-1, a.shape[1], -1)
    a, b, c, n = (t.expand_as(xp) for t in (a, b, c, n))
    # projection onto the plane, and barycentric test
    dist_plane = ((xp - a) * n).sum(-1)
    proj = xp - dist_plane[..., None] * n

    def inside_edge(p, q):
        return (torch.cross(q - p, proj - p, dim=-1) * n).sum(-1) >= 0

    inside = inside_edge(a, b) & inside_edge(b, c) & inside_edge(c, a)

    def seg(p, q):
        d = q - p
        t = (((xp - p) * d).sum(-1) / (d * d).sum(-1)).clamp(0, 1)
        return (xp - (p + t[..., None] * d)).norm(dim=-1)

    edge = torch.minimum(torch.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return torch.where(inside, dist_plane.abs(), edge), dist_plane


def collision_exact(x, body_vertices, body_faces, margin, stiffness):
    """Penalty with the exact signed distance to a convex body, by brute force over triangles.

    The side comes from the plane of the closest triangle (exact for convex bodies).
    """
    bv = torch.as_tensor(np.asarray(body_vertices, dtype=np.float64)).to(x.dtype)
    bf = torch.as_tensor(np.asarray(body_faces, dtype=np.int64))
    dist, plane = point_triangle_distance(x, bv[bf[:, 0]], bv[bf[:, 1]], bv[bf[:, 2]])
    j = dist.argmin(dim=1)
    rows = torch.arange(len(x))
    d = torch.where(plane[rows, j] < 0, -dist[rows, j], dist[rows, j])
    return stiffness * torch.relu(margin - d).pow(3).sum()


def collision_nearest_vertex(x, body_vertices, body_normals, margin, stiffness):
    """The published code's penalty: d = n_b . (x - p_b) with p_b the nearest body vertex, found
    by brute force over all body vertices."""
    nearest = torch.cdist(x, body_vertices).argmin(dim=1)
    d = ((x - body_vertices[nearest]) * body_normals[nearest]).sum(1)
    return stiffness * torch.relu(margin - d).pow(3).sum()
