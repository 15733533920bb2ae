"""The physics loss: strain, bending, gravity and body collision, as Warp kernels behind torch.

Dimensions: V cloth vertices, F faces, H hinges.

The forward pass launches one fused kernel over triangles (strain + gravity), one over hinges
(bending) and one over vertices (collision, after a BVH query); the backward pass re-launches
them in Warp's adjoint mode. On meshes big enough to pay for it, the triangle launch runs on a
second thread while the hinge and collision launches run on the calling one (Warp releases the
GIL), so both CPU cores work.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
import warp as wp

from ._checks import as_positions
from ._warp import DEVICE, ensure_init, scalar_type, warp_view, worker_pool
from .cloth import Cloth
from .collider import Collider
from .kernels_bend import hinge_kernels
from .kernels_collision import collision_kernels
from .kernels_common import vec3_type
from .kernels_strain import triangle_kernels
from .material import GRAVITY

TermName = Literal["strain", "bend", "gravity", "collision"]
TERMS: tuple[str, ...] = ("strain", "bend", "gravity", "collision")
"""Names of the physics terms, in the order they are computed."""

_PARALLEL_MIN_FACES = 4000
"""Meshes with at least this many faces split their launches over two threads."""


@dataclass(frozen=True)
class _Kernels:
    triangle_energy: wp.Kernel
    triangle_gradient_hessian: wp.Kernel
    hinge_energy: wp.Kernel
    hinge_gradient_hessian: wp.Kernel
    closest_face: wp.Kernel
    collision_energy: wp.Kernel
    collision_gradient_hessian: wp.Kernel

    @classmethod
    def of(cls, scalar) -> "_Kernels":
        t, h, c = triangle_kernels(scalar), hinge_kernels(scalar), collision_kernels(scalar)
        return cls(t.triangle_energy, t.triangle_gradient_hessian, h.hinge_energy,
                   h.hinge_gradient_hessian_kernel, c.closest_face, c.collision_energy,
                   c.collision_gradient_hessian)


_warm: set = set()
"""Precisions whose kernel modules are loaded; only those launch from two threads at once."""


def _cloth_arrays(cloth: Cloth, dtype: torch.dtype) -> dict:
    """Warp views of the cloth's rest data in one precision, cached on the cloth."""
    key = ("warp", dtype)
    if key not in cloth._cache:
        s = scalar_type(dtype)
        keep = {
            "faces": cloth.faces.contiguous(),
            "dm_inv": cloth.dm_inv.to(dtype).contiguous(),
            "rest_area": cloth.rest_area.to(dtype).contiguous(),
            "hinges": cloth.hinges.contiguous(),
            "rest_angle": cloth.hinge_rest_angle.to(dtype).contiguous(),
            "stiffness": cloth.hinge_stiffness.to(dtype).contiguous(),
        }
        arrays = {
            "faces": warp_view(keep["faces"], wp.int32),
            "dm_inv": warp_view(keep["dm_inv"], wp.types.matrix((2, 2), s)),
            "rest_area": warp_view(keep["rest_area"], s),
            "hinges": warp_view(keep["hinges"], wp.int32),
            "rest_angle": warp_view(keep["rest_angle"], s),
            "stiffness": warp_view(keep["stiffness"], s),
        }
        m = cloth.material
        params = {"mu": s(m.mu), "lam": s(m.lam), "thickness": s(m.thickness),
                  "weight_density": s(GRAVITY * m.area_density)}
        cloth._cache[key] = {"tensors": keep, "arrays": arrays, "params": params}
    return cloth._cache[key]


def _run(tasks: list, parallel: bool) -> list:
    """Run independent launch closures, the first on the worker thread when ``parallel``."""
    if not parallel or len(tasks) < 2:
        return [t() for t in tasks]
    future = worker_pool().submit(tasks[0])
    rest = [t() for t in tasks[1:]]
    return [future.result(), *rest]


class _Problem:
    """Everything one evaluation needs besides x: arrays, constants, collision query results."""

    def __init__(self, cloth: Cloth, collider: Collider | None, dtype: torch.dtype,
                 margin: float, stiffness: float) -> None:
        self.cloth, self.collider, self.dtype = cloth, collider, dtype
        self.scalar = scalar_type(dtype)
        self.vec3 = vec3_type(self.scalar)
        self.kernels = _Kernels.of(self.scalar)
        self.data = _cloth_arrays(cloth, dtype)
        self.margin = self.scalar(margin)
        self.stiffness = self.scalar(stiffness)
        self.parallel = cloth.face_count >= _PARALLEL_MIN_FACES and dtype in _warm
        self.face = self.sign = None

    def x_view(self, x: torch.Tensor) -> wp.array:
        return warp_view(x, self.vec3)

    def query(self, xw: wp.array) -> None:
        """Closest collider face and side of every vertex within the query radius."""
        if self.collider is None:
            return
        n = self.cloth.vertex_count
        self.face = torch.empty(n, dtype=torch.int32)
        self.sign = torch.empty(n, dtype=self.dtype)
        wp.launch(self.kernels.closest_face, n,
                  inputs=[xw, self.collider.mesh_id, self.collider.query_radius],
                  outputs=[warp_view(self.face, wp.int32), warp_view(self.sign, self.scalar)],
                  device=DEVICE)

    def triangle_inputs(self, xw):
        a, p = self.data["arrays"], self.data["params"]
        return [xw, a["faces"], a["dm_inv"], a["rest_area"], p["mu"], p["lam"], p["thickness"],
                p["weight_density"]]

    def hinge_inputs(self, xw):
        a = self.data["arrays"]
        return [xw, a["hinges"], a["rest_angle"], a["stiffness"]]

    def collision_inputs(self, xw):
        points, _ = self.collider.points(self.dtype)
        return [xw, points, self.collider.faces_wp, warp_view(self.face, wp.int32),
                warp_view(self.sign, self.scalar), self.margin, self.stiffness]


