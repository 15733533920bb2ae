"""A body surface the cloth collides with: a Warp BVH mesh, refit when the body moves.

Dimensions: N collider vertices, M collider faces.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from ._checks import as_faces, as_float_array
from ._warp import DEVICE, ensure_init, warp_view


class Collider:
    """Triangle surface with a BVH for bounded closest-point queries.

    Args:
        vertices: (N, 3) float [m].
        faces: (M, 3) int, outward-facing (counter-clockwise seen from outside).
        query_radius: cloth vertices farther than this from the surface [m] are not tested; a vertex
            deeper inside the body than this is missed, so keep it above the deepest penetration
            you expect.
        velocities: optional (N, 3) float [m/s], the surface's velocity (used by friction).
    """

    def __init__(self, vertices, faces, *, query_radius: float = 0.02, velocities=None) -> None:
        ensure_init()
        verts = as_float_array(vertices, "collider vertices", columns=3)
        if verts.shape[0] == 0:
            raise ValueError("collider vertices: the collider has no vertices")
        if np.asarray(faces).size == 0:
            raise ValueError("collider faces: the collider has no faces")
        tri = as_faces(faces, "collider faces", vertex_count=verts.shape[0])
        if not query_radius > 0:
            raise ValueError(f"query_radius: expected a positive distance, got {query_radius!r}")
        self.query_radius = float(query_radius)
        self.faces = torch.from_numpy(tri)
        """Faces, (M, 3) int32."""
        self.vertices = torch.from_numpy(verts.copy())
        """Current vertices [m], (N, 3) float64."""
        self.velocities = torch.zeros_like(self.vertices)
        """Current surface velocity [m/s], (N, 3) float64."""
        self._points32 = self.vertices.to(torch.float32)
        self._mesh = wp.Mesh(points=warp_view(self._points32, wp.vec3f),
                             indices=warp_view(self.faces.view(-1), wp.int32))
        self._faces_wp = warp_view(self.faces, wp.int32)
        self.drift = 0.0
        """Sum over :meth:`update` calls of the largest vertex displacement [m]: a bound on how far
        any surface point has moved since creation, which lets contact queries reuse old answers."""
        if velocities is not None:
            self.velocities.copy_(torch.from_numpy(
                as_float_array(velocities, "collider velocities", columns=3)))

    @classmethod
    def from_mesh(cls, vertices, faces, **kwargs) -> Collider:
        """Same as the constructor; see :class:`Collider`."""
        return cls(vertices, faces, **kwargs)

    @property
    def vertex_count(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.faces.shape[0])

    @property
    def mesh_id(self) -> int:
        """Warp mesh id for kernels that query the BVH."""
        return self._mesh.id

    def update(self, vertices, velocities=None) -> None:
        """Move the surface to new vertex positions (same topology) and refit the BVH.

        Args:
            vertices: (N, 3) float [m].
            velocities: optional (N, 3) float [m/s]; kept as given, else left unchanged.
        """
        verts = as_float_array(vertices, "collider vertices", columns=3)
        if verts.shape[0] != self.vertex_count:
            raise ValueError(f"collider vertices: expected {self.vertex_count} vertices, "
                             f"got {verts.shape[0]}")
        new = torch.from_numpy(verts)
        self.drift += float((new - self.vertices).norm(dim=1).max())
        self.vertices.copy_(new)
        self._points32.copy_(self.vertices)
        if velocities is not None:
            self.velocities.copy_(torch.from_numpy(
                as_float_array(velocities, "collider velocities", columns=3)))
        self._mesh.refit()

    def vertex_normals(self) -> torch.Tensor:
        """Area-weighted unit vertex normals of the current surface, (N, 3) float64."""
        v, f = self.vertices, self.faces.long()
        n = torch.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]], dim=1)
        out = torch.zeros_like(v).index_add_(0, f.reshape(-1), n.repeat_interleave(3, dim=0))
        return torch.nn.functional.normalize(out, dim=1)

    def points(self, dtype: torch.dtype) -> tuple[wp.array, torch.Tensor]:
        """Current vertices as a Warp vec3 array of the given precision (and the tensor behind it)."""
        if dtype == torch.float32:
            return self._mesh.points, self._points32
        return warp_view(self.vertices, wp.vec3d), self.vertices

    def signed_distance(self, points, *, radius: float | None = None) -> torch.Tensor:
        """Signed distance of points to the surface [m] (negative inside), by a BVH query.

        Args:
            points: (P, 3) float [m]; float64 input is answered in float64, else float32.
            radius: search radius [m], the collider's ``query_radius`` by default; points with no
                surface within it report the radius.

        Returns:
            (P,) tensor in the points' precision.
        """
        return self.distance_and_normal(points, radius=radius)[0]

    def distance_and_normal(self, points, *, radius: float | None = None
                            ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`signed_distance` and its gradient with respect to the points: the unit
        direction from the nearest surface point (the face's outward normal where that point lies
        inside a face); zero vectors where none of the surface is within ``radius``.

        Returns:
            ((P,), (P, 3)) tensors in the points' precision.
        """
        from .kernels_collision import distance_kernels

        x = points if isinstance(points, torch.Tensor) else torch.as_tensor(np.asarray(points))
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"points: expected shape (P, 3), got {tuple(x.shape)}")
        dtype = torch.float64 if x.dtype == torch.float64 else torch.float32
        x = x.detach().to(dtype).contiguous()
        scalar = wp.float64 if dtype == torch.float64 else wp.float32
        vec = wp.types.vector(3, scalar)
        out = torch.empty(x.shape[0], dtype=dtype)
        normal = torch.empty(x.shape[0], 3, dtype=dtype)
        if x.shape[0]:
            wp.launch(distance_kernels(scalar).point_distance, x.shape[0],
                      inputs=[warp_view(x, vec), self.mesh_id, self.points(dtype)[0],
                              self._faces_wp,
                              float(radius if radius is not None else self.query_radius)],
                      outputs=[warp_view(out, scalar), warp_view(normal, vec)], device=DEVICE)
        return out, normal

    @property
    def faces_wp(self) -> wp.array:
        """Faces as a 2D Warp int32 array (M, 3)."""
        return self._faces_wp
