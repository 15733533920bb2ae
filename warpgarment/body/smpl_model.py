"""SMPL bodies, for users who hold the SMPL model files (the project ships none).

Reads the official ``.pkl`` (Python 2 pickles whose arrays may be chumpy objects and whose joint
regressor is a scipy sparse matrix; chumpy itself is not needed) or ``.npz`` model files, and
evaluates SMPL (Loper et al. 2015): shape blend shapes, pose blend shapes, linear blend skinning.
SMPL is Y up and faces +Z, as this project is.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from .types import JOINT_NAMES, PART_NAMES, Body, lbs, parts_from_joints, rotvec_to_matrix

SMPL_JOINTS = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hand", "right_hand",
)
SEMANTIC_JOINTS = {
    "pelvis": 0, "spine_lower": 3, "spine_middle": 6, "spine_upper": 9, "neck": 12, "head": 15,
    "hip_l": 1, "knee_l": 4, "ankle_l": 7, "hip_r": 2, "knee_r": 5, "ankle_r": 8,
    "collar_l": 13, "shoulder_l": 16, "elbow_l": 18, "wrist_l": 20,
    "collar_r": 14, "shoulder_r": 17, "elbow_r": 19, "wrist_r": 21,
}
"""The project's semantic joint names -> SMPL joint indices."""
_JOINT_PART = [PART_NAMES.index(p) for p in (
    "hips", "upperleg_l", "upperleg_r", "torso_front", "lowerleg_l", "lowerleg_r",
    "torso_front", "foot_l", "foot_r", "torso_front", "foot_l", "foot_r", "head", "torso_front",
    "torso_front", "head", "upperarm_l", "upperarm_r", "lowerarm_l", "lowerarm_r", "hand_l",
    "hand_r", "hand_l", "hand_r")]
_KEYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")


class _Opaque:
    """Stands in for classes we cannot (or need not) import while unpickling, e.g. chumpy's."""

    def __init__(self, *args, **kwargs):
        self._args = args

    def __setstate__(self, state):
        self._state = state

    def array(self):
        state = getattr(self, "_state", None)
        if isinstance(state, dict):
            for key in ("x", "a", "r"):
                if key in state:
                    return np.asarray(state[key])
        if isinstance(state, tuple) and state and isinstance(state[-1], dict):
            return np.asarray(state[-1].get("x"))
        raise ValueError("an opaque pickled object holds no array")


