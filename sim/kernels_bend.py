"""Bending energy per hinge (interior edge), as Warp functions and kernels.

For the hinge with edge x1 -> x2 shared by face 0 = (x1, x2, x0) and face 1 = (x2, x1, x3):
  theta = atan2(e_hat . (n0 x n1), n0 . n1),   E = k (theta - theta_rest)^2 / 2,
  k = kb lbar^2 / (4 (A0 + A1))  (discrete shells, Grinspun et al. 2003; constants from SNUG).
The angle gradient is the classic one of Bridson et al. 2003 ("Simulation of clothing with folds
and wrinkles"); its diagonal Hessian blocks are derived here by differentiating those formulas.
"""

import functools
from types import SimpleNamespace

import warp as wp

from .kernels_common import common_funcs


@functools.cache
def hinge_kernels(scalar) -> SimpleNamespace:
    """Functions and kernels over hinges for one float type."""
    c = common_funcs(scalar)
    vec3, mat33 = c.vec3, c.mat33
    psd_project, skew = c.psd_project, c.skew

    if scalar == wp.float32:

        @wp.func
        def angle_of(y: scalar, x: scalar):
            """atan2(y, x) in float32 to about 1 ulp: octant reduction to [0, tan(pi/8)], then
            the odd degree-9 minimax polynomial of Cephes' atanf. Several times faster than the
            runtime's atan2 on the CPU."""
            ay = wp.abs(y)
            ax = wp.abs(x)
            hi = wp.max(ax, ay)
            a = wp.min(ax, ay) / wp.max(hi, scalar(1.0e-30))
            base = scalar(0.0)
            if a > scalar(0.41421356237):
                a = (a - scalar(1.0)) / (a + scalar(1.0))
                base = scalar(0.78539816340)
            z = a * a
            p = ((scalar(8.05374449538e-2) * z - scalar(1.38776856032e-1)) * z
                 + scalar(1.99777106478e-1)) * z - scalar(3.33329491539e-1)
            r = base + a + a * z * p
            if ay > ax:
                r = scalar(1.57079632679) - r
            if x < scalar(0.0):
                r = scalar(3.14159265359) - r
            if y < scalar(0.0):
                r = -r
            return r

    else:

        @wp.func
        def angle_of(y: scalar, x: scalar):
            """atan2(y, x), the runtime's double-precision version."""
            return wp.atan2(y, x)

    @wp.func
    def dihedral_angle(x0: vec3, x1: vec3, x2: vec3, x3: vec3):
        """theta = atan2(e_hat . (n0 x n1), n0 . n1) [rad]; 0 when flat.

        Both atan2 arguments are scaled by |N0| |N1| > 0 (unnormalised face normals), which leaves
        the angle unchanged and saves two normalisations: theta = atan2(e . (N0 x N1), |e| N0 . N1).
        """
        e = x2 - x1
        m0 = wp.cross(e, x0 - x1)
        m1 = wp.cross(x3 - x2, e)
        return angle_of(wp.dot(e, wp.cross(m0, m1)), wp.length(e) * wp.dot(m0, m1))

    @wp.func
    def dihedral_gradient(x0: vec3, x1: vec3, x2: vec3, x3: vec3):
        """dtheta/dx_i for the four hinge vertices (Bridson et al. 2003, this module's signs)."""
        e = x2 - x1
        le = wp.length(e)
        eh = e / le
        m0 = wp.cross(e, x0 - x1)
        m1 = wp.cross(x3 - x2, e)
        q0 = m0 / wp.dot(m0, m0)
        q1 = m1 / wp.dot(m1, m1)
        t1 = -(wp.dot(x0 - x2, eh) * q0 + wp.dot(x3 - x2, eh) * q1)
        t2 = wp.dot(x0 - x1, eh) * q0 + wp.dot(x3 - x1, eh) * q1
        return -le * q0, t1, t2, -le * q1

    @wp.func
    def dihedral_angle_and_gradient(x0: vec3, x1: vec3, x2: vec3, x3: vec3, role: int):
        """theta and dtheta/dx_role for one hinge vertex (role 0..3), sharing the cross products:
        what a vertex-centric solver needs."""
        e = x2 - x1
        le = wp.length(e)
        m0 = wp.cross(e, x0 - x1)
        m1 = wp.cross(x3 - x2, e)
        theta = angle_of(wp.dot(e, wp.cross(m0, m1)), le * wp.dot(m0, m1))
        n00 = wp.dot(m0, m0)
        n11 = wp.dot(m1, m1)
        t = m0 * (-le / n00)
        if role == 3:
            t = m1 * (-le / n11)
        elif role == 1:
            t = -(m0 * (wp.dot(x0 - x2, e) / (le * n00)) + m1 * (wp.dot(x3 - x2, e) / (le * n11)))
        elif role == 2:
            t = m0 * (wp.dot(x0 - x1, e) / (le * n00)) + m1 * (wp.dot(x3 - x1, e) / (le * n11))
        return theta, t

    @wp.func_grad(dihedral_angle)
    def adj_dihedral_angle(x0: vec3, x1: vec3, x2: vec3, x3: vec3, adj_ret: scalar):
        """Closed-form adjoint of the dihedral angle: exact, and cheaper than differentiating
        through atan2, the cross products and the length."""
        t0, t1, t2, t3 = dihedral_gradient(x0, x1, x2, x3)
        wp.adjoint[x0] += t0 * adj_ret
        wp.adjoint[x1] += t1 * adj_ret
        wp.adjoint[x2] += t2 * adj_ret
        wp.adjoint[x3] += t3 * adj_ret

    @wp.func
    def inverse_normal_jacobian(n: vec3):
        """dq/dN of q(N) = N / |N|^2: (I - 2 N N^T / |N|^2) / |N|^2."""
        nn = wp.dot(n, n)
        return (wp.identity(n=3, dtype=scalar) - wp.outer(n, n) * (scalar(2.0) / nn)) / nn

    @wp.func
    def hinge_gradient_hessian(x0: vec3, x1: vec3, x2: vec3, x3: vec3, theta_rest: scalar,
                               k: scalar):
        """Per-vertex gradient and diagonal Hessian blocks of E = k (theta - theta_rest)^2 / 2.

        Returns g0, g1, g2, g3 (each dE/dx_i) and the four exact 3x3 blocks
        d^2E/dx_i^2 = k (dtheta_i dtheta_i^T + (theta - theta_rest) d^2theta/dx_i^2), unprojected.
        """
        e = x2 - x1
        le = wp.length(e)
        eh = e / le
        proj = wp.identity(n=3, dtype=scalar) - wp.outer(eh, eh)
        m0 = wp.cross(x2 - x1, x0 - x1)
        m1 = wp.cross(x1 - x2, x3 - x2)
        q0 = m0 / wp.dot(m0, m0)
        q1 = m1 / wp.dot(m1, m1)
        jq0 = inverse_normal_jacobian(m0)
        jq1 = inverse_normal_jacobian(m1)
        a0 = wp.dot(x0 - x2, eh)
        a1 = wp.dot(x3 - x2, eh)
        c0 = wp.dot(x0 - x1, eh)
        c1 = wp.dot(x3 - x1, eh)
        t0, t1, t2, t3 = dihedral_gradient(x0, x1, x2, x3)
        # d^2theta/dx_i^2: each t_i differentiated with respect to its own vertex
        j0 = -(jq0 @ skew(e)) * le
        j3 = (jq1 @ skew(e)) * le
        da0 = -(proj @ (x0 - x2)) / le
        da1 = -(proj @ (x3 - x2)) / le
        j1 = -(wp.outer(q0, da0) + (jq0 @ skew(x0 - x2)) * a0 + wp.outer(q1, da1)
               + (jq1 @ skew(x2 - x3)) * a1)
        dc0 = (proj @ (x0 - x1)) / le
        dc1 = (proj @ (x3 - x1)) / le
        j2 = (wp.outer(q0, dc0) + (jq0 @ skew(x1 - x0)) * c0 + wp.outer(q1, dc1)
              + (jq1 @ skew(x3 - x1)) * c1)
        kd = k * (dihedral_angle(x0, x1, x2, x3) - theta_rest)
        h0 = wp.outer(t0, t0) * k + j0 * kd
        h1 = wp.outer(t1, t1) * k + j1 * kd
        h2 = wp.outer(t2, t2) * k + j2 * kd
        h3 = wp.outer(t3, t3) * k + j3 * kd
        return t0 * kd, t1 * kd, t2 * kd, t3 * kd, h0, h1, h2, h3

    @wp.kernel(module="unique")
    def hinge_energy(
        x: wp.array(dtype=vec3),
        hinges: wp.array2d(dtype=wp.int32),
        rest_angle: wp.array(dtype=scalar),
        stiffness: wp.array(dtype=scalar),
        bend: wp.array(dtype=scalar),
    ):
        """Per-hinge bending energy [J]."""
        h = wp.tid()
        theta = dihedral_angle(x[hinges[h, 0]], x[hinges[h, 1]], x[hinges[h, 2]], x[hinges[h, 3]])
        d = theta - rest_angle[h]
        bend[h] = scalar(0.5) * stiffness[h] * d * d

    @wp.kernel(module="unique", enable_backward=False)
    def hinge_gradient_hessian_kernel(
        x: wp.array(dtype=vec3),
        hinges: wp.array2d(dtype=wp.int32),
        rest_angle: wp.array(dtype=scalar),
        stiffness: wp.array(dtype=scalar),
        weight: scalar,
        project: int,
        grad: wp.array(dtype=vec3),
        hess: wp.array(dtype=mat33),
    ):
        """Accumulate the weighted bending gradient and diagonal Hessian blocks per vertex."""
        h = wp.tid()
        i0 = hinges[h, 0]
        i1 = hinges[h, 1]
        i2 = hinges[h, 2]
        i3 = hinges[h, 3]
        g0, g1, g2, g3, h0, h1, h2, h3 = hinge_gradient_hessian(
            x[i0], x[i1], x[i2], x[i3], rest_angle[h], stiffness[h] * weight)
        if project != 0:
            h0 = psd_project(h0)
            h1 = psd_project(h1)
            h2 = psd_project(h2)
            h3 = psd_project(h3)
        wp.atomic_add(grad, i0, g0)
        wp.atomic_add(grad, i1, g1)
        wp.atomic_add(grad, i2, g2)
        wp.atomic_add(grad, i3, g3)
        wp.atomic_add(hess, i0, h0)
        wp.atomic_add(hess, i1, h1)
        wp.atomic_add(hess, i2, h2)
        wp.atomic_add(hess, i3, h3)

    return SimpleNamespace(angle_of=angle_of, dihedral_angle=dihedral_angle,
                           dihedral_gradient=dihedral_gradient,
                           dihedral_angle_and_gradient=dihedral_angle_and_gradient,
                           hinge_gradient_hessian=hinge_gradient_hessian,
                           hinge_energy=hinge_energy,
                           hinge_gradient_hessian_kernel=hinge_gradient_hessian_kernel)
