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
    closest_point_triangle_f = (collision_kernels(wp.float32).closest_point_triangle
                                if scalar != wp.float32 else None)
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

    if closest_point_triangle_f is None:
        closest_point_triangle_f = closest_point_triangle

    @wp.func
    def signed_distance(x: vec3, a: vec3, b: vec3, c: vec3, sign: scalar):
        """Signed distance d from x to triangle abc, its gradient n, and curv such that
        d^2 d/dx^2 = curv (I - n n^T).

        When the closest point lies inside the face, d is the distance to the face's plane along
        its outward normal: it goes through 0 as x crosses the face, so a vertex that passes
        through the surface within one step is still pushed back out (with the query's side held
        fixed, |x - p| would grow again on the far side and push it further in). When the
        closest point is on an edge or a corner, d = sign |x - p| with the side from the BVH
        query (angle-weighted pseudo-normals)."""
        p, interior = closest_point_triangle(x, a, b, c)
        diff = x - p
        dist = wp.length(diff)
        if interior == 1 or dist <= scalar(1.0e-12):
            n = wp.normalize(wp.cross(b - a, c - a))
            return wp.dot(diff, n), n, scalar(0.0)
        return sign * dist, diff * (sign / dist), sign / dist

    @wp.func
    def penetration_distance(x: vec3, a: vec3, b: vec3, c: vec3, sign: scalar):
        """Signed distance d from x to triangle abc, for the energy kernel."""
        d, n, curv = signed_distance(x, a, b, c, sign)
        return d

    @wp.func_grad(penetration_distance)
    def adj_penetration_distance(x: vec3, a: vec3, b: vec3, c: vec3, sign: scalar,
                                 adj_ret: scalar):
        """dd/dx = n, the unit direction from the closest point (envelope theorem: the closest
        point's own motion does not change d to first order); the body gets no gradient."""
        d, n, curv = signed_distance(x, a, b, c, sign)
        wp.adjoint[x] += n * adj_ret

    @wp.kernel(module="unique", enable_backward=False)
    def closest_face(
        x: wp.array(dtype=vec3),
        offset: int,
        mesh: wp.uint64,
        points: wp.array(dtype=wp.vec3f),
        body_faces: wp.array2d(dtype=wp.int32),
        radius: float,
        margin: float,
        drift: float,
        known_x: wp.array(dtype=wp.vec3f),
        known_distance: wp.array(dtype=float),
        known_drift: wp.array(dtype=float),
        known_face: wp.array(dtype=wp.int32),
        face: wp.array(dtype=wp.int32),
        sign: wp.array(dtype=scalar),
    ):
        """Closest collider face of vertex offset + tid within ``radius`` (-1 if none, or if the
        vertex is certainly farther than ``margin``), and its side (-1 inside, +1 outside).

        Two exact shortcuts from the last query of this vertex (``known_*``, at position
        ``known_x``, when the collider's accumulated motion bound was ``known_drift``):
        - the signed distance is 1-Lipschitz in x, and moves by at most the body's largest
          vertex displacement, so d(x) >= d_known - |x - known_x| - (drift - known_drift); when
          that bound exceeds ``margin`` the vertex has no contact and is not queried;
        - the face found last time bounds the distance from above, so the BVH search is limited
          to that distance, with the same answer as the full radius.
        """
        v = wp.tid() + offset
        xv = x[v]
        p = wp.vec3f(float(xv[0]), float(xv[1]), float(xv[2]))
        moved = wp.length(p - known_x[v]) + (drift - known_drift[v])
        if known_distance[v] - moved > margin + 1.0e-6:
            face[v] = -1
            sign[v] = scalar(1.0)
            return
        r = radius
        prev = known_face[v]
        if prev >= 0:
            q_prev, interior = closest_point_triangle_f(p, points[body_faces[prev, 0]],
                                                        points[body_faces[prev, 1]],
                                                        points[body_faces[prev, 2]])
            r = wp.min(radius, wp.length(p - q_prev) * 1.001 + 1.0e-6)
        q = wp.mesh_query_point_sign_normal(mesh, p, r)
        if not q.result and r < radius:
            q = wp.mesh_query_point_sign_normal(mesh, p, radius)
        known_x[v] = p
        known_drift[v] = drift
        if q.result:
            face[v] = q.face
            sign[v] = scalar(q.sign)
            known_face[v] = q.face
            c, interior = closest_point_triangle_f(p, points[body_faces[q.face, 0]],
                                                   points[body_faces[q.face, 1]],
                                                   points[body_faces[q.face, 2]])
            known_distance[v] = q.sign * wp.length(p - c)
        else:
            face[v] = -1
            sign[v] = scalar(1.0)
            known_face[v] = -1
            known_distance[v] = radius

    @wp.struct
    class Contact:
        """The body's surface and what the last query found of each cloth vertex: the body's
        vertices and faces, each vertex's contact face (-1: none) and side, the margin [m]."""

        body: wp.array(dtype=vec3)
        body_faces: wp.array2d(dtype=wp.int32)
        face: wp.array(dtype=wp.int32)
        sign: wp.array(dtype=scalar)
        margin: scalar

    @wp.kernel(module="unique")
    def collision_energy(
        x: wp.array(dtype=vec3),
        offset: int,
        contact: Contact,
        stiffness: scalar,
        energy: wp.array(dtype=scalar),
    ):
        """Penalty stiffness * relu(margin - d)^3 [J] of vertex offset + tid."""
        v = wp.tid() + offset
        f = contact.face[v]
        if f >= 0:
            body, body_faces = contact.body, contact.body_faces
            d = penetration_distance(x[v], body[body_faces[f, 0]], body[body_faces[f, 1]],
                                     body[body_faces[f, 2]], contact.sign[v])
            r = contact.margin - d
            if r > scalar(0.0):
                energy[v] = stiffness * r * r * r

    @wp.kernel(module="unique", enable_backward=False)
    def collision_gradient_hessian(
        x: wp.array(dtype=vec3),
        offset: int,
        contact: Contact,
        stiffness: scalar,
        project: int,
        grad: wp.array(dtype=vec3),
        hess: wp.array(dtype=mat33),
        distance: wp.array(dtype=scalar),
    ):
        """Accumulate the penalty gradient and Hessian block of vertex offset + tid; write its
        signed distance."""
        v = wp.tid() + offset
        f = contact.face[v]
        if f >= 0:
            body, body_faces = contact.body, contact.body_faces
            d, n, curv = signed_distance(x[v], body[body_faces[f, 0]], body[body_faces[f, 1]],
                                         body[body_faces[f, 2]], contact.sign[v])
            distance[v] = d
            r = contact.margin - d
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
                           signed_distance=signed_distance,
                           penetration_distance=penetration_distance, closest_face=closest_face,
                           Contact=Contact, collision_energy=collision_energy,
                           collision_gradient_hessian=collision_gradient_hessian)


