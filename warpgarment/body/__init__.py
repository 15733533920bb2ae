"""Body models (Anny by default, SMPL from the user's model files), motions and the Body type.

Frame: metres, Y up, facing +Z.
"""

from __future__ import annotations

from .motion import MOTIONS, Motion, blend_pose, builtin_motion, load_amass
from .types import JOINT_NAMES, PART_NAMES, Body, lbs, rotvec_to_matrix


def body_model(backend: str = "anny", *, model_path=None):
    """A BodyModel: ``"anny"`` (built in) or ``"smpl"`` (needs ``model_path`` to a model file)."""
    if backend == "anny":
        from .anny_model import AnnyModel

        return AnnyModel()
    if backend == "smpl":
        if model_path is None:
            raise ValueError("backend 'smpl': give model_path, the SMPL .pkl or .npz model file")
        from .smpl_model import SMPLModel

        return SMPLModel(model_path)
    raise ValueError(f"backend {backend!r}: expected 'anny' or 'smpl'")


__all__ = ["JOINT_NAMES", "MOTIONS", "PART_NAMES", "Body", "Motion", "blend_pose", "body_model",
           "builtin_motion", "lbs", "load_amass", "rotvec_to_matrix"]
