"""Membrane (St. Venant-Kirchhoff) and gravity terms per triangle, as Warp functions and kernels.

Strain energy of a triangle (plane-stress StVK, as in Narain et al. 2012 and SNUG, Santesteban et
al. 2022):  E_f = A_f h (mu tr(G^2) + lambda/2 tr(G)^2),  G = (F^T F - I) / 2,  F = Ds Dm^-1,
with Ds = [x1 - x0, x2 - x0] (3x2) and Dm the rest edge matrix in the triangle's own 2D frame.
Gravity of a triangle with lumped masses: E_f = g (rho h A_f / 3) (y0 + y1 + y2).

Kernels only: the launches and autograd live in ``sim/energy.py``.
"""

import functools
from types import SimpleNamespace

import warp as wp

from .kernels_common import common_funcs


@functools.cache
def triangle_kernels(scalar) -> SimpleNamespace:
    """Functions and kernels over triangles for one float type."""
    c = common_funcs(scalar)
    vec2, vec3, mat22, mat32, mat33 = c.vec2, c.vec3, c.mat22, c.mat32, c.mat33
    psd_project = c.psd_project

    @wp.func
    def deformation_gradient(x0: vec3, x1: vec3, x2: vec3, dm_inv: mat22):
        """F = [x1 - x0, x2 - x0] Dm^-1, (3x2)."""
        a = x1 - x0
        b = x2 - x0
        return mat32(a[0], b[0], a[1], b[1], a[2], b[2]) @ dm_inv

    @wp.func
    def stvk_stress(f: mat32, mu: scalar, lam: scalar):
        """Second Piola stress S = dpsi/dG = 2 mu G + lam tr(G) I of psi = mu tr(G^2) + lam/2 tr(G)^2."""
        g = (wp.transpose(f) @ f - wp.identity(n=2, dtype=scalar)) * scalar(0.5)
        return g * (scalar(2.0) * mu) + wp.identity(n=2, dtype=scalar) * (lam * wp.trace(g))

    @wp.func
    def stvk_density(f: mat32, mu: scalar, lam: scalar):
        """Energy density psi = mu tr(G^2) + lam/2 tr(G)^2 [Pa]."""
        g = (wp.transpose(f) @ f - wp.identity(n=2, dtype=scalar)) * scalar(0.5)
        tr = wp.trace(g)
        return mu * wp.ddot(g, g) + scalar(0.5) * lam * tr * tr

    @wp.func
    def stvk_vertex_hessian(f: mat32, stress: mat22, b: vec2, mu: scalar, lam: scalar,
                            scale: scalar):
        """Exact 3x3 block d^2 E / dx_j^2 of a triangle's StVK energy for its vertex j.

        With F = sum_j x_j b_j^T:  H_jj = scale [ (b^T S b) I + mu |b|^2 F F^T + (mu + lam) g g^T ],
        g = F b, scale = A h. Only the first term can be negative (under compression).
        """
        g = f @ b
        h = wp.identity(n=3, dtype=scalar) * wp.dot(b, stress @ b)
        h = h + (f @ wp.transpose(f)) * (mu * wp.dot(b, b)) + wp.outer(g, g) * (mu + lam)
        return h * scale

    @wp.struct
    class Triangles:
        """The strain elements and their weight: faces, inverse rest matrices, the areas that
        weigh the strain (rest area times the face's stiffness multiplier) and the weight (times
        its density multiplier), g rho h [N/m^3 m], the Lame parameters and the thickness."""

        faces: wp.array2d(dtype=wp.int32)
        dm_inv: wp.array(dtype=mat22)
        rest_area: wp.array(dtype=scalar)
        weight_area: wp.array(dtype=scalar)
        weight_density: scalar
        mu: scalar
        lam: scalar
        thickness: scalar

    @wp.kernel(module="unique")
    def triangle_energy(
        x: wp.array(dtype=vec3),
        tri: Triangles,
        strain: wp.array(dtype=scalar),
        gravity: wp.array(dtype=scalar),
    ):
        """Per-face strain energy [J] and gravitational potential [J]."""
        f = wp.tid()
        x0 = x[tri.faces[f, 0]]
        x1 = x[tri.faces[f, 1]]
        x2 = x[tri.faces[f, 2]]
        area = tri.rest_area[f]
        strain[f] = area * tri.thickness * stvk_density(
            deformation_gradient(x0, x1, x2, tri.dm_inv[f]), tri.mu, tri.lam)
        gravity[f] = tri.weight_density * tri.weight_area[f] / scalar(3.0) * (x0[1] + x1[1] + x2[1])

    @wp.kernel(module="unique", enable_backward=False)
    def triangle_gradient_hessian(
        x: wp.array(dtype=vec3),
        tri: Triangles,
        strain_weight: scalar,
        gravity_weight: scalar,
        project: int,
        grad: wp.array(dtype=vec3),
        hess: wp.array(dtype=mat33),
    ):
        """Accumulate weighted strain + gravity gradients and strain Hessian blocks per vertex."""
        f = wp.tid()
        i0 = tri.faces[f, 0]
        i1 = tri.faces[f, 1]
        i2 = tri.faces[f, 2]
        dmi = tri.dm_inv[f]
        area = tri.rest_area[f]
        mu, lam = tri.mu, tri.lam
        deform = deformation_gradient(x[i0], x[i1], x[i2], dmi)
        stress = stvk_stress(deform, mu, lam)
        first_piola = deform @ stress
        scale = area * tri.thickness * strain_weight
        b1 = vec2(dmi[0, 0], dmi[0, 1])
        b2 = vec2(dmi[1, 0], dmi[1, 1])
        b0 = -(b1 + b2)
        up = vec3(scalar(0.0), tri.weight_density * tri.weight_area[f] / scalar(3.0) *
                  gravity_weight, scalar(0.0))
        wp.atomic_add(grad, i0, first_piola @ b0 * scale + up)
        wp.atomic_add(grad, i1, first_piola @ b1 * scale + up)
        wp.atomic_add(grad, i2, first_piola @ b2 * scale + up)
        h0 = stvk_vertex_hessian(deform, stress, b0, mu, lam, scale)
        h1 = stvk_vertex_hessian(deform, stress, b1, mu, lam, scale)
        h2 = stvk_vertex_hessian(deform, stress, b2, mu, lam, scale)
        if project != 0:
            # only the isotropic term (b^T S b) I can be negative: project just those blocks
            if wp.dot(b0, stress @ b0) < scalar(0.0):
                h0 = psd_project(h0)
            if wp.dot(b1, stress @ b1) < scalar(0.0):
                h1 = psd_project(h1)
            if wp.dot(b2, stress @ b2) < scalar(0.0):
                h2 = psd_project(h2)
        wp.atomic_add(hess, i0, h0)
        wp.atomic_add(hess, i1, h1)
        wp.atomic_add(hess, i2, h2)

    return SimpleNamespace(deformation_gradient=deformation_gradient, stvk_stress=stvk_stress,
                           stvk_density=stvk_density, stvk_vertex_hessian=stvk_vertex_hessian,
                           Triangles=Triangles, triangle_energy=triangle_energy,
                           triangle_gradient_hessian=triangle_gradient_hessian)
