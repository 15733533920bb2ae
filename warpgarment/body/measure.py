"""Body measurements that sewing patterns scale with, read off a rest-pose Body."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .types import PART_NAMES, Body

_SEMANTIC_BONES = {
    "anny": {"pelvis": "root", "neck": "neck01", "shoulder_l": "upperarm01.L",
             "shoulder_r": "upperarm01.R", "wrist_l": "wrist.L", "elbow_l": "lowerarm01.L",
             "hip_l": "upperleg01.L", "knee_l": "lowerleg01.L", "ankle_l": "foot.L",
             "spine_middle": "spine03"},
    "smpl": {"pelvis": "pelvis", "neck": "neck", "shoulder_l": "left_shoulder",
             "shoulder_r": "right_shoulder", "wrist_l": "left_wrist", "elbow_l": "left_elbow",
             "hip_l": "left_hip", "knee_l": "left_knee", "ankle_l": "left_ankle",
             "spine_middle": "spine2"},
}


@dataclass(frozen=True)
class Measurements:
    """Lengths [m] and heights (Y) [m] of a rest-pose body; girths are circumferences."""

    neck_y: float
    shoulder_y: float
    chest_y: float
    waist_y: float
    hip_y: float
    crotch_y: float
    """A trousers' crotch height: 2.5 cm below the body's (its torso's lowest centre-line
    point)."""
    knee_y: float
    ankle_y: float
    centre_z: float
    """Z of the torso's middle."""
    shoulder_x: float
    """Half the distance between the shoulder joints."""
    neck_girth: float
    chest_girth: float
    waist_girth: float
    hip_girth: float
    thigh_girth: float
    calf_girth: float
    """The largest girth of the left lower leg, in slices 4 cm thick and 2 cm apart from 4 cm
    below the knee joint to the ankle joint: what a trousers' leg below the knee must pass
    over."""
    torso_depth: float
    """Front-to-back depth of the torso at the chest."""
    arm_direction: tuple[float, float]
    """Unit (x, y) direction of the left arm, shoulder to wrist, seen from the front."""
    arm_length: float
    arm_girth: float
    leg_direction: tuple[float, float]
    """Unit (x, y) direction of the left leg, hip to ankle, seen from the front."""


def _girth(points: np.ndarray) -> tuple[float, float, float]:
    """Perimeter of the ellipse fitting a horizontal slice (x, z extents), and its half extents."""
    if len(points) < 3:
        raise ValueError("body: a measurement slice has too few vertices")
    a = (np.percentile(points[:, 0], 99) - np.percentile(points[:, 0], 1)) / 2
    b = (np.percentile(points[:, 2], 99) - np.percentile(points[:, 2], 1)) / 2
    h = ((a - b) / (a + b)) ** 2
    return float(np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))), float(a), float(b)


def joint_position(body: Body, name: str) -> np.ndarray:
    """A semantic joint's position [m], (3,): one of the keys of the backend's bone table
    (pelvis, neck, shoulder_l, shoulder_r, wrist_l, elbow_l, hip_l, knee_l, ankle_l,
    spine_middle)."""
    names = _SEMANTIC_BONES.get(body.backend)
    if names is None or name not in names:
        raise ValueError(f"body: no joint {name!r} for backend {body.backend!r}")
    return np.asarray(body.joints[body.joint_names.index(names[name])], float)


def measure(body: Body) -> Measurements:
    """Measurements of a body in its rest pose (arms down and out, legs slightly apart)."""
    names = _SEMANTIC_BONES.get(body.backend)
    if names is None:
        raise ValueError(f"body: no measurement rules for backend {body.backend!r}")
    joint = {k: body.joints[body.joint_names.index(v)] for k, v in names.items()}
    v, parts = body.vertices, body.parts
    pid = {n: i for i, n in enumerate(PART_NAMES)}
    torso = np.isin(parts, [pid["torso_front"], pid["torso_back"], pid["hips"]])
    legs = np.isin(parts, [pid["upperleg_l"], pid["upperleg_r"], pid["hips"]])

    def slab(mask, y, half=0.01):
        return v[mask & (np.abs(v[:, 1] - y) < half)]

    shoulder_y = float(joint["shoulder_l"][1])
    neck_y = float(joint["neck"][1])
    hip_y = float(joint["hip_l"][1])
    # crotch: the lowest point of the torso on the centre line, and 2.5 cm of ease below it (a
    # trousers' crotch seam above the body's would pull its waist down by the difference)
    centre = (torso | legs) & (np.abs(v[:, 0]) < 0.015) & (v[:, 1] < hip_y + 0.05) & \
        (v[:, 1] > hip_y - 0.3)
    crotch_y = float(v[centre, 1].min()) - 0.025 if centre.any() else hip_y - 0.08
    # waist: the narrowest torso slice between the hips and the chest
    chest_y = shoulder_y - 0.12
    ys = np.linspace(hip_y + 0.06, chest_y - 0.05, 12)
    widths = [_girth(slab(torso, y))[0] for y in ys]
    waist_y = float(ys[int(np.argmin(widths))])
    chest, _, chest_b = _girth(slab(torso, chest_y))
    hip = _girth(slab(torso | legs, hip_y - 0.04))[0]
    thigh = _girth(slab(parts == pid["upperleg_l"], crotch_y - 0.05))[0]
    neck = _girth(slab(parts == pid["head"], neck_y, 0.015))[0]
    knee_y, ankle_y = float(joint["knee_l"][1]), float(joint["ankle_l"][1])
    lower = parts == pid["lowerleg_l"]
    calf = max((_girth(s)[0] for y in np.arange(knee_y - 0.04, ankle_y, -0.02)
                if len(s := slab(lower, y, 0.02)) >= 3), default=thigh)
    arm = joint["wrist_l"] - joint["shoulder_l"]
    axis = arm / np.linalg.norm(arm)
    rel = v[parts == pid["upperarm_l"]] - joint["shoulder_l"]
    radial = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    arm_girth = 2 * np.pi * float(np.median(radial)) if len(radial) else 0.28
    leg = joint["ankle_l"] - joint["hip_l"]
    return Measurements(
        neck_y=neck_y, shoulder_y=shoulder_y, chest_y=chest_y, waist_y=waist_y, hip_y=hip_y,
        crotch_y=crotch_y, knee_y=knee_y, ankle_y=ankle_y,
        centre_z=float(np.median(slab(torso, chest_y)[:, 2])),
        shoulder_x=float((joint["shoulder_l"][0] - joint["shoulder_r"][0]) / 2),
        neck_girth=neck, chest_girth=chest, waist_girth=widths[int(np.argmin(widths))],
        hip_girth=hip, thigh_girth=thigh, calf_girth=calf, torso_depth=2 * chest_b,
        arm_direction=tuple((arm[:2] / np.linalg.norm(arm[:2])).tolist()),
        arm_length=float(np.linalg.norm(arm)), arm_girth=arm_girth,
        leg_direction=tuple((leg[:2] / np.linalg.norm(leg[:2])).tolist()))
