"""The documented ranges the data factory draws from: body shapes, motions, pose perturbations,
views, and the split rule.

Every draw is uniform within its range, from a generator seeded by the run's seed, the category and
the garment's index, so the same arguments always make the same dataset.
"""

from __future__ import annotations

import numpy as np

PHENOTYPE_RANGES: dict[str, tuple[float, float]] = {
    "gender": (0.0, 1.0),
    "age": (0.35, 0.75),
    "muscle": (0.3, 0.7),
    "weight": (0.3, 0.7),
    "height": (0.3, 0.7),
    "proportions": (0.4, 0.6),
}
"""Anny phenotypes of the sampled bodies (each in [0, 1]; 0.5 is Anny's default, the canonical
body the rest states are draped on): adults of either sex, moderately varied in build and
height."""

MOTION_CHOICES: tuple[str, ...] = ("walk", "idle", "arm_raise", "twist")
"""Built-in motions the factory drives the body through by default (equally likely): the data
the shipped priors were trained and measured on."""
WIDE_MOTIONS: tuple[str, ...] = MOTION_CHOICES + ("twirl", "step_stop", "hold_out")
"""The default motions and those that show what photographs show: a twirl that lifts a flared
hem, two strides that stop, the cloth swinging on, the hands holding a skirt out
(``synth --motions``)."""

POSE_JITTER: dict[str, float] = {
    "spine_lower": 0.08, "spine_middle": 0.08, "spine_upper": 0.06, "neck": 0.1,
    "shoulder_l": 0.15, "shoulder_r": 0.15, "elbow_l": 0.2, "elbow_r": 0.2,
    "hip_l": 0.08, "hip_r": 0.08, "knee_l": 0.1, "knee_r": 0.1,
}
"""Largest random rotation [rad] about each axis added to a joint for a whole motion (a random
static offset per garment, on top of the motion's own rotations); the knees only bend forward."""

YAW_RANGE = (-np.pi / 6, np.pi / 6)
"""View yaw [rad] about the body's up axis: within 30 degrees of a frontal view."""
PITCH_RANGE = (-0.05, 0.15)
"""View pitch [rad]: from slightly below to slightly above."""

MORPH_FRAMES = 20
"""Frames (at 30 fps) over which the body grows from the canonical shape into the sampled one."""
MOTION_FRAMES = 60
"""Frames (at 30 fps) of the motion after the morph; samples are taken from its second half-second
on (the body eases into the motion over its first half-second)."""
FPS = 30.0

SPLIT_FRACTIONS = {"test": 0.1, "val": 0.05}
"""Share of garments (by their seed) held out for testing and validation; the rest train."""


def split_of(garment_seed: int) -> str:
    """The split of a garment: a fixed function of its seed (a hash), so a garment's samples never
    cross splits."""
    u = np.random.default_rng([int(garment_seed), 0x5EED]).random()
    if u < SPLIT_FRACTIONS["test"]:
        return "test"
    if u < SPLIT_FRACTIONS["test"] + SPLIT_FRACTIONS["val"]:
        return "val"
    return "train"


def draw_shape(rng: np.random.Generator) -> dict:
    """Phenotypes of a sampled body, each uniform in :data:`PHENOTYPE_RANGES`."""
    return {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in PHENOTYPE_RANGES.items()}


def check_shape(shape: dict) -> dict:
    """A body shape given by the user, checked against :data:`PHENOTYPE_RANGES`."""
    out = {}
    for name, value in shape.items():
        if name not in PHENOTYPE_RANGES:
            raise ValueError(f"shape: unknown phenotype {name!r}; expected one of "
                             f"{sorted(PHENOTYPE_RANGES)}")
        lo, hi = PHENOTYPE_RANGES[name]
        if not lo <= float(value) <= hi:
            raise ValueError(f"shape: {name}={value} is outside its range [{lo}, {hi}]")
        out[name] = float(value)
    return out


def draw_jitter(rng: np.random.Generator) -> dict:
    """Static joint offsets (rotation vectors [rad]) within :data:`POSE_JITTER`."""
    out = {}
    for joint, limit in POSE_JITTER.items():
        r = rng.uniform(-limit, limit, size=3)
        if joint.startswith("knee"):
            r = np.array([abs(r[0]), 0.0, 0.0])
        out[joint] = r
    return out