class _PhysicsEnergy(torch.autograd.Function):
    """x -> (strain, bend, gravity, collision), forward by Warp kernels, backward by their adjoints."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, problem: _Problem):
        cloth, k = problem.cloth, problem.kernels
        x = x.detach().contiguous()
        xw = problem.x_view(x)
        problem.query(xw)
        out = {
            "strain": torch.zeros(cloth.face_count, dtype=x.dtype),
            "gravity": torch.zeros(cloth.face_count, dtype=x.dtype),
            "bend": torch.zeros(cloth.hinge_count, dtype=x.dtype),
            "collision": torch.zeros(cloth.vertex_count, dtype=x.dtype),
        }
        s = problem.scalar

        def triangles():
            wp.launch(k.triangle_energy, cloth.face_count, inputs=problem.triangle_inputs(xw),
                      outputs=[warp_view(out["strain"], s), warp_view(out["gravity"], s)],
                      device=DEVICE)

        def hinges_and_contacts():
            if cloth.hinge_count:
                wp.launch(k.hinge_energy, cloth.hinge_count, inputs=problem.hinge_inputs(xw),
                          outputs=[warp_view(out["bend"], s)], device=DEVICE)
            if problem.collider is not None:
                wp.launch(k.collision_energy, cloth.vertex_count,
                          inputs=problem.collision_inputs(xw),
                          outputs=[warp_view(out["collision"], s)], device=DEVICE)

        _run([triangles, hinges_and_contacts], problem.parallel)
        _warm.add(x.dtype)
        ctx.problem = problem
        ctx.save_for_backward(x)
        return tuple(out[name].sum() for name in TERMS)

    @staticmethod
    def backward(ctx, g_strain, g_bend, g_gravity, g_collision):
        if not ctx.needs_input_grad[0]:
            return None, None
        (x,) = ctx.saved_tensors
        problem: _Problem = ctx.problem
        cloth, k, s = problem.cloth, problem.kernels, problem.scalar
        xw = problem.x_view(x)
        grads = [torch.zeros_like(x), torch.zeros_like(x)]

        def full(n, g):
            return warp_view(torch.full((n,), float(g), dtype=x.dtype), s)

        def triangles():
            dummy = [warp_view(torch.zeros(cloth.face_count, dtype=x.dtype), s) for _ in range(2)]
            wp.launch(k.triangle_energy, cloth.face_count, inputs=problem.triangle_inputs(xw),
                      outputs=dummy, adj_inputs=[problem.x_view(grads[0])] + [None] * 7,
                      adj_outputs=[full(cloth.face_count, g_strain),
                                   full(cloth.face_count, g_gravity)],
                      adjoint=True, device=DEVICE)

        def hinges_and_contacts():
            adj_x = problem.x_view(grads[1])
            if cloth.hinge_count:
                dummy = warp_view(torch.zeros(cloth.hinge_count, dtype=x.dtype), s)
                wp.launch(k.hinge_energy, cloth.hinge_count, inputs=problem.hinge_inputs(xw),
                          outputs=[dummy], adj_inputs=[adj_x, None, None, None],
                          adj_outputs=[full(cloth.hinge_count, g_bend)], adjoint=True,
                          device=DEVICE)
            if problem.collider is not None:
                dummy = warp_view(torch.zeros(cloth.vertex_count, dtype=x.dtype), s)
                wp.launch(k.collision_energy, cloth.vertex_count,
                          inputs=problem.collision_inputs(xw), outputs=[dummy],
                          adj_inputs=[adj_x] + [None] * 6,
                          adj_outputs=[full(cloth.vertex_count, g_collision)], adjoint=True,
                          device=DEVICE)

        _run([triangles, hinges_and_contacts], problem.parallel)
        return grads[0] + grads[1], None


def _check_weights(weights: dict | None) -> dict:
    weights = dict(weights or {})
    unknown = sorted(set(weights) - set(TERMS))
    if unknown:
        raise ValueError(f"weights: unknown term(s) {unknown}; expected keys among {list(TERMS)}")
    return {name: float(weights.get(name, 1.0)) for name in TERMS}


def _check_contact(margin: float, collision_stiffness: float) -> None:
    if not margin >= 0:
        raise ValueError(f"margin: expected a distance >= 0, got {margin!r}")
    if not collision_stiffness >= 0:
        raise ValueError(f"collision_stiffness: expected a value >= 0, got {collision_stiffness!r}")


def physics_energy(x, cloth: Cloth, collider: Collider | None = None, *, margin: float = 2e-3,
                   collision_stiffness: float = 2500.0,
                   weights: dict[str, float] | None = None) -> dict[str, torch.Tensor]:
    """Strain, bending, gravity and collision energies of a cloth configuration [J].

    Args:
        x: (V, 3) float positions [m], numpy or torch; float32 and float64 keep their precision,
            other dtypes become float32. Differentiable when ``x`` requires grad.
        cloth: rest data, from :meth:`Cloth.from_mesh` or :meth:`Cloth.from_pattern`.
        collider: body surface; without one the collision term is 0.
        margin: contact distance eps [m]: vertices closer than this to the body are penalised.
        collision_stiffness: kappa in kappa * relu(eps - d)^3 [J/m^3].
        weights: optional scale per term name for ``"total"``; missing names weigh 1.

    Returns:
        0-d tensors ``"strain"``, ``"bend"``, ``"gravity"``, ``"collision"`` and ``"total"`` (the
        weighted sum), in the dtype of ``x``.
    """
    ensure_init()
    w = _check_weights(weights)
    _check_contact(margin, collision_stiffness)
    x = as_positions(x, "x", vertex_count=cloth.vertex_count)
    problem = _Problem(cloth, collider, x.dtype, margin, collision_stiffness)
    values = _PhysicsEnergy.apply(x, problem)
    terms = dict(zip(TERMS, values))
    terms["total"] = sum(terms[name] * w[name] for name in TERMS)
    return terms


@dataclass(frozen=True)
class GradientHessian:
    """Per-vertex gradient and diagonal Hessian blocks of the weighted physics energy."""

    grad: torch.Tensor
    """dE/dx [N], (V, 3)."""
    hess: torch.Tensor
    """d^2E/dx_v^2 blocks [N/m], (V, 3, 3), PSD-projected per element when requested."""
    distance: torch.Tensor | None
    """Signed distance of each vertex to the collider [m], (V,); the query radius where none was
    found within it. None without a collider."""


def physics_gradient_hessian(x, cloth: Cloth, collider: Collider | None = None, *,
                             margin: float = 2e-3, collision_stiffness: float = 2500.0,
                             weights: dict[str, float] | None = None,
                             project: bool = True) -> GradientHessian:
    """Analytic per-vertex gradient and 3x3 diagonal Hessian blocks of the weighted total energy.

    This is what implicit solvers need (Newton, Vertex Block Descent). Gravity has no Hessian;
    every other element's block is projected to the nearest PSD matrix when ``project`` is set
    (StVK under compression, bending away from rest and collision off the face interior are
    indefinite). Not differentiable. Arguments as in :func:`physics_energy`.
    """
    ensure_init()
    w = _check_weights(weights)
    _check_contact(margin, collision_stiffness)
    x = as_positions(x, "x", vertex_count=cloth.vertex_count).detach()
    problem = _Problem(cloth, collider, x.dtype, margin, collision_stiffness)
    k, s = problem.kernels, problem.scalar
    xw = problem.x_view(x)
    problem.query(xw)
    proj = 1 if project else 0
    n = cloth.vertex_count
    grads = [torch.zeros((n, 3), dtype=x.dtype) for _ in range(2)]
    hesses = [torch.zeros((n, 3, 3), dtype=x.dtype) for _ in range(2)]
    mat33 = wp.types.matrix((3, 3), s)
    distance = None
    if collider is not None:
        distance = torch.full((n,), collider.query_radius, dtype=x.dtype)

    def triangles():
        wp.launch(k.triangle_gradient_hessian, cloth.face_count,
                  inputs=problem.triangle_inputs(xw) + [s(w["strain"]), s(w["gravity"]), proj],
                  outputs=[problem.x_view(grads[0]), warp_view(hesses[0], mat33)], device=DEVICE)

    def hinges_and_contacts():
        if cloth.hinge_count:
            wp.launch(k.hinge_gradient_hessian, cloth.hinge_count,
                      inputs=problem.hinge_inputs(xw) + [s(w["bend"]), proj],
                      outputs=[problem.x_view(grads[1]), warp_view(hesses[1], mat33)],
                      device=DEVICE)
        if collider is not None:
            scale = problem.scalar(collision_stiffness * w["collision"])
            inputs = problem.collision_inputs(xw)
            inputs[-1] = scale
            wp.launch(k.collision_gradient_hessian, n, inputs=inputs + [proj],
                      outputs=[problem.x_view(grads[1]), warp_view(hesses[1], mat33),
                               warp_view(distance, s)], device=DEVICE)

    _run([triangles, hinges_and_contacts], problem.parallel)
    _warm.add(x.dtype)
    return GradientHessian(grads[0] + grads[1], hesses[0] + hesses[1], distance)
