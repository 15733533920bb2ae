"""Body-collision penalty per cloth vertex, as Warp functions and kernels.

E = kappa * sum_v relu(margin - d_v)^3 (SNUG's cubic penalty, Santesteban et al. 2022), with d_v the
signed distance from x_v to the collider surface (negative inside). The closest face is found by a
BVH query bounded by a radius (``wp.mesh_query_point_sign_normal``, float32, no gradient); the closest
point on that face is then recomputed exactly in the kernel's precision (Ericson, "Real-Time Collision
Detection", 5.1.5), so that d is a smooth function of x for a fixed face.
"""

import functools
from types import SimpleNamespace

import warp as wp

from .kernels_common import common_funcs


@functools.cache
def collision_kernels(scalar) -> SimpleNamespace:
    """Functions and kernels over cloth vertices for one float type."""
    c = common_funcs(scalar)
    vec3, mat33 = c.vec3, c.mat33
    psd_project = c.psd_project

    @wp.func
    def closest_point_triangle(p: vec3, a: vec3, b: vec3, c: vec3):
        """Closest point to p on triangle abc, and 1 when it lies strictly inside the face, else 0."""
        zero = scalar(0.0)
        ab = b - a
        ac = c - a
        ap = p - a
        d1 = wp.dot(ab, ap)
        d2 = wp.dot(ac, ap)
        if d1 <= zero and d2 <= zero:
            return a, 0
        bp = p - b
        d3 = wp.dot(ab, bp)
        d4 = wp.dot(ac, bp)
        if d3 >= zero and d4 <= d3:
            return b, 0
        vc = d1 * d4 - d3 * d2
        if vc <= zero and d1 >= zero and d3 <= zero:
            return a + ab * (d1 / (d1 - d3)), 0
        cp = p - c
        d5 = wp.dot(ab, cp)
        d6 = wp.dot(ac, cp)
        if d6 >= zero and d5 <= d6:
            return c, 0
        vb = d5 * d2 - d1 * d6
        if vb <= zero and d2 >= zero and d6 <= zero:
            return a + ac * (d2 / (d2 - d6)), 0
        va = d3 * d6 - d5 * d4
        if va <= zero and (d4 - d3) >= zero and (d5 - d6) >= zero:
            return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), 0
        denom = scalar(1.0) / (va + vb + vc)
        return a + ab * (vb * denom) + ac * (vc * denom), 1

    @wp.func
    def signed_distance(x: vec3, a: vec3, b: vec3, c: vec3, sign: scalar):
        """Signed distance d from x to triangle abc (side from the BVH query), its gradient n, and
        curv such that d^2 d/dx^2 = curv (I - n n^T) (0 when the closest point is inside the face)."""
        p, interior = closest_point_triangle(x, a, b, c)
        diff = x - p
        dist = wp.length(diff)
        curv = scalar(0.0)
        if dist > scalar(1.0e-12):
            if interior == 0:
                curv = sign / dist
            return sign * dist, diff * (sign / dist), curv
        n = wp.normalize(wp.cross(b - a, c - a))
        return wp.dot(diff, n), n, curv

    @wp.kernel(module="unique", enable_backward=False)
    def closest_face(
        x: wp.array(dtype=vec3),
        mesh: wp.uint64,
        radius: float,
        face: wp.array(dtype=wp.int32),
        sign: wp.array(dtype=scalar),
    ):
        """Closest collider face of each vertex within ``radius`` (-1 if none), and its side
        (-1 inside, +1 outside)."""
        v = wp.tid()
        xv = x[v]
        q = wp.mesh_query_point_sign_normal(mesh, wp.vec3(float(xv[0]), float(xv[1]), float(xv[2])),
                                            radius)
        if q.result:
            face[v] = q.face
            sign[v] = scalar(q.sign)
        else:
            face[v] = -1
            sign[v] = scalar(1.0)

    @wp.kernel(module="unique")
    def collision_energy(
        x: wp.array(dtype=vec3),
        body: wp.array(dtype=vec3),
        body_faces: wp.array2d(dtype=wp.int32),
        face: wp.array(dtype=wp.int32),
        sign: wp.array(dtype=scalar),
        margin: scalar,
        stiffness: scalar,
        energy: wp.array(dtype=scalar),
    ):
        """Per-vertex penalty stiffness * relu(margin - d)^3 [J]."""
        v = wp.tid()
        f = face[v]
        if f >= 0:
            d, n, curv = signed_distance(x[v], body[body_faces[f, 0]], body[body_faces[f, 1]],
                                         body[body_faces[f, 2]], sign[v])
            r = margin - d
            if r > scalar(0.0):
                energy[v] = stiffness * r * r * r

    @wp.kernel(module="unique", enable_backward=False)
    def collision_gradient_hessian(
        x: wp.array(dtype=vec3),
        body: wp.array(dtype=vec3),
        body_faces: wp.array2d(dtype=wp.int32),
        face: wp.array(dtype=wp.int32),
        sign: wp.array(dtype=scalar),
        margin: scalar,
        stiffness: scalar,
        project: int,
        grad: wp.array(dtype=vec3),
        hess: wp.array(dtype=mat33),
        distance: wp.array(dtype=scalar),
    ):
        """Accumulate the penalty gradient and Hessian block per vertex; write the signed distance."""
        v = wp.tid()
        f = face[v]
        if f >= 0:
            d, n, curv = signed_distance(x[v], body[body_faces[f, 0]], body[body_faces[f, 1]],
                                         body[body_faces[f, 2]], sign[v])
            distance[v] = d
            r = margin - d
            if r > scalar(0.0):
                k3 = scalar(3.0) * stiffness * r * r
                nn = wp.outer(n, n)
                h = nn * (scalar(6.0) * stiffness * r)
                h = h - (wp.identity(n=3, dtype=scalar) - nn) * (k3 * curv)
                if project != 0 and curv > scalar(0.0):
                    h = psd_project(h)
                wp.atomic_add(grad, v, -n * k3)
                wp.atomic_add(hess, v, h)

    return SimpleNamespace(closest_point_triangle=closest_point_triangle,
                           signed_distance=signed_distance, closest_face=closest_face,
                           collision_energy=collision_energy,
                           collision_gradient_hessian=collision_gradient_hessian)
