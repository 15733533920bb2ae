"""The physics loss: strain, bending, gravity and body collision, as Warp kernels behind torch.

Dimensions: V cloth vertices, F faces, H hinges.

The forward pass launches one fused kernel over triangles (strain + gravity), one over hinges
(bending) and, with a collider, a BVH query and a penalty kernel over vertices; the backward pass
re-launches the energy kernels in Warp's adjoint mode. Launches are recorded once per cloth and
replayed on persistent buffers (see :class:`_Workspace`), which removes most of the Python cost of
a launch. Warp runs a CPU launch on the calling thread and releases the GIL, so on meshes big
enough to pay for it every element set is split in two halves, one launched from a worker thread
and one from the caller, each writing its own buffers: both cores work.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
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

TERMS: tuple[str, ...] = ("strain", "bend", "gravity", "collision")
"""Names of the physics terms, in the order they are computed."""

PARALLEL_MIN_FACES = 4000
"""Meshes with at least this many faces split their launches over two threads."""

_WORKSPACES_PER_CLOTH = 4
"""How many (precision, collider, contact constants) workspaces a cloth keeps."""


def _halves(n: int, parts: int) -> list[slice]:
    cut = [n * k // parts for k in range(parts + 1)]
    return [slice(cut[k], cut[k + 1]) for k in range(parts)]


def _size(s: slice) -> int:
    return s.stop - s.start


def _tensors(cloth: Cloth, dtype: torch.dtype) -> dict:
    """Every tensor a launch of a :class:`_Workspace` reads or writes (Warp views alias them)."""
    V, F, H = cloth.vertex_count, cloth.face_count, cloth.hinge_count

    def buf(*shape, dtype=dtype):
        return torch.zeros(shape, dtype=dtype)

    return {
        "x": buf(V, 3), "faces": cloth.faces.contiguous(),
        "dm_inv": cloth.dm_inv.to(dtype).contiguous(),
        "rest_area": cloth.strain_area.to(dtype).contiguous(),
        "weight_area": cloth.weight_area.to(dtype).contiguous(),
        "hinges": cloth.hinges.contiguous(),
        "rest_angle": cloth.hinge_rest_angle.to(dtype).contiguous(),
        "stiffness": cloth.hinge_stiffness.to(dtype).contiguous(),
        "strain": buf(F), "gravity": buf(F), "bend": buf(H), "collision": buf(V),
        "seed_strain": buf(F), "seed_gravity": buf(F), "seed_bend": buf(H),
        "seed_collision": buf(V), "scratch_f": buf(F), "scratch_h": buf(H),
        "scratch_v": buf(V), "face": buf(V, dtype=torch.int32), "sign": buf(V),
        "distance": buf(V),
        # what the last contact query learnt of each vertex (see closest_face)
        "known_x": buf(V, 3, dtype=torch.float32),
        "known_distance": torch.full((V,), -float("inf")),
        "known_drift": buf(V, dtype=torch.float32),
        "known_face": torch.full((V,), -1, dtype=torch.int32),
    }


class _Workspace:
    """Persistent buffers and recorded launches for one cloth, precision, collider and contact
    constants. Evaluations on one workspace are serialised by its lock."""

    def __init__(self, cloth: Cloth, collider: Collider | None, dtype: torch.dtype,
                 margin: float, stiffness: float, parts: int) -> None:
        self.lock = threading.Lock()
        self.cloth, self.collider, self.dtype = cloth, collider, dtype
        s = self.scalar = scalar_type(dtype)
        vec3, mat33 = vec3_type(s), wp.types.matrix((3, 3), s)
        tk, hk, ck = triangle_kernels(s), hinge_kernels(s), collision_kernels(s)
        V, F, H = cloth.vertex_count, cloth.face_count, cloth.hinge_count
        m = cloth.material

        def buf(*shape, dtype=dtype):
            return torch.zeros(shape, dtype=dtype)

        self.t = t = _tensors(cloth, dtype)
        self.adj_x = [buf(V, 3) for _ in range(parts)]
        self.grad = [buf(V, 3) for _ in range(parts)]
        self.hess = [buf(V, 3, 3) for _ in range(parts)]
        xw = warp_view(t["x"], vec3)
        mat22 = wp.types.matrix((2, 2), s)
        contact = None
        if collider is not None:
            contact = ck.Contact()
            contact.body, contact.body_faces = collider.points(dtype)[0], collider.faces_wp
            contact.face, contact.sign = warp_view(t["face"], wp.int32), warp_view(t["sign"], s)
            contact.margin = s(margin)

        def rec(kernel, dim, inputs, outputs, adj_inputs=None, adj_outputs=None):
            if dim == 0:
                return None
            adjoint = adj_outputs is not None
            return wp.launch(kernel, dim, inputs=inputs, outputs=outputs,
                             adj_inputs=adj_inputs or [], adj_outputs=adj_outputs or [],
                             adjoint=adjoint, device=DEVICE, record_cmd=True)

        self.forward_cmds, self.backward_cmds, self.gradient_cmds = [], [], []
        self.queries = []
        for i, (fs, hs, vs) in enumerate(zip(_halves(F, parts), _halves(H, parts),
                                             _halves(V, parts))):
            tri = tk.Triangles()
            tri.faces, tri.dm_inv = (warp_view(t["faces"][fs], wp.int32),
                                     warp_view(t["dm_inv"][fs], mat22))
            tri.rest_area = warp_view(t["rest_area"][fs], s)
            tri.weight_area = warp_view(t["weight_area"][fs], s)
            tri.weight_density = s(GRAVITY * m.area_density)
            tri.mu, tri.lam, tri.thickness = s(m.mu), s(m.lam), s(m.thickness)
            hinge = [xw, warp_view(t["hinges"][hs], wp.int32), warp_view(t["rest_angle"][hs], s),
                     warp_view(t["stiffness"][hs], s)]
            view = {k: warp_view(t[k][sl], s) for k, sl in (
                ("strain", fs), ("gravity", fs), ("bend", hs), ("seed_strain", fs),
                ("seed_gravity", fs), ("seed_bend", hs), ("scratch_f", fs), ("scratch_h", hs))}
            adj_x, grad = warp_view(self.adj_x[i], vec3), warp_view(self.grad[i], vec3)
            hess = warp_view(self.hess[i], mat33)
            fwd = [rec(tk.triangle_energy, _size(fs), [xw, tri], [view["strain"], view["gravity"]]),
                   rec(hk.hinge_energy, _size(hs), hinge, [view["bend"]])]
            bwd = [rec(tk.triangle_energy, _size(fs), [xw, tri], [view["scratch_f"]] * 2,
                       [adj_x, tk.Triangles()],  # no adjoint but x's
                       [view["seed_strain"], view["seed_gravity"]]),
                   rec(hk.hinge_energy, _size(hs), hinge, [view["scratch_h"]],
                       [adj_x] + [None] * (len(hinge) - 1), [view["seed_bend"]])]
            grd = [rec(tk.triangle_gradient_hessian, _size(fs), [xw, tri, s(1.0), s(1.0), 1],
                       [grad, hess]),
                   rec(hk.hinge_gradient_hessian_kernel, _size(hs), hinge + [s(1.0), 1],
                       [grad, hess])]
            if contact is not None:
                vin = [xw, vs.start, contact, s(stiffness)]
                query = rec(ck.closest_face, _size(vs),
                            [xw, vs.start, collider.mesh_id, collider.points(torch.float32)[0],
                             collider.faces_wp, collider.query_radius, float(margin), 0.0,
                             warp_view(t["known_x"], wp.vec3f),
                             warp_view(t["known_distance"], wp.float32),
                             warp_view(t["known_drift"], wp.float32),
                             warp_view(t["known_face"], wp.int32)], [contact.face, contact.sign])
                self.queries.append(query)
                fwd += [query, rec(ck.collision_energy, _size(vs), vin,
                                   [warp_view(t["collision"], s)])]
                bwd.append(rec(ck.collision_energy, _size(vs), vin,
                               [warp_view(t["scratch_v"], s)],
                               [adj_x, None, ck.Contact(), None],  # no adjoint but x's
                               [warp_view(t["seed_collision"], s)]))
                grd += [query, rec(ck.collision_gradient_hessian, _size(vs), vin + [1],
                                   [grad, hess, warp_view(t["distance"], s)])]
            self.forward_cmds.append([c for c in fwd if c is not None])
            self.backward_cmds.append([c for c in bwd if c is not None])
            self.gradient_cmds.append([c for c in grd if c is not None])
        self.stiffness = float(stiffness)

    def sync_collider(self) -> None:
        """Tell the contact queries how far the body may have moved since they last ran."""
        if self.collider is not None:
            for q in self.queries:
                q.set_param_at_index(7, float(self.collider.drift))

    def run(self, cmds: list[list]) -> None:
        """Replay each chunk's commands, the first chunk on the worker thread when there are two."""
        if len(cmds) == 1:
            for c in cmds[0]:
                c.launch()
            return

        def chunk(i):
            for c in cmds[i]:
                c.launch()

        future = worker_pool().submit(chunk, 0)
        for i in range(1, len(cmds)):
            chunk(i)
        future.result()

    def set_gradient_options(self, w: dict, project: bool) -> None:
        """Term weights and projection flag of the recorded gradient/Hessian launches."""
        s = self.scalar
        for cmds in self.gradient_cmds:
            for c in cmds:
                key = c.kernel.key
                if "triangle_gradient_hessian" in key:
                    c.set_param_at_index(2, s(w["strain"]))
                    c.set_param_at_index(3, s(w["gravity"]))
                    c.set_param_at_index(4, int(project))
                elif "hinge_gradient_hessian" in key:
                    c.set_param_at_index(4, s(w["bend"]))
                    c.set_param_at_index(5, int(project))
                elif "collision_gradient_hessian" in key:
                    c.set_param_at_index(3, s(self.stiffness * w["collision"]))
                    c.set_param_at_index(4, int(project))


