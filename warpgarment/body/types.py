"""The Body: a posed body surface with its skeleton, skinning and part labels.

Dimensions: N body vertices, M faces, J joints, K skinning influences per vertex.
Frame: metres, Y up, the body facing +Z, its left hand towards +X.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

PART_NAMES: tuple[str, ...] = (
    "head", "torso_front", "torso_back", "hips",
    "upperarm_l", "upperarm_r", "lowerarm_l", "lowerarm_r", "hand_l", "hand_r",
    "upperleg_l", "upperleg_r", "lowerleg_l", "lowerleg_r", "foot_l", "foot_r",
)
"""Body parts every backend labels (16)."""

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "spine_lower", "spine_middle", "spine_upper", "neck", "head",
    "hip_l", "knee_l", "ankle_l", "hip_r", "knee_r", "ankle_r",
    "collar_l", "shoulder_l", "elbow_l", "wrist_l", "collar_r", "shoulder_r", "elbow_r", "wrist_r",
)
"""Semantic joints every backend can pose, by rotations about its rest-pose world axes."""


@dataclass(frozen=True, eq=False)
class Body:
    """A posed body from a :class:`BodyModel`."""

    vertices: np.ndarray
    """Posed vertices [m], (N, 3) float64."""
    faces: np.ndarray
    """Triangles, (M, 3) int64, counter-clockwise seen from outside."""
    joints: np.ndarray
    """Posed joint (bone head) positions [m], (J, 3)."""
    joint_names: tuple[str, ...]
    """Backend joint (bone) names, (J,)."""
    parents: np.ndarray
    """Parent joint of each joint, -1 for the root, (J,) int64."""
    skin_indices: np.ndarray
    """Joints influencing each vertex, (N, K) int64."""
    skin_weights: np.ndarray
    """Their weights, summing to 1 per vertex, (N, K) float64."""
    rest_vertices: np.ndarray
    """The model's unposed mesh for this shape [m], (N, 3): the space ``vertex_transforms`` map
    from (for SMPL, before pose blend shapes)."""
    vertex_transforms: np.ndarray
    """Blended skinning transform of each vertex, rest_vertices -> posed, (N, 4, 4) float64."""
    parts: np.ndarray
    """Part index of each vertex into :data:`PART_NAMES`, (N,) int64."""
    backend: str
    """"anny" or "smpl"."""
    shape: dict = field(default_factory=dict)
    """The shape parameters that made it (phenotypes or betas)."""
    joint_transforms: np.ndarray | None = None
    """Skinning transform of each joint, rest space -> posed, (J, 4, 4) float64 (what
    ``vertex_transforms`` blends)."""

    @property
    def vertex_count(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def part_names(self) -> tuple[str, ...]:
        return PART_NAMES

    def collider(self, **kwargs):
        """A :class:`sim.Collider` of this body's surface (keyword arguments go to it)."""
        import sim

        return sim.Collider.from_mesh(self.vertices, self.faces, **kwargs)


def translated(body: Body, offset) -> Body:
    """A body moved by ``offset`` (3,) [m] (vertices, joints and transforms)."""
    offset = np.asarray(offset, np.float64)
    if not np.any(offset):
        return body
    shift = np.eye(4)
    shift[:3, 3] = offset
    jt = None if body.joint_transforms is None else shift @ body.joint_transforms
    return replace(body, vertices=body.vertices + offset, joints=body.joints + offset,
                   vertex_transforms=shift @ body.vertex_transforms, joint_transforms=jt)


def lbs(rest_vertices: np.ndarray, joint_transforms: np.ndarray, skin_indices: np.ndarray,
        skin_weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear blend skinning: posed vertices (N, 3) and per-vertex transforms (N, 4, 4) from joint
    transforms (J, 4, 4) that map rest space to posed space."""
    blended = np.einsum("nk,nkij->nij", skin_weights, joint_transforms[skin_indices])
    posed = np.einsum("nij,nj->ni", blended[:, :3, :3], rest_vertices) + blended[:, :3, 3]
    return posed, blended


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from rotation vectors (..., 3) (Rodrigues)."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    axis = np.where(theta > 1e-12, r / np.maximum(theta, 1e-12), 0.0)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*r.shape[:-1], 3, 3)
    t = theta[..., None]
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + np.sin(t) * k + (1 - np.cos(t)) * (k @ k)


def parts_from_joints(vertices: np.ndarray, skin_indices: np.ndarray, skin_weights: np.ndarray,
                      joint_part: np.ndarray) -> np.ndarray:
    """Part of each vertex: the part of its heaviest joint (``joint_part``: (J,) index into
    PART_NAMES, with torso joints given ``torso_front``), and torso vertices split front/back by
    their Z against the torso's median."""
    heaviest = skin_indices[np.arange(len(skin_indices)), np.argmax(skin_weights, axis=1)]
    parts = np.asarray(joint_part)[heaviest].astype(np.int64)
    front, back = PART_NAMES.index("torso_front"), PART_NAMES.index("torso_back")
    torso = parts == front
    if torso.any():
        mid = np.median(vertices[torso, 2])
        parts[torso & (vertices[:, 2] < mid)] = back
    return parts
