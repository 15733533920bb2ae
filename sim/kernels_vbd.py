"""Vertex Block Descent (Chen, Macklin et al., SIGGRAPH 2024) sweeps on the physics energies.

One implicit-Euler step minimises the incremental potential
  G(x) = sum_v m_v / (2 h^2) |x_v - y_v|^2 + E_strain + E_bend + E_gravity + E_contact + E_seam,
y = x_t + h v_t. VBD visits the vertices in turn and takes, for each, one Newton step on G with
the others held fixed: x_v += H_vv^-1 f_v, with f_v = -dG/dx_v and H_vv a PSD approximation of
d^2G/dx_v^2 built from the same element formulas as the physics loss (``kernels_strain``,
``kernels_bend``, ``kernels_collision``). On the CPU a Warp launch runs on one thread, so a sweep
is a plain Gauss-Seidel loop in a single launch: no graph colouring and no launch per colour.
A large mesh is split into two vertex sets that share no element and a separator between them
(``sim.solver.partition``); the two sets are swept at once on two threads, then the separator,
in the same order as one thread sweeps them all.

Contact: each vertex keeps, for the whole step, the body face found at the step's start; the
signed distance to that face is re-evaluated exactly at every visit. A vertex with no contact at
the step's start is kept within the ball the query proves clear of the body (``vbd_sweeps``).
Friction is the smoothed Coulomb model of IPC (Li et al. 2020), lagged on the current normal
force. Self-collision would add one more term to ``vertex_force_hessian``; it is not modelled
yet.
"""

import functools
from types import SimpleNamespace

import warp as wp

from .kernels_bend import hinge_kernels
from .kernels_collision import collision_kernels
from .kernels_common import common_funcs
from .kernels_strain import triangle_kernels


