"""Rest-state data of a triangle cloth: the static model the energies and the simulator read.

Dimensions: V vertices, F faces, H hinges (interior edges, each shared by two faces).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from ._checks import as_faces, as_float_array
from .material import Material

_SLIVER = 1e-10
"""A rest triangle whose area is below this fraction of its longest edge squared is degenerate."""


@dataclass(frozen=True, eq=False)
class Cloth:
    """Rest metric, masses and hinges of a cloth mesh. Build it with :meth:`from_mesh` or
    :meth:`from_pattern`; the arrays are float64 CPU tensors and are never modified.
    """

    faces: torch.Tensor
    """Triangles, (F, 3) int32, consistently oriented."""
    rest_area: torch.Tensor
    """Rest area of each triangle [m^2], (F,) float64."""
    dm_inv: torch.Tensor
    """Inverse of each rest triangle's 2D edge matrix Dm = [p1 - p0, p2 - p0] [1/m], (F, 2, 2)."""
    vertex_mass: torch.Tensor
    """Lumped mass of each vertex, area density * sum of A_f / 3 over its faces [kg], (V,)."""
    hinges: torch.Tensor
    """Interior edges, (H, 4) int32: (opposite in face 0, edge start, edge end, opposite in face 1);
    face 0 holds the edge as start -> end, face 1 as end -> start."""
    hinge_rest_angle: torch.Tensor
    """Rest dihedral angle of each hinge [rad], (H,) float64 (0 for a flat rest state)."""
    hinge_stiffness: torch.Tensor
    """kb * lbar^2 / (4 (A0 + A1)) per hinge [J/rad^2], (H,) float64."""
    material: Material
    """Material the masses and stiffnesses were computed from."""
    face_stiffness: torch.Tensor | None = None
    """Stiffness multiplier of each face (membrane and bending), (F,) float64; None: all 1. A
    hinge takes the mean of its two faces'."""
    face_density: torch.Tensor | None = None
    """Density multiplier of each face (its mass and weight), (F,) float64; None: all 1."""
    rest_positions: torch.Tensor | None = None
    """3D rest positions [m], (V, 3) float64, when built from a mesh."""
    pattern: torch.Tensor | None = None
    """2D pattern coordinates [m], (V, 2) float64, when built from a pattern."""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def vertex_count(self) -> int:
        return int(self.vertex_mass.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.faces.shape[0])

    @property
    def hinge_count(self) -> int:
        return int(self.hinges.shape[0])

    @property
    def strain_area(self) -> torch.Tensor:
        """Rest area times stiffness multiplier: what weighs each face's strain energy, (F,)."""
        if self.face_stiffness is None:
            return self.rest_area
        return self.rest_area * self.face_stiffness

    @property
    def weight_area(self) -> torch.Tensor:
        """Rest area times density multiplier: what weighs each face's gravity, (F,)."""
        if self.face_density is None:
            return self.rest_area
        return self.rest_area * self.face_density

    # --- builders ----------------------------------------------------------------------------
    @classmethod
    def from_mesh(cls, rest_positions, faces, *, material: Material | None = None,
                  flat_rest: bool = False, face_stiffness=None, face_density=None) -> Cloth:
        """Cloth whose rest metric is that of 3D rest triangles.

        Args:
            rest_positions: (V, 3) float [m].
            faces: (F, 3) int, consistently oriented.
            material: defaults to :meth:`Material.snug`.
            flat_rest: take every rest dihedral angle as 0 (the published method's choice) instead of
                the angles of ``rest_positions``.
            face_stiffness, face_density: optional per-face multipliers (F,) of the material's
                stiffness (membrane and bending) and density, positive (a waistband, an
                interfaced collar).
        """
        material = material or Material.snug()
        pos = as_float_array(rest_positions, "rest_positions", columns=3)
        tri = as_faces(faces, "faces", vertex_count=pos.shape[0])
        p0, p1, p2 = (pos[tri[:, k]] for k in range(3))
        e1, e2 = p1 - p0, p2 - p0
        len1 = np.linalg.norm(e1, axis=1)
        normal = np.cross(e1, e2)
        area2 = np.linalg.norm(normal, axis=1)
        _check_slivers(area2, p0, p1, p2, tri)
        t = e1 / len1[:, None]
        b = np.cross(normal / area2[:, None], t)
        dm = np.zeros((tri.shape[0], 2, 2))
        dm[:, 0, 0] = len1
        dm[:, 0, 1] = np.einsum("ij,ij->i", e2, t)
        dm[:, 1, 1] = np.einsum("ij,ij->i", e2, b)
        hinges = _hinges(tri, pos.shape[0])
        angle = np.zeros(len(hinges[0])) if flat_rest else dihedral_angles(pos, hinges[0])
        return cls._build(tri, dm, hinges, angle, material, pos.shape[0],
                          _multipliers(face_stiffness, face_density, tri.shape[0]),
                          rest_positions=torch.from_numpy(pos))

    @classmethod
    def from_pattern(cls, uv_metres, faces, *, material: Material | None = None,
                     face_uv=None, face_stiffness=None, face_density=None) -> Cloth:
        """Cloth whose rest state is a flat 2D sewing pattern (rest dihedral angles 0).

        Args:
            uv_metres: (V, 2) float, pattern coordinates [m].
            faces: (F, 3) int, consistently oriented.
            material: defaults to :meth:`Material.snug`.
            face_uv: optional (F, 3, 2) float, pattern coordinates of each face corner [m], for a
                sewn mesh whose seam vertices sit on two panels; overrides ``uv_metres`` for the
                rest metric.
            face_stiffness, face_density: optional per-face multipliers, as in :meth:`from_mesh`.
        """
        material = material or Material.snug()
        uv = as_float_array(uv_metres, "uv_metres", columns=2)
        tri = as_faces(faces, "faces", vertex_count=uv.shape[0])
        corners = uv[tri]
        if face_uv is not None:
            corners = np.asarray(face_uv, dtype=np.float64)
            if corners.shape != (tri.shape[0], 3, 2) or not np.isfinite(corners).all():
                raise ValueError(f"face_uv: expected finite values of shape ({tri.shape[0]}, 3, 2),"
                                 f" got {corners.shape}")
        p0, p1, p2 = (np.pad(corners[:, k], ((0, 0), (0, 1))) for k in range(3))
        dm = np.stack([(p1 - p0)[:, :2], (p2 - p0)[:, :2]], axis=2)
        area2 = np.abs(np.linalg.det(dm))
        _check_slivers(area2, p0, p1, p2, tri)
        hinges = _hinges(tri, uv.shape[0])
        return cls._build(tri, dm, hinges, np.zeros(len(hinges[0])), material, uv.shape[0],
                          _multipliers(face_stiffness, face_density, tri.shape[0]),
                          pattern=torch.from_numpy(uv))

    @classmethod
    def _build(cls, tri, dm, hinges, angle, material, vertex_count, multipliers,
               **rest) -> Cloth:
        stiff, dense = multipliers
        area = 0.5 * np.abs(np.linalg.det(dm))
        mass = np.zeros(vertex_count)
        face_mass = area * material.area_density / 3.0
        if dense is not None:
            face_mass = face_mass * dense
        np.add.at(mass, tri.reshape(-1), np.repeat(face_mass, 3))
        # hinge stiffness kb lbar^2 / (4 (A0 + A1)), the rest edge length from face 0's metric
        hinges, half0, half1 = hinges
        f0, f1 = half0 // 3, half1 // 3
        edge_len = _rest_edge_length(dm[f0], half0 % 3, (half0 + 1) % 3)
        stiffness = material.bending_stiffness * edge_len**2 / (4.0 * (area[f0] + area[f1]))
        if stiff is not None:
            stiffness = stiffness * 0.5 * (stiff[f0] + stiff[f1])
        with np.errstate(all="ignore"):
            dm_inv = np.linalg.inv(dm)
        return cls(
            faces=torch.from_numpy(tri.astype(np.int32)),
            rest_area=torch.from_numpy(area),
            dm_inv=torch.from_numpy(dm_inv),
            vertex_mass=torch.from_numpy(mass),
            hinges=torch.from_numpy(np.asarray(hinges, dtype=np.int32).reshape(-1, 4)),
            hinge_rest_angle=torch.from_numpy(np.asarray(angle, dtype=np.float64)),
            hinge_stiffness=torch.from_numpy(np.asarray(stiffness, dtype=np.float64)),
            material=material,
            face_stiffness=None if stiff is None else torch.from_numpy(stiff),
            face_density=None if dense is None else torch.from_numpy(dense),
            **rest,
        )


