"""Small Warp helpers shared by the energy kernels, built once per float type."""

import functools
from types import SimpleNamespace

import warp as wp


def vec3_type(scalar):
    """The Warp 3-vector type of a scalar type (vec3f or vec3d)."""
    return wp.types.vector(3, scalar)


@functools.cache
def common_funcs(scalar) -> SimpleNamespace:
    """Types and helper functions for one float type (``wp.float32`` or ``wp.float64``)."""
    vec2 = wp.types.vector(2, scalar)
    vec3 = vec3_type(scalar)
    mat22 = wp.types.matrix((2, 2), scalar)
    mat32 = wp.types.matrix((3, 2), scalar)
    mat33 = wp.types.matrix((3, 3), scalar)

    @wp.func
    def psd_project(h: mat33):
        """Nearest positive semi-definite matrix of a symmetric 3x3 block (eigenvalues < 0 -> 0)."""
        sym = (h + wp.transpose(h)) * scalar(0.5)
        q, d = wp.eig3(sym)
        zero = scalar(0.0)
        d = vec3(wp.max(d[0], zero), wp.max(d[1], zero), wp.max(d[2], zero))
        return q @ wp.diag(d) @ wp.transpose(q)

    @wp.func
    def skew(v: vec3):
        """Cross-product matrix [v]x, so that [v]x w = v x w."""
        z = scalar(0.0)
        return mat33(z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z)

    return SimpleNamespace(scalar=scalar, vec2=vec2, vec3=vec3, mat22=mat22, mat32=mat32,
                           mat33=mat33, psd_project=psd_project, skew=skew)
