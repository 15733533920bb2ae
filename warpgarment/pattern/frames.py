"""The frames specifications are drafted in: where their generators' bodies stand (waist height,
torso depth, shoulders), so that a specification's panels can be placed on the project's body;
and a panel's 2D points placed in its frame (:func:`placed`)."""

from __future__ import annotations

import numpy as np

REF_WAIST_Y = -0.05
"""Height [m] of the waist in the templates' frame (their skirts' and trousers' waist edges
lie there, their tops' shoulder lines 34 cm above)."""
REF_CENTRE_Z = 0.017
"""Depth [m] of the torso's middle in the templates' frame (halfway between their front and
back panels)."""
REF_SHOULDER = (0.18, 0.205, 0.0)
"""The left shoulder joint [m] in the templates' frame: their body stands in a T-pose, the
arms along +-x at this height (the middle of their sleeve panels)."""
REF_SLEEVE_X = 0.26
"""A panel whose centre lies further out than this [m] (and above the waist) is a sleeve:
it is turned down about the shoulder onto the body's arm."""


GC_WAIST_Y = 0.96
"""Height [m] of the waist in GarmentCode's frame (y up from about the floor: its jumpsuit's
trouser tops lie at 95.8-95.9 cm, its bodice bottoms at 97.9 cm; its body stands in an A-pose,
sleeves already down about 50 degrees, as the canonical body's arms are at 47)."""
GC_CENTRE_Z = 0.025
"""Depth [m] of the torso's middle in GarmentCode's frame (front panels at 25 cm, back at
-20)."""
FRAMES = {"spec": (REF_WAIST_Y, REF_CENTRE_Z), "garmentcode": (GC_WAIST_Y, GC_CENTRE_Z)}
"""A specification's frame -> (waist height, torso middle depth) [m]: "spec" for the older
templates, "garmentcode" for the newer specification's files."""


def placed(panel, points2d: np.ndarray) -> np.ndarray:
    """A specification panel's 2D points (N, 2) in its frame, (N, 3): by its rotation and
    translation."""
    return np.c_[points2d, np.zeros(len(points2d))] @ np.asarray(panel.rotation).T + \
        panel.translation