def _multipliers(stiffness, density, face_count: int):
    """Checked per-face multipliers (F,) float64 each, or None where not given."""
    out = []
    for name, value in (("face_stiffness", stiffness), ("face_density", density)):
        if value is None:
            out.append(None)
            continue
        a = np.asarray(value, dtype=np.float64).reshape(-1)
        if a.shape != (face_count,):
            raise ValueError(f"{name}: expected one value per face ({face_count}), got "
                             f"{a.shape[0]}")
        if not (np.isfinite(a).all() and (a > 0).all()):
            raise ValueError(f"{name}: expected positive finite multipliers, got min "
                             f"{a.min() if a.size else float('nan'):.3g}")
        out.append(a.copy())
    return tuple(out)


def dihedral_angles(positions: np.ndarray, hinges: np.ndarray) -> np.ndarray:
    """Signed dihedral angle theta = atan2(e . (n0 x n1), n0 . n1) per hinge [rad], (H,) float64."""
    hinges = np.asarray(hinges, dtype=np.int64).reshape(-1, 4)
    x0, x1, x2, x3 = (positions[hinges[:, k]] for k in range(4))
    e = x2 - x1
    n0 = np.cross(x2 - x1, x0 - x1)
    n1 = np.cross(x1 - x2, x3 - x2)
    n0 /= np.linalg.norm(n0, axis=1, keepdims=True)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    return np.arctan2(np.einsum("ij,ij->i", e, np.cross(n0, n1)), np.einsum("ij,ij->i", n0, n1))


