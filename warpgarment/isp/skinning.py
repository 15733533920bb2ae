"""The skinning field: the body's own skinning carried into the space around it, so that any garment
point can be posed from the canonical body onto any body (shape and pose) and back.

A point x near the canonical body (Anny's default shape, rest A-pose: where every garment of the
shape prior rests) gets weights over a set of anchor vertices of the body (farthest-point samples,
about 2 cm apart): a Gaussian kernel of the distance, normalised, whose width grows with the
point's distance from the body,

    k_a(x) = exp(-(|x - b_a|^2 - d(x)^2) / (2 s(x)^2)),  s(x) = max(sigma_min, growth * d(x)),

with d(x) the distance to the nearest anchor. On the skin a point moves with the skin around it;
away from the body (a flared skirt's hem, the cloth between the legs) its weights blend the limbs
nearby, so that neighbouring points never follow different limbs with a jump (what nearest-vertex
weights do: they tear a skirt between the legs). The kernel blends the anchors' bone weights
(the body's LBS weights) and their shape offsets; a point is posed as the published method does,

    pose(x) = M_t(x) (M_c(x)^-1 x + delta(x)),   M(x) = sum_j w_j(x) G_j,

with G_j the bone transforms (rest space -> posed) of the canonical body (c) and of the target
body (t), w(x) the blended bone weights and delta(x) the blended offset from the canonical body's
rest mesh to the target's. ``unpose`` inverts it by Newton's method (exact Jacobians by autograd).

This is an exact, closed-form field rather than the published method's trained MLP: it needs no
training, costs one kernel evaluation per point, and is smooth by construction.

Dimensions: P points, A anchors, J bones.
"""

from __future__ import annotations

import numpy as np
import torch

from ..body.types import Body

ANCHORS = 4096
"""Anchor vertices of the body (farthest-point samples)."""
SIGMA_MIN = 0.02
"""Smallest kernel width [m] (on the skin)."""
GROWTH = 2.0
"""Kernel width per metre of distance from the body."""
_CHUNK = 2048


def farthest_points(points: np.ndarray, count: int) -> np.ndarray:
    """Indices (count,) of a farthest-point sampling of points (P, 3), from the point nearest the
    centroid (deterministic)."""
    count = min(int(count), len(points))
    start = int(np.argmin(((points - points.mean(0)) ** 2).sum(1)))
    picked = np.empty(count, np.int64)
    picked[0] = start
    dist = ((points - points[start]) ** 2).sum(1)
    for k in range(1, count):
        picked[k] = int(np.argmax(dist))
        dist = np.minimum(dist, ((points - points[picked[k]]) ** 2).sum(1))
    return picked