def _numpy_globals() -> dict:
    """The numpy callables an array's pickle names, found by pickling one (their module moved
    between numpy releases: ``numpy.core`` before 2.0, ``numpy._core`` since)."""
    import scipy.sparse

    reconstruct = np.zeros(1).__reduce__()[0]
    scalar = np.float64(1.0).__reduce__()[0]
    allowed = {("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype}
    for module in ("numpy.core.multiarray", "numpy._core.multiarray"):
        allowed[(module, "_reconstruct")] = reconstruct
        allowed[(module, "scalar")] = scalar
    for name in ("csc_matrix", "csr_matrix", "coo_matrix"):
        cls = getattr(scipy.sparse, name)
        for module in ("scipy.sparse", f"scipy.sparse.{name[:3]}", f"scipy.sparse._{name[:3]}"):
            allowed[(module, name)] = cls
    import copyreg

    for module in ("copy_reg", "copyreg"):  # Python 2's name and 3's
        allowed[(module, "_reconstructor")] = copyreg._reconstructor
    for module in ("__builtin__", "builtins"):
        allowed[(module, "object")] = object
    import codecs

    allowed[("_codecs", "encode")] = codecs.encode  # how protocol 2 writes Python 3 bytes
    return allowed


class _Unpickler(pickle.Unpickler):
    """Resolves only what an SMPL model file needs: numpy arrays and dtypes, scipy's sparse
    matrices, byte strings, and chumpy's classes (as :class:`_Opaque`). Any other global a file names is
    refused before anything of it runs, so a crafted file cannot call ``os.system`` or the
    like (``copyreg._reconstructor`` can then only build those allowed classes)."""

    _allowed: dict | None = None

    def find_class(self, module, name):
        if module == "chumpy" or module.startswith("chumpy."):
            return _Opaque
        if _Unpickler._allowed is None:
            _Unpickler._allowed = _numpy_globals()
        found = _Unpickler._allowed.get((module, name))
        if found is None:
            raise pickle.UnpicklingError(
                f"it names {module}.{name}, which an SMPL model file has no need of (only numpy "
                "arrays, scipy sparse matrices and chumpy arrays are read); refused without "
                "running it")
        return found


def _dense(value, key: str, path: Path) -> np.ndarray:
    if isinstance(value, _Opaque):
        value = value.array()
    if hasattr(value, "toarray"):  # scipy sparse
        value = value.toarray()
    arr = np.asarray(value)
    if arr.dtype == object:
        raise ValueError(f"{path}: entry {key!r} is not a numeric array")
    return arr


def load_smpl(path) -> dict:
    """The arrays of an SMPL model file (.pkl or .npz), checked for consistent shapes."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such SMPL model file")
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                raw = {k: data[k] for k in data.files}
        elif path.suffix == ".pkl":
            with open(path, "rb") as fh:
                raw = _Unpickler(fh, encoding="latin1").load()
        else:
            raise ValueError(f"{path}: expected an SMPL model file ending in .pkl or .npz")
    except (pickle.UnpicklingError, EOFError, OSError, ValueError, TypeError, AttributeError,
            IndexError, KeyError) as exc:
        if isinstance(exc, ValueError) and str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}: not a readable SMPL model file ({exc})") from None
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected a dictionary of SMPL arrays")
    missing = [k for k in _KEYS if k not in raw]
    if missing:
        raise ValueError(f"{path}: missing SMPL entries {missing}")
    d = {k: _dense(raw[k], k, path) for k in _KEYS}
    v = d["v_template"].shape[0]
    checks = {
        "v_template": d["v_template"].shape == (v, 3),
        "shapedirs": d["shapedirs"].ndim == 3 and d["shapedirs"].shape[:2] == (v, 3),
        "posedirs": d["posedirs"].shape == (v, 3, 207),
        "J_regressor": d["J_regressor"].shape == (24, v),
        "weights": d["weights"].shape == (v, 24),
        "kintree_table": d["kintree_table"].shape == (2, 24),
        "f": d["f"].ndim == 2 and d["f"].shape[1] == 3 and d["f"].max() < v,
    }
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise ValueError(f"{path}: SMPL entries with unexpected shapes: "
                         + ", ".join(f"{k} {d[k].shape}" for k in bad))
    parents = d["kintree_table"][0].astype(np.int64)
    parents[0] = -1
    parents[parents > 23] = -1
    d["parents"] = parents
    return d


class SMPLModel:
    """SMPL bodies from a model file: shape from betas (10 or fewer), pose from 72 axis-angles or
    from rotations of :data:`JOINT_NAMES`."""

    backend = "smpl"

    def __init__(self, model_path) -> None:
        self.path = Path(model_path)
        self.data = load_smpl(self.path)
        self.joint_names = SMPL_JOINTS
        idx = np.argsort(-self.data["weights"], axis=1)[:, :4]
        self._skin_indices = idx
        w = np.take_along_axis(self.data["weights"], idx, axis=1)
        self._skin_weights = w / w.sum(1, keepdims=True)

    def body(self, *, shape=None, pose=None, translation=None) -> Body:
        """A posed SMPL body.

        Args:
            shape: betas, (<= number of shape directions,) float; zeros by default.
            pose: (72,) axis-angle per joint (SMPL's order), or a dict semantic joint
                (:data:`JOINT_NAMES`) -> rotation vector; the rest (T) pose by default.
            translation: (3,) [m] added to every vertex and joint.
        """
        d = self.data
        n_betas = d["shapedirs"].shape[2]
        betas = np.zeros(n_betas)
        if shape is not None:
            b = np.asarray(shape.get("betas", []) if isinstance(shape, dict) else shape, float)
            if b.ndim != 1 or len(b) > n_betas or not np.isfinite(b).all():
                raise ValueError(f"shape: expected at most {n_betas} finite betas, got {b.shape}")
            betas[: len(b)] = b
        theta = np.zeros((24, 3))
        if isinstance(pose, dict):
            for joint, r in pose.items():
                index = SEMANTIC_JOINTS.get(joint, SMPL_JOINTS.index(joint) if joint in SMPL_JOINTS
                                      else None)
                if index is None:
                    raise ValueError(f"pose: unknown joint {joint!r}; expected one of "
                                     f"{list(JOINT_NAMES)} or SMPL's {list(SMPL_JOINTS)}")
                theta[index] = np.asarray(r, float)
        elif pose is not None:
            p = np.asarray(pose, float)
            if p.shape not in ((72,), (24, 3)) or not np.isfinite(p).all():
                raise ValueError(f"pose: expected 72 finite axis-angle values, got {p.shape}")
            theta = p.reshape(24, 3)
        v_shaped = d["v_template"] + d["shapedirs"] @ betas
        joints = d["J_regressor"] @ v_shaped
        rot = rotvec_to_matrix(theta)
        v_posed = v_shaped + d["posedirs"] @ (rot[1:] - np.eye(3)).reshape(-1)
        world = np.zeros((24, 4, 4))
        for j in range(24):
            local = np.eye(4)
            local[:3, :3] = rot[j]
            p = d["parents"][j]
            local[:3, 3] = joints[j] - (joints[p] if p >= 0 else 0.0)
            world[j] = local if p < 0 else world[p] @ local
        transforms = world.copy()
        transforms[:, :3, 3] -= np.einsum("jab,jb->ja", world[:, :3, :3], joints)
        if translation is not None:
            transforms[:, :3, 3] += np.asarray(translation, float)
        vertices, blended = lbs(v_posed, transforms, np.tile(np.arange(24), (len(v_posed), 1)),
                                d["weights"])
        # the blended transforms exclude pose blend shapes (they move rest points, not frames)
        parts = parts_from_joints(v_shaped, self._skin_indices, self._skin_weights,
                                  np.asarray(_JOINT_PART))
        return Body(vertices=vertices, faces=d["f"].astype(np.int64),
                    joints=world[:, :3, 3] + (0.0 if translation is None else np.asarray(translation)),
                    joint_names=SMPL_JOINTS, parents=d["parents"],
                    skin_indices=self._skin_indices, skin_weights=self._skin_weights,
                    rest_vertices=v_shaped, vertex_transforms=blended, parts=parts, backend=self.backend,
                    shape={"betas": betas.tolist()}, joint_transforms=transforms)