def _check_slivers(area2, p0, p1, p2, tri) -> None:
    longest = np.max(np.stack([np.sum((p1 - p0) ** 2, 1), np.sum((p2 - p1) ** 2, 1),
                               np.sum((p0 - p2) ** 2, 1)]), axis=0)
    bad = ~(area2 > _SLIVER * longest)
    if bad.any():
        f = int(np.flatnonzero(bad)[0])
        raise ValueError(f"faces: rest triangle {f} {tri[f].tolist()} is degenerate "
                         f"(area {0.5 * area2[f]:.3g} m^2); {int(bad.sum())} such triangles in all")


def _hinges(tri: np.ndarray, vertex_count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior edges of a consistently oriented triangle mesh.

    Returns:
        hinges (H, 4) int64 as in :attr:`Cloth.hinges`, and the half-edge index (3 * face + corner
        of the edge's start) of each hinge in face 0 and in face 1, (H,) int64 each.
    """
    start = tri.reshape(-1)
    end = np.roll(tri, -1, axis=1).reshape(-1)
    opposite = np.roll(tri, -2, axis=1).reshape(-1)
    lo, hi = np.minimum(start, end), np.maximum(start, end)
    key = lo.astype(np.int64) * vertex_count + hi
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    _, first, counts = np.unique(key_sorted, return_index=True, return_counts=True)
    if (counts > 2).any():
        k = order[first[np.flatnonzero(counts > 2)[0]]]
        raise ValueError(f"faces: edge ({start[k]}, {end[k]}) is shared by more than two faces "
                         "(the mesh is not manifold)")
    pairs = first[counts == 2]
    a, b = order[pairs], order[pairs + 1]
    same = start[a] == start[b]
    if same.any():
        k = a[np.flatnonzero(same)[0]]
        raise ValueError(f"faces: the two faces at edge ({start[k]}, {end[k]}) are not consistently "
                         "oriented")
    hinges = np.stack([opposite[a], start[a], end[a], opposite[b]], axis=1).astype(np.int64)
    return hinges.reshape(-1, 4), a.astype(np.int64), b.astype(np.int64)


def _rest_edge_length(dm: np.ndarray, corner_a: np.ndarray, corner_b: np.ndarray) -> np.ndarray:
    """Rest length of the edge between two corners of each triangle, from its 2D edge matrix."""
    if len(dm) == 0:
        return np.zeros(0)
    local = np.zeros((len(dm), 3, 2))
    local[:, 1] = dm[:, :, 0]
    local[:, 2] = dm[:, :, 1]
    rows = np.arange(len(dm))
    return np.linalg.norm(local[rows, corner_a] - local[rows, corner_b], axis=1)
