"""The Anny body model (naver/anny: Apache-2.0 code, CC0 MakeHuman data) as a BodyModel.

Anny is Z up and faces -Y; this backend converts to the project's frame (Y up, facing +Z) at its
boundary. Its rest pose is Anny's own, an A-pose (arms about 50 degrees below horizontal, legs
slightly apart). Anny builds its model data on first use (about a minute and a half on a 2-core
CPU) and caches it in ``$WARPGARMENT_ANNY_CACHE`` (default ``~/.cache/warpgarment/anny``),
built on one thread so that its bits do not depend on the caller's thread count.
"""

from __future__ import annotations

import os
import re
import threading
from pathlib import Path

import numpy as np

from .types import JOINT_NAMES, PART_NAMES, Body, lbs, parts_from_joints, rotvec_to_matrix

Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Maps Anny's (x, y, z) with Z up, facing -Y, to (x, z, -y): Y up, facing +Z."""

SEMANTIC_BONES = {
    "pelvis": "root", "spine_lower": "spine04", "spine_middle": "spine03",
    "spine_upper": "spine01", "neck": "neck01", "head": "head",
    "hip_l": "upperleg01.L", "knee_l": "lowerleg01.L", "ankle_l": "foot.L",
    "hip_r": "upperleg01.R", "knee_r": "lowerleg01.R", "ankle_r": "foot.R",
    "collar_l": "clavicle.L", "shoulder_l": "upperarm01.L", "elbow_l": "lowerarm01.L",
    "wrist_l": "wrist.L", "collar_r": "clavicle.R", "shoulder_r": "upperarm01.R",
    "elbow_r": "lowerarm01.R", "wrist_r": "wrist.R",
}
"""The project's semantic joint names -> Anny bone names."""

_PART_RULES = (  # first match wins, on Anny bone names
    (r"^(neck|head|eye|jaw|tongue|teeth|levator|oris|orbicularis|temporalis|special)", "head"),
    (r"^(root|pelvis)", "hips"),
    (r"^(spine|clavicle|breast|shoulder01)", "torso_front"),
    (r"^upperarm.*\.L$", "upperarm_l"), (r"^upperarm.*\.R$", "upperarm_r"),
    (r"^lowerarm.*\.L$", "lowerarm_l"), (r"^lowerarm.*\.R$", "lowerarm_r"),
    (r"^(wrist|finger|metacarpal|thumb).*\.L$", "hand_l"),
    (r"^(wrist|finger|metacarpal|thumb).*\.R$", "hand_r"),
    (r"^upperleg.*\.L$", "upperleg_l"), (r"^upperleg.*\.R$", "upperleg_r"),
    (r"^lowerleg.*\.L$", "lowerleg_l"), (r"^lowerleg.*\.R$", "lowerleg_r"),
    (r"^(foot|toe).*\.L$", "foot_l"), (r"^(foot|toe).*\.R$", "foot_r"),
)

_lock = threading.Lock()
_models: dict = {}


BUILD_THREADS = 1
"""torch's thread count while Anny builds its model data: the data's last bits depend on it
(float64 sums split across threads), and every body, garment and sample after them."""


def anny_cache_dir() -> Path:
    """Where Anny's built model data is cached (a folder per build thread count)."""
    env = os.environ.get("WARPGARMENT_ANNY_CACHE")
    root = Path(env).expanduser() if env else Path.home() / ".cache" / "warpgarment" / "anny"
    return root / f"threads-{BUILD_THREADS}"