def _workspace(cloth: Cloth, collider, dtype, margin, stiffness) -> _Workspace:
    parallel = cloth.face_count >= PARALLEL_MIN_FACES
    key = ("workspace", dtype, id(collider) if collider is not None else None, float(margin),
           float(stiffness), 2 if parallel else 1)
    cache = cloth._cache
    ws = cache.get(key)
    if ws is None or ws.collider is not collider:
        ws = _Workspace(cloth, collider, dtype, margin, stiffness, 2 if parallel else 1)
        names = [k for k in cache if isinstance(k, tuple) and k[0] == "workspace"]
        for old in names[: max(0, len(names) - _WORKSPACES_PER_CLOTH + 1)]:
            del cache[old]
        cache[key] = ws
    return ws


class _PhysicsEnergy(torch.autograd.Function):
    """x -> (strain, bend, gravity, collision), forward by Warp kernels, backward by their
    adjoints."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, ws: _Workspace):
        t = ws.t
        with ws.lock:
            t["x"].copy_(x)
            for name in TERMS:
                t[name].zero_()
            ws.sync_collider()
            ws.run(ws.forward_cmds)
            values = tuple(t[name].sum() for name in TERMS)
            contact = (t["face"].clone(), t["sign"].clone()) if ws.collider is not None else ()
        ctx.ws = ws
        ctx.save_for_backward(x.detach(), *contact)
        return values

    @staticmethod
    def backward(ctx, *upstream):
        if not ctx.needs_input_grad[0]:
            return None, None
        ws: _Workspace = ctx.ws
        t = ws.t
        x, *contact = ctx.saved_tensors
        with ws.lock:
            t["x"].copy_(x)
            if contact:
                t["face"].copy_(contact[0])
                t["sign"].copy_(contact[1])
            for name, g in zip(TERMS, upstream):
                t["seed_" + name].fill_(float(g))
            for a in ws.adj_x:
                a.zero_()
            ws.run(ws.backward_cmds)
            grad = sum(ws.adj_x[1:], ws.adj_x[0].clone())
        return grad, None


def _check_weights(weights: dict | None) -> dict:
    weights = dict(weights or {})
    unknown = sorted(set(weights) - set(TERMS))
    if unknown:
        raise ValueError(f"weights: unknown term(s) {unknown}; expected keys among {list(TERMS)}")
    return {name: float(weights.get(name, 1.0)) for name in TERMS}


def _prepare(x, cloth: Cloth, collider, margin, collision_stiffness, weights):
    ensure_init()
    w = _check_weights(weights)
    if not margin >= 0:
        raise ValueError(f"margin: expected a distance >= 0, got {margin!r}")
    if not collision_stiffness >= 0:
        raise ValueError(f"collision_stiffness: expected a value >= 0, got {collision_stiffness!r}")
    if collider is not None and not isinstance(collider, Collider):
        raise ValueError(f"collider: expected a sim.Collider or None, got "
                         f"{type(collider).__name__}")
    x = as_positions(x, "x", vertex_count=cloth.vertex_count)
    return x, w, _workspace(cloth, collider, x.dtype, margin, collision_stiffness)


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
    x, w, ws = _prepare(x, cloth, collider, margin, collision_stiffness, weights)
    terms = dict(zip(TERMS, _PhysicsEnergy.apply(x, ws)))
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
    """Signed distance of each vertex to the collider [m], (V,), exact wherever it is below the
    margin; vertices certainly farther than the margin, or with no face within the collider's
    query radius, report that radius. None without a collider."""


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
    x, w, ws = _prepare(x, cloth, collider, margin, collision_stiffness, weights)
    t = ws.t
    with ws.lock:
        t["x"].copy_(x.detach())
        for a in (*ws.grad, *ws.hess):
            a.zero_()
        if collider is not None:
            t["distance"].fill_(collider.query_radius)
        ws.set_gradient_options(w, project)
        ws.sync_collider()
        ws.run(ws.gradient_cmds)
        grad = sum(ws.grad[1:], ws.grad[0].clone())
        hess = sum(ws.hess[1:], ws.hess[0].clone())
        distance = t["distance"].clone() if collider is not None else None
    return GradientHessian(grad, hess, distance)
