"""Body motions: bone-rotation keyframes resampled to any frame rate, and AMASS sequences.

Dimensions: K keyframes, J joints, T frames. Rotations are rotation vectors [rad] in the rest
pose's world axes (Y up, facing +Z), as :meth:`BodyModel.body` takes them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

MotionName = Literal["still", "idle", "walk", "arm_raise", "twist", "sit", "twirl", "step_stop",
                     "hold_out"]
MOTIONS: tuple[str, ...] = ("still", "idle", "walk", "arm_raise", "twist", "sit", "twirl",
                            "step_stop", "hold_out")


@dataclass(frozen=True)
class Hold:
    """A hand taking hold of the garment: from ``time`` on, the cloth within ``radius`` of the
    centre of the body part ``part`` moves with that centre."""

    part: str
    """A body part of :data:`~warpgarment.body.types.PART_NAMES` ("hand_l")."""
    time: float
    """When the hand closes [s from the motion's start]."""
    radius: float = 0.05
    """How far from the part's centre the cloth it takes lies [m]."""


@dataclass(frozen=True)
class Motion:
    """Keyframed joint rotations and a root offset."""

    name: str
    joints: tuple[str, ...]
    """Joint names the rotations are for, (J,)."""
    times: np.ndarray
    """Keyframe times [s], increasing, (K,)."""
    rotations: np.ndarray
    """Rotation vectors [rad], (K, J, 3)."""
    translations: np.ndarray
    """Root offsets [m], (K, 3)."""
    loop: bool = False
    """Whether the motion repeats (its last keyframe then equals its first)."""
    holds: tuple[Hold, ...] = ()
    """Where the hands take hold of the garment (a motion with holds starts at its beginning:
    the simulator pins the cloth they take)."""

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def sample(self, fps: float, frames: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (T, J, 3) and offsets (T, 3) at ``fps``, by slerp between keyframes.

        ``frames`` defaults to the motion's duration; a looping motion repeats past its end, any
        other holds its last keyframe.
        """
        if not fps > 0:
            raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
        if frames is None:
            frames = int(round(self.duration * fps)) + 1
        t = self.times[0] + np.arange(frames) / fps
        if self.loop and self.duration > 0:
            t = self.times[0] + np.mod(t - self.times[0], self.duration)
        t = np.clip(t, self.times[0], self.times[-1])
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        span = np.maximum(self.times[k + 1] - self.times[k], 1e-12)
        a = ((t - self.times[k]) / span)[:, None]
        q = _slerp(_quat(self.rotations[k]), _quat(self.rotations[k + 1]), a[:, :, None])
        offsets = self.translations[k] * (1 - a) + self.translations[k + 1] * a
        return _rotvec(q), offsets

    def poses(self, fps: float, frames: int | None = None) -> list[tuple[dict, np.ndarray]]:
        """(pose dict, offset) per frame, ready for ``BodyModel.body(pose=...)``."""
        rot, off = self.sample(fps, frames)
        return [({j: r[i] for i, j in enumerate(self.joints)}, o) for r, o in zip(rot, off)]


def blend_pose(pose: dict, weight: float) -> dict:
    """A pose moved towards the rest pose: each joint's rotation slerped by ``weight`` in [0, 1]
    (0 rest, 1 the pose); used to ease into a motion."""
    if weight >= 1.0:
        return dict(pose)
    w = np.array([[max(weight, 0.0)]])
    return {j: _rotvec(_slerp(_quat(np.zeros((1, 3))), _quat(np.asarray(r, float)[None]), w))[0]
            for j, r in pose.items()}


def blend_between(start: dict, pose: dict, weight: float) -> dict:
    """Each joint's rotation slerped from ``start`` (weight 0) to ``pose`` (weight 1); a joint
    missing from one of them is at rest there. Eases a body already posed (a fitted image's)
    into a motion."""
    w = np.array([[min(max(weight, 0.0), 1.0)]])
    joints = list(dict.fromkeys([*start, *pose]))
    zero = np.zeros(3)
    return {j: _rotvec(_slerp(_quat(np.asarray(start.get(j, zero), float)[None]),
                              _quat(np.asarray(pose.get(j, zero), float)[None]), w))[0]
            for j in joints}


def _quat(r: np.ndarray) -> np.ndarray:
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    axis = np.where(theta > 1e-12, r / np.maximum(theta, 1e-12), 0.0)
    return np.concatenate([np.cos(theta / 2), axis * np.sin(theta / 2)], -1)


def _rotvec(q: np.ndarray) -> np.ndarray:
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    theta = 2 * np.arctan2(s, q[..., :1])
    return np.where(s > 1e-12, q[..., 1:] / np.maximum(s, 1e-12) * theta, 2 * q[..., 1:])


def _slerp(q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:
    dot = np.sum(q0 * q1, -1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    omega = np.arccos(np.clip(dot, -1.0, 1.0))
    so = np.sin(omega)
    linear = so < 1e-6
    w0 = np.where(linear, 1 - a, np.sin((1 - a) * omega) / np.where(linear, 1, so))
    w1 = np.where(linear, a, np.sin(a * omega) / np.where(linear, 1, so))
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _keyed(name, times, keys: list[dict], offsets=None, loop=False) -> Motion:
    joints = tuple(sorted({j for k in keys for j in k}))
    rot = np.zeros((len(keys), len(joints), 3))
    for i, key in enumerate(keys):
        for j, r in key.items():
            rot[i, joints.index(j)] = r
    off = np.zeros((len(keys), 3)) if offsets is None else np.asarray(offsets, float)
    return Motion(name, joints, np.asarray(times, float), rot, off, loop)


TWIRL_PERIOD = 1.4
"""Seconds per turn of the ``twirl`` (4.5 rad/s: at a 0.4 m hem radius the hem's centripetal
acceleration is 8 m/s^2, close to gravity's, so it rises towards 40 degrees)."""


def builtin_motion(name: str) -> Motion:
    """One of :data:`MOTIONS`: ``still`` (the rest pose, held), ``idle`` (a slow sway, 4 s
    loop), ``walk`` (in place, 1 s gait cycle), ``arm_raise`` (both arms up sideways and down, 3 s), ``twist`` (the torso turns left
    and right, 3 s loop), ``sit`` (down to a seat and hold, 2.5 s), ``twirl`` (the whole body
    turns about its up axis, a turn in :data:`TWIRL_PERIOD`, looping: a flared skirt's hem rises)
    ``step_stop`` (two strides forward, 0.6 m in 1.2 s, then a stop held for 1 s: the skirt
    swings on) or ``hold_out`` (the arms come down, the hands take the garment beside the
    thighs, 2 cm clear of them, at 0.5 s and hold it out, 11 cm out and 5 cm forward, by 1.4 s:
    a skirt held out by the hands, as photographs show it)."""
    x, y, z = np.eye(3)
    if name == "still":
        return _keyed(name, [0, 1], [{"pelvis": 0 * x}, {"pelvis": 0 * x}], loop=True)
    if name == "idle":
        keys = [{"spine_lower": 0.04 * z * s, "shoulder_l": 0.05 * z * s,
                 "shoulder_r": 0.05 * z * s, "neck": -0.03 * z * s} for s in (0, 1, 0, -1, 0)]
        return _keyed(name, [0, 1, 2, 3, 4], keys, loop=True)
    if name == "walk":
        # hips swing about X (negative = thigh forward), knees flex during swing, arms counter-swing
        def key(p):
            s, c = np.sin(2 * np.pi * p), np.cos(2 * np.pi * p)
            return {"hip_l": -0.35 * s * x, "hip_r": 0.35 * s * x,
                    "knee_l": 0.5 * max(0.0, c) * x + 0.05 * x,
                    "knee_r": 0.5 * max(0.0, -c) * x + 0.05 * x,
                    "shoulder_l": 0.3 * s * x, "shoulder_r": -0.3 * s * x,
                    "elbow_l": -0.2 * x, "elbow_r": -0.2 * x, "spine_middle": 0.05 * s * y}
        phases = np.linspace(0, 1, 9)
        return _keyed(name, phases, [key(p) for p in phases],
                      offsets=[[0, -0.01 * abs(np.sin(2 * np.pi * p)), 0] for p in phases],
                      loop=True)
    if name == "arm_raise":
        up = [{"shoulder_l": a * z, "shoulder_r": -a * z} for a in (0.0, 1.1, 1.1, 0.0)]
        return _keyed(name, [0, 1.2, 1.8, 3.0], up)
    if name == "twist":
        keys = [{"spine_lower": a * 0.2 * y, "spine_middle": a * 0.25 * y,
                 "spine_upper": a * 0.25 * y} for a in (0, 1, 0, -1, 0)]
        return _keyed(name, [0, 0.75, 1.5, 2.25, 3.0], keys, loop=True)
    if name == "sit":
        keys = [{"hip_l": -a * 1.45 * x, "hip_r": -a * 1.45 * x, "knee_l": a * 1.5 * x,
                 "knee_r": a * 1.5 * x, "ankle_l": -a * 0.05 * x, "ankle_r": -a * 0.05 * x,
                 "spine_lower": -a * 0.15 * x} for a in (0.0, 0.5, 1.0, 1.0)]
        return _keyed(name, [0, 0.8, 1.6, 2.5], keys,
                      offsets=[[0, -a * 0.42, -a * 0.12] for a in (0.0, 0.5, 1.0, 1.0)])
    if name == "twirl":
        # keyframes a quarter turn apart (slerp takes the short way between them), the arms a
        # little out as a turning body holds them
        quarter = np.arange(5)
        keys = [{"pelvis": (q * np.pi / 2) * y, "shoulder_l": 0.35 * z, "shoulder_r": -0.35 * z}
                for q in quarter]
        return _keyed(name, quarter * TWIRL_PERIOD / 4, keys, loop=True)
    if name == "step_stop":
        def stride(p, a):
            s = np.sin(2 * np.pi * p)
            return {"hip_l": -0.4 * a * s * x, "hip_r": 0.4 * a * s * x,
                    "knee_l": 0.45 * a * max(0.0, np.cos(2 * np.pi * p)) * x,
                    "knee_r": 0.45 * a * max(0.0, -np.cos(2 * np.pi * p)) * x,
                    "shoulder_l": 0.25 * a * s * x, "shoulder_r": -0.25 * a * s * x}
        phases = np.linspace(0, 1, 9)
        times = list(phases * 1.2) + [1.45, 2.2]
        keys = [stride(p, 1.0) for p in phases] + [stride(0, 0.0), stride(0, 0.0)]
        ahead = [0.6 * (t / 1.2 - np.sin(2 * np.pi * t / 1.2) / (2 * np.pi)) for t in
                 phases * 1.2] + [0.6, 0.6]  # forward fastest mid-stride, at rest at the stop
        return _keyed(name, times, keys, offsets=[[0, 0, d] for d in ahead])
    if name == "hold_out":
        def arms(out):
            return {"elbow_l": 0.9 * x, "elbow_r": 0.9 * x,
                    "shoulder_l": -(0.42 - 0.2 * out) * z - 0.1 * out * x,
                    "shoulder_r": (0.42 - 0.2 * out) * z - 0.1 * out * x}
        motion = _keyed(name, [0.0, 0.5, 1.4, 2.0], [arms(0), arms(0), arms(1), arms(1)])
        return replace(motion, holds=(Hold("hand_l", 0.5), Hold("hand_r", 0.5)))
    raise ValueError(f"motion {name!r}: expected one of {list(MOTIONS)}")


def load_amass(path, *, joints: int = 24) -> Motion:
    """An AMASS-style SMPL pose sequence (.npz with ``poses`` (T, >= 66), ``trans`` (T, 3) and
    ``mocap_framerate``) as a Motion over SMPL's joints; hand joints beyond the sequence are 0."""
    from .smpl_model import SMPL_JOINTS

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such pose sequence")
    try:
        with np.load(path, allow_pickle=False) as data:
            poses, trans = np.asarray(data["poses"], float), np.asarray(data["trans"], float)
            fps = float(data["mocap_framerate"]) if "mocap_framerate" in data.files else \
                float(data["mocap_frame_rate"])
    except (KeyError, ValueError, OSError) as exc:
        raise ValueError(f"{path}: not an AMASS pose sequence ({exc})") from None
    if poses.ndim != 2 or poses.shape[1] < 66 or trans.shape != (len(poses), 3) or not fps > 0:
        raise ValueError(f"{path}: expected poses (T, >=66), trans (T, 3) and a positive frame "
                         f"rate, got {poses.shape}, {trans.shape}, {fps}")
    rot = np.zeros((len(poses), joints, 3))
    n = min(joints, poses.shape[1] // 3, 22 if poses.shape[1] > 72 else 24)
    rot[:, :n] = poses[:, : 3 * n].reshape(len(poses), n, 3)
    return Motion(path.stem, SMPL_JOINTS[:joints], np.arange(len(poses)) / fps, rot,
                  trans - trans[0], loop=False)