def _load():
    """The Anny model, built (or loaded from the cache) once per process.

    The build runs on :data:`BUILD_THREADS` threads whatever the caller's count, so that every
    process gets the same model data, and under a file lock, so that processes started together
    build it once and never read a cache file half written.
    """
    with _lock:
        if "anny" not in _models:
            import fcntl

            import anny
            import torch
            from anny import paths

            import sim

            sim.init_warp()  # Anny's Warp skinning then shares the project's kernel cache
            cache = anny_cache_dir()
            cache.mkdir(parents=True, exist_ok=True)
            paths.set_anny_cache_path(cache)
            threads = torch.get_num_threads()
            with open(cache / ".build.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                torch.set_num_threads(BUILD_THREADS)
                try:
                    _models["anny"] = anny.Anny()
                finally:
                    torch.set_num_threads(threads)
                    fcntl.flock(lock, fcntl.LOCK_UN)
        return _models["anny"]


class AnnyModel:
    """Anny bodies: shape from phenotypes, pose from rotations of :data:`JOINT_NAMES`.

    Phenotypes (each in [0, 1], 0.5 by default): gender, age, muscle, weight, height, proportions.
    """

    backend = "anny"

    def __init__(self) -> None:
        self._model = _load()
        self.bone_names = tuple(self._model.bone_labels)
        self.phenotype_names = tuple(self._model.phenotype_labels)
        self._bone_part = np.array([_part_of(b) for b in self.bone_names])
        self._rest_cache: dict = {}
        self._faces = self._model.get_triangular_faces().numpy().astype(np.int64)  # fixed topology

    @property
    def torch_model(self):
        """The Anny torch module itself (its pose and phenotype parameters, for fitting)."""
        return self._model

    def full_shape(self, shape: dict | None) -> dict:
        """Every phenotype of ``shape`` (name -> value in [0, 1]; missing ones 0.5), checked."""
        shape = dict(shape or {})
        unknown = sorted(set(shape) - set(self.phenotype_names))
        if unknown:
            raise ValueError(f"shape: unknown Anny phenotype(s) {unknown}; expected "
                             f"{list(self.phenotype_names)}")
        out = {}
        for name in self.phenotype_names:
            value = float(shape.get(name, 0.5))
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"shape: phenotype {name!r} must be in [0, 1], got {value}")
            out[name] = value
        return out

    def body(self, *, shape: dict | None = None, pose: dict | None = None) -> Body:
        """A body of the given shape in the given pose (the rest A-pose by default).

        Args:
            shape: phenotype name -> value in [0, 1].
            pose: semantic joint name (:data:`JOINT_NAMES`) -> rotation vector [rad] in the rest
                pose's world axes (Y up, facing +Z), applied about the joint and carried by its
                descendants.
        """
        import torch

        m = self._model
        ph = self.full_shape(shape)
        delta = self._pose_deltas([pose or {}])
        with torch.no_grad():
            out = m(pose_parameters=delta, phenotype_kwargs={k: torch.tensor([v], dtype=m.dtype)
                                                             for k, v in ph.items()})
        c4 = np.eye(4)
        c4[:3, :3] = Z_UP_TO_Y_UP
        rest_poses = out["rest_bone_poses"][0].numpy()
        poses = out["bone_poses"][0].numpy()
        transforms = c4 @ (poses @ np.linalg.inv(rest_poses)) @ c4.T
        rest = out["rest_vertices"][0].numpy() @ Z_UP_TO_Y_UP.T
        idx = m.vertex_bone_indices.numpy().astype(np.int64)
        w = m.vertex_bone_weights.numpy().astype(np.float64)
        vertices, blended = lbs(rest, transforms, idx, w)
        faces = self._faces.copy()
        parts = parts_from_joints(rest, idx, w, self._bone_part)
        return Body(vertices=vertices, faces=faces, joints=poses[:, :3, 3] @ Z_UP_TO_Y_UP.T,
                    joint_names=self.bone_names, parents=np.asarray(m.bone_parents, np.int64),
                    skin_indices=idx, skin_weights=w, rest_vertices=rest,
                    vertex_transforms=blended, parts=parts,
                    backend=self.backend, shape=ph, joint_transforms=transforms)


    def _pose_deltas(self, poses: list[dict]):
        """Anny's pose parameters (T, bones, 4, 4) for semantic-joint poses."""
        import torch

        m = self._model
        delta = torch.eye(4, dtype=m.dtype)[None, None].repeat(len(poses), len(self.bone_names),
                                                                1, 1)
        for t, pose in enumerate(poses):
            for joint, rotvec in pose.items():
                if joint not in SEMANTIC_BONES:
                    raise ValueError(f"pose: unknown joint {joint!r}; expected one of "
                                     f"{list(JOINT_NAMES)}")
                r = np.asarray(rotvec, dtype=np.float64)
                if r.shape != (3,) or not np.isfinite(r).all():
                    raise ValueError(f"pose: joint {joint!r} needs a finite rotation vector of 3 "
                                     "values")
                # Anny's 'local-ref' deltas rotate about world-aligned axes of its own Z-up frame
                rot = rotvec_to_matrix(Z_UP_TO_Y_UP.T @ r)
                bone = self.bone_names.index(SEMANTIC_BONES[joint])
                delta[t, bone, :3, :3] = torch.from_numpy(rot)
        return delta

    def posed_vertices(self, *, shapes: list[dict], poses: list[dict],
                       batch: int = 64) -> np.ndarray:
        """Vertices (T, N, 3) [m] of T bodies at once (one shape and one pose each), as
        :meth:`body` would give them, in batches of ``batch``: about ten times faster per body
        than :meth:`body` for an animation."""
        import torch

        if len(shapes) != len(poses):
            raise ValueError(f"shapes and poses: expected equal lengths, got {len(shapes)} and "
                             f"{len(poses)}")
        m = self._model
        out = []
        for start in range(0, len(poses), batch):
            sh = [self.full_shape(s) for s in shapes[start:start + batch]]
            delta = self._pose_deltas(poses[start:start + batch])
            kwargs = {k: torch.tensor([s[k] for s in sh], dtype=m.dtype)
                      for k in self.phenotype_names}
            with torch.no_grad():
                v = m(pose_parameters=delta, phenotype_kwargs=kwargs)["vertices"].numpy()
            out.append(v @ Z_UP_TO_Y_UP.T)
        return np.concatenate(out) if out else np.zeros((0, 0, 3))


def _part_of(bone: str) -> int:
    for pattern, part in _PART_RULES:
        if re.search(pattern, bone):
            return PART_NAMES.index(part)
    return PART_NAMES.index("head")  # facial bones and anything else above the neck