@functools.cache
def vbd_kernels(scalar) -> SimpleNamespace:
    c = common_funcs(scalar)
    vec2, vec3, mat33 = c.vec2, c.vec3, c.mat33
    tk, hk, ck = triangle_kernels(scalar), hinge_kernels(scalar), collision_kernels(scalar)
    zero = scalar(0.0)

    @wp.struct
    class ClothArrays:
        """The cloth's constant terms: masses, strain elements (and each vertex's, CSR),
        hinges (and each vertex's), seams (each vertex's partners), material, gravity."""

        mass: wp.array(dtype=scalar)
        gravity: vec3
        faces: wp.array2d(dtype=wp.int32)
        dm_inv: wp.array(dtype=c.mat22)
        rest_area: wp.array(dtype=scalar)
        mu: scalar
        lam: scalar
        thickness: scalar
        face_start: wp.array(dtype=wp.int32)
        face_list: wp.array2d(dtype=wp.int32)
        hinges: wp.array2d(dtype=wp.int32)
        rest_angle: wp.array(dtype=scalar)
        hinge_k: wp.array(dtype=scalar)
        hinge_start: wp.array(dtype=wp.int32)
        hinge_list: wp.array2d(dtype=wp.int32)
        seam_start: wp.array(dtype=wp.int32)
        seam_list: wp.array(dtype=wp.int32)
        seam_k: scalar

    @wp.struct
    class ContactArrays:
        """The body and ground contact: the body's vertices, their motion this step and faces,
        each vertex's contact face and side, the penalty and friction, the ground plane."""

        body: wp.array(dtype=vec3)
        body_motion: wp.array(dtype=vec3)
        body_faces: wp.array2d(dtype=wp.int32)
        contact_face: wp.array(dtype=wp.int32)
        contact_sign: wp.array(dtype=scalar)
        margin: scalar
        kappa: scalar
        friction: scalar
        ground: scalar
        use_ground: int

    @wp.func
    def penalty(d: scalar, n: vec3, margin: scalar, kappa: scalar, tangent_motion: vec3,
                friction: scalar, eps_u: scalar, f: vec3, h: mat33):
        """Add the cubic penalty kappa relu(margin - d)^3 (normal n = dd/dx) and its friction
        force to (f, h). tangent_motion is the vertex's motion relative to the surface this step."""
        r = margin - d
        if r > zero:
            lam = scalar(3.0) * kappa * r * r
            f = f + n * lam
            h = h + wp.outer(n, n) * (scalar(6.0) * kappa * r)
            if friction > zero:
                t = wp.identity(n=3, dtype=scalar) - wp.outer(n, n)
                u = t @ tangent_motion
                s = friction * lam / wp.max(wp.length(u), eps_u)
                f = f - u * s
                h = h + t * s
        return f, h

    @wp.func
    def vertex_force_hessian(
        i: int, x: wp.array(dtype=vec3), y: wp.array(dtype=vec3), x_start: wp.array(dtype=vec3),
        inertia: scalar, eps_u: scalar, cl: ClothArrays, co: ContactArrays,
    ):
        """Force f = -dG/dx_i and PSD Hessian block of the incremental potential at vertex i."""
        xi = x[i]
        m = cl.mass[i]
        f = (y[i] - xi) * (m * inertia) + cl.gravity * m
        h = wp.identity(n=3, dtype=scalar) * (m * inertia)
        for k in range(cl.face_start[i], cl.face_start[i + 1]):
            fi = cl.face_list[k, 0]
            corner = cl.face_list[k, 1]
            dmi = cl.dm_inv[fi]
            deform = tk.deformation_gradient(x[cl.faces[fi, 0]], x[cl.faces[fi, 1]],
                                             x[cl.faces[fi, 2]], dmi)
            stress = tk.stvk_stress(deform, cl.mu, cl.lam)
            b = vec2(-(dmi[0, 0] + dmi[1, 0]), -(dmi[0, 1] + dmi[1, 1]))
            if corner == 1:
                b = vec2(dmi[0, 0], dmi[0, 1])
            elif corner == 2:
                b = vec2(dmi[1, 0], dmi[1, 1])
            scale = cl.rest_area[fi] * cl.thickness
            f = f - (deform @ stress) @ b * scale
            # H = scale [(b^T S b) I + mu |b|^2 F F^T + (mu + lam) g g^T]; only the first term can
            # be negative, and it is clamped at 0 (a PSD bound cheaper than an eigen-projection)
            g = deform @ b
            hb = wp.identity(n=3, dtype=scalar) * wp.max(wp.dot(b, stress @ b), zero)
            hb = hb + (deform @ wp.transpose(deform)) * (cl.mu * wp.dot(b, b))
            h = h + (hb + wp.outer(g, g) * (cl.mu + cl.lam)) * scale
        for k in range(cl.hinge_start[i], cl.hinge_start[i + 1]):
            hi = cl.hinge_list[k, 0]
            role = cl.hinge_list[k, 1]
            theta, t = hk.dihedral_angle_and_gradient(x[cl.hinges[hi, 0]], x[cl.hinges[hi, 1]],
                                                      x[cl.hinges[hi, 2]], x[cl.hinges[hi, 3]],
                                                      role)
            kb = cl.hinge_k[hi]
            f = f - t * (kb * (theta - cl.rest_angle[hi]))
            h = h + wp.outer(t, t) * kb  # Gauss-Newton block: PSD
        fi = co.contact_face[i]
        if fi >= 0:
            b0 = co.body_faces[fi, 0]
            b1 = co.body_faces[fi, 1]
            b2 = co.body_faces[fi, 2]
            d, n, curv = ck.signed_distance(xi, co.body[b0], co.body[b1], co.body[b2],
                                            co.contact_sign[i])
            surface = (co.body_motion[b0] + co.body_motion[b1] + co.body_motion[b2]) / scalar(3.0)
            f, h = penalty(d, n, co.margin, co.kappa, (xi - x_start[i]) - surface, co.friction,
                           eps_u, f, h)
        if co.use_ground != 0:
            up = vec3(zero, scalar(1.0), zero)
            f, h = penalty(xi[1] - co.ground, up, co.margin, co.kappa, xi - x_start[i],
                           co.friction, eps_u, f, h)
        for k in range(cl.seam_start[i], cl.seam_start[i + 1]):
            f = f - (xi - x[cl.seam_list[k]]) * cl.seam_k
            h = h + wp.identity(n=3, dtype=scalar) * cl.seam_k
        return f, h

    @wp.kernel(module="unique", enable_backward=False)
    def vbd_sweeps(
        iterations: int, order: wp.array(dtype=wp.int32), begin: int, end: int,
        fixed: wp.array(dtype=wp.int32),
        x: wp.array(dtype=vec3), y: wp.array(dtype=vec3), x_start: wp.array(dtype=vec3),
        inertia: scalar, eps_u: scalar, cl: ClothArrays, co: ContactArrays, max_step: scalar,
        last_move: wp.array(dtype=scalar), known_x: wp.array(dtype=wp.vec3f),
        known_distance: wp.array(dtype=float), known_drift: wp.array(dtype=float), drift: float,
    ):
        """``iterations`` Gauss-Seidel sweeps over the free vertices among ``order[begin:end]``,
        in that order, in one thread. Each local step is capped at ``max_step`` [m];
        ``last_move[0]`` gets the largest step of the last sweep.

        A vertex that was out of contact at its last contact query (``known_*``, see
        ``closest_face``: farther than ``margin`` from the body at ``known_x``) stays, until the
        next query, within the ball around ``known_x`` that the query proves clear of the body
        to half the margin (the distance is 1-Lipschitz; the body's motion since is ``drift -
        known_drift``): a free vertex cannot step through the body's surface (into a crease, as
        the armpit's, where the face it was pushed off is not the one it crosses)."""
        for it in range(iterations):
            largest = zero
            for j in range(begin, end):
                i = order[j]
                if fixed[i] == 0:
                    f, h = vertex_force_hessian(i, x, y, x_start, inertia, eps_u, cl, co)
                    dx = wp.inverse(h) @ f
                    step = wp.length(dx)
                    if step > max_step:
                        dx = dx * (max_step / step)
                        step = max_step
                    clear = scalar(known_distance[i] - (drift - known_drift[i])) - co.margin
                    if clear > zero:
                        k = known_x[i]
                        centre = vec3(scalar(k[0]), scalar(k[1]), scalar(k[2]))
                        off = x[i] + dx - centre
                        reach = co.margin * scalar(0.5) + clear
                        if wp.length(off) > reach:
                            dx = centre + off * (reach / wp.length(off)) - x[i]
                            step = wp.length(dx)
                    x[i] = x[i] + dx
                    largest = wp.max(largest, step)
            last_move[0] = largest

    @wp.kernel(module="unique", enable_backward=False)
    def vertex_forces(
        vertex_count: int, fixed: wp.array(dtype=wp.int32),
        x: wp.array(dtype=vec3), y: wp.array(dtype=vec3), x_start: wp.array(dtype=vec3),
        inertia: scalar, eps_u: scalar, cl: ClothArrays, co: ContactArrays,
        force: wp.array(dtype=vec3),
    ):
        """The force f_v = -dG/dx_v at every vertex."""
        i = wp.tid()
        f, h = vertex_force_hessian(i, x, y, x_start, inertia, eps_u, cl, co)
        force[i] = f

    return SimpleNamespace(ClothArrays=ClothArrays, ContactArrays=ContactArrays,
                           vertex_force_hessian=vertex_force_hessian, vbd_sweeps=vbd_sweeps,
                           vertex_forces=vertex_forces)