@functools.cache
def distance_kernels(scalar) -> SimpleNamespace:
    """Plain signed-distance query of points against a collider, with its gradient (diagnostics,
    the fitter's contact term)."""
    c = common_funcs(scalar)
    vec3 = c.vec3
    ck = collision_kernels(scalar)

    @wp.kernel(module="unique", enable_backward=False)
    def point_distance(
        x: wp.array(dtype=vec3),
        mesh: wp.uint64,
        body: wp.array(dtype=vec3),
        body_faces: wp.array2d(dtype=wp.int32),
        radius: float,
        distance: wp.array(dtype=scalar),
        normal: wp.array(dtype=vec3),
    ):
        """Signed distance of each point to the surface (negative inside) and its gradient (a
        unit vector); ``radius`` and a zero vector if none of the surface is within
        ``radius``."""
        v = wp.tid()
        xv = x[v]
        q = wp.mesh_query_point_sign_normal(mesh, wp.vec3(float(xv[0]), float(xv[1]),
                                                          float(xv[2])), radius)
        if q.result:
            f = q.face
            d, n, curv = ck.signed_distance(xv, body[body_faces[f, 0]], body[body_faces[f, 1]],
                                            body[body_faces[f, 2]], scalar(q.sign))
            distance[v] = d
            normal[v] = n
        else:
            distance[v] = scalar(radius)
            normal[v] = vec3(scalar(0.0), scalar(0.0), scalar(0.0))

    return SimpleNamespace(point_distance=point_distance)