class SkinningField:
    """Skinning weights for any point near the canonical body, and posing/unposing with them.

    Args:
        canonical: the rest body every garment point is given on (its ``joint_transforms`` must
            be set, as the body models do).
        anchors: anchor vertices of the kernel.
        sigma_min, growth: the kernel width (see the module).
    """

    def __init__(self, canonical: Body, *, anchors: int = ANCHORS, sigma_min: float = SIGMA_MIN,
                 growth: float = GROWTH) -> None:
        if canonical.joint_transforms is None:
            raise ValueError("canonical: the body has no joint_transforms (make it with a body "
                             "model)")
        if not sigma_min > 0 or not growth >= 0:
            raise ValueError(f"sigma_min {sigma_min!r}, growth {growth!r}: expected a positive "
                             "width and a non-negative growth")
        self.canonical = canonical
        self.sigma_min = float(sigma_min)
        self.growth = float(growth)
        self.anchor_index = farthest_points(canonical.vertices, anchors)
        self.anchor_positions = torch.from_numpy(canonical.vertices[self.anchor_index]).double()
        joints = len(canonical.joint_transforms)
        w = np.zeros((canonical.vertex_count, joints))
        np.put_along_axis(w, canonical.skin_indices, canonical.skin_weights, axis=1)
        self.anchor_weights = torch.from_numpy(w[self.anchor_index])            # (A, J)
        self._canonical_joints = torch.from_numpy(canonical.joint_transforms[:, :3, :])

    # -- the kernel -------------------------------------------------------------------------

    def _kernel(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised kernel weights over the anchors, (P, A), differentiable in x (P, 3).

        Squared distances as |x|^2 + |a|^2 - 2 x.a (one matrix product instead of a (P, A, 3)
        difference; float64 keeps them to about 1e-15 m^2), worked on in place when no gradient
        is needed: x4 faster for a garment's points (bench/predict.py's "garment" stage)."""
        a = self.anchor_positions
        d2 = torch.addmm((x * x).sum(1, keepdim=True) + (a * a).sum(1)[None], x, a.T, alpha=-2.0)
        grad = torch.is_grad_enabled() and x.requires_grad
        d2 = d2.clamp(min=0.0) if grad else d2.clamp_(min=0.0)
        d2min = d2.min(1, keepdim=True).values
        s = torch.clamp(self.growth * torch.sqrt(d2min + 1e-18), min=self.sigma_min)
        scale = -0.5 / (s * s)
        logits = (d2 - d2min) * scale if grad else d2.sub_(d2min).mul_(scale)
        return torch.softmax(logits, dim=1)

    def weights(self, points) -> np.ndarray:
        """Bone weights (P, J) of points (P, 3) [m] on the canonical body (rows sum to 1)."""
        x = _points(points)
        out = []
        with torch.no_grad():
            for chunk in torch.split(x, _CHUNK):
                out.append(self._kernel(chunk) @ self.anchor_weights)
        return torch.cat(out).numpy() if out else np.zeros((0, self.anchor_weights.shape[1]))

    # -- posing -----------------------------------------------------------------------------

    def _target(self, body: Body):
        if body.joint_transforms is None:
            raise ValueError("body: the body has no joint_transforms (make it with a body model)")
        if body.vertex_count != self.canonical.vertex_count or \
                len(body.joint_transforms) != len(self.canonical.joint_transforms):
            raise ValueError(f"body: {body.vertex_count} vertices and "
                             f"{len(body.joint_transforms)} joints; the canonical body has "
                             f"{self.canonical.vertex_count} and "
                             f"{len(self.canonical.joint_transforms)} (another body model?)")
        offsets = body.rest_vertices - self.canonical.rest_vertices
        return (torch.from_numpy(body.joint_transforms[:, :3, :]),
                torch.from_numpy(offsets[self.anchor_index]))

    def _pose(self, x: torch.Tensor, joints_t: torch.Tensor, offsets: torch.Tensor):
        k = self._kernel(x)
        w = k @ self.anchor_weights                                           # (P, J)
        mc = torch.einsum("pj,jab->pab", w, self._canonical_joints)            # (P, 3, 4)
        mt = torch.einsum("pj,jab->pab", w, joints_t)
        rest = torch.linalg.solve(mc[:, :, :3], (x - mc[:, :, 3])[..., None])[..., 0]
        rest = rest + k @ offsets
        return torch.einsum("pab,pb->pa", mt[:, :, :3], rest) + mt[:, :, 3]

    def pose(self, points, body: Body) -> np.ndarray:
        """Points (P, 3) [m] given on the canonical body, carried onto ``body`` (any shape and
        pose of the same body model), (P, 3)."""
        x = _points(points)
        target = self._target(body)
        with torch.no_grad():
            out = [self._pose(chunk, *target) for chunk in torch.split(x, _CHUNK)]
        return torch.cat(out).numpy() if out else np.zeros((0, 3))

    def bind(self, points) -> Binding:
        """The parts of :meth:`pose` that depend only on the canonical points (P, 3): posing a
        fixed set of points (a prototype lattice, a garment's vertices) onto many bodies then
        costs two small matrix products per body."""
        x = _points(points)
        with torch.no_grad():
            k = torch.cat([self._kernel(c) for c in torch.split(x, _CHUNK)]) if len(x) else \
                torch.zeros((0, len(self.anchor_index)), dtype=torch.float64)
            w = k @ self.anchor_weights
            mc = torch.einsum("pj,jab->pab", w, self._canonical_joints)
            rest = torch.linalg.solve(mc[:, :, :3], (x - mc[:, :, 3])[..., None])[..., 0]
        return Binding(self, w, k.float(), rest)

    def unpose(self, points, body: Body, *, tol: float = 1e-9, iterations: int = 30) -> np.ndarray:
        """The canonical points x (P, 3) with ``pose(x, body)`` = points (P, 3) [m]: Newton's
        method from the inverse transform of each point's nearest posed body vertex, with step
        halving, until every residual is below ``tol`` [m] (or after ``iterations``)."""
        y = _points(points)
        target = self._target(body)
        from scipy.spatial import cKDTree

        if len(y) == 0:
            return np.zeros((0, 3))
        # start from the best of the inverse transforms of the 8 nearest posed body vertices
        _, nearest = cKDTree(body.vertices).query(y.numpy(), k=8)
        x = r = None
        for k in range(nearest.shape[1]):
            inverse = self._vertex_inverse(body, nearest[:, k])
            xk = torch.einsum("pab,pb->pa", inverse[:, :3, :3], y) + inverse[:, :3, 3]
            rk = self._residual(xk, y, target)
            if x is None:
                x, r = xk, rk
            else:
                better = rk.norm(dim=1) < r.norm(dim=1)
                x, r = torch.where(better[:, None], xk, x), torch.where(better[:, None], rk, r)
        x = torch.cat([self._newton(xc, yc, target, tol, iterations)
                       for xc, yc in zip(torch.split(x, _CHUNK), torch.split(y, _CHUNK))])
        for _ in range(3):
            # where the posed field folds (between the legs of a wide stride), Newton can stop in
            # the fold: start those points again from their converged neighbours in posed space
            done = self._residual(x, y, target).norm(dim=1) < tol
            if done.all() or not done.any():
                break
            ok, todo = np.flatnonzero(done.numpy()), np.flatnonzero(~done.numpy())
            _, near = cKDTree(y.numpy()[ok]).query(y.numpy()[todo], k=min(6, len(ok)))
            best = self._residual(x[todo], y[todo], target).norm(dim=1)
            for j in near.reshape(len(todo), -1).T:
                xj = self._newton(x[ok[j]] + (y[todo] - y[ok[j]]), y[todo], target, tol,
                                  iterations)
                rj = self._residual(xj, y[todo], target).norm(dim=1)
                better = rj < best
                x[todo[better.numpy()]] = xj[better]
                best = torch.minimum(best, rj)
        return x.numpy()

    def _newton(self, x, y, target, tol, iterations):
        """Newton's method on the points whose residual is above tol (the others are left)."""
        x = x.clone()
        r = self._residual(x, y, target)
        stuck = torch.zeros(len(x), dtype=torch.bool)
        for _ in range(iterations):
            norm = r.norm(dim=1)
            active = torch.nonzero((norm >= tol) & ~stuck)[:, 0]
            if len(active) == 0:
                break
            xa, ya, na = x[active], y[active], norm[active]
            xg = xa.clone().requires_grad_(True)
            pg = self._pose(xg, *target)
            jac = torch.stack([torch.autograd.grad(pg[:, k].sum(), xg, retain_graph=k < 2)[0]
                               for k in range(3)], 1)                          # (P, 3, 3)
            step = torch.linalg.solve(jac, r[active][..., None])[..., 0]
            scale = torch.ones(len(active), 1, dtype=x.dtype)
            for _ in range(8):  # halve the step where it does not reduce the residual
                trial = xa - scale * step
                rt = self._residual(trial, ya, target)
                worse = rt.norm(dim=1) > na
                if not worse.any():
                    break
                scale[worse] *= 0.5
            # a point whose residual no longer falls (in a fold of the posed field) is left to
            # the restarts
            stuck[active] = rt.norm(dim=1) > 0.9 * na
            x[active], r[active] = trial, rt
        return x.detach()

    def _residual(self, x, y, target):
        with torch.no_grad():
            return self._pose(x, *target) - y

    def _vertex_inverse(self, body, index):
        """Inverse of the per-vertex composite canonical -> target transforms, (P, 4, 4)."""
        ac = self.canonical.vertex_transforms[index]
        at = body.vertex_transforms[index]
        shift = np.tile(np.eye(4), (len(index), 1, 1))
        shift[:, :3, 3] = -(body.rest_vertices[index] - self.canonical.rest_vertices[index])
        return torch.from_numpy(ac @ shift @ np.linalg.inv(at))


class Binding:
    """Canonical points bound to a :class:`SkinningField` (:meth:`SkinningField.bind`):
    ``binding.pose(body)`` equals ``field.pose(points, body)``."""

    def __init__(self, field: SkinningField, weights, kernel, rest) -> None:
        self.field = field
        self._w = weights              # (P, J) bone weights
        self._k = kernel               # (P, A) anchor kernel (float32)
        self._rest = rest              # (P, 3) the points in the canonical rest space

    def __len__(self) -> int:
        return len(self._rest)

    def pose(self, body: Body) -> np.ndarray:
        """The bound points carried onto ``body``, (P, 3) [m]."""
        joints_t, offsets = self.field._target(body)
        with torch.no_grad():
            mt = torch.einsum("pj,jab->pab", self._w, joints_t)
            rest = self._rest + (self._k @ offsets.float()).double()
            return (torch.einsum("pab,pb->pa", mt[:, :, :3], rest) + mt[:, :, 3]).numpy()


def _points(points) -> torch.Tensor:
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or not np.isfinite(x).all():
        raise ValueError(f"points: expected finite (P, 3) positions, got shape {x.shape}")
    return torch.from_numpy(np.ascontiguousarray(x))
