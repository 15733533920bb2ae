"""The edges of a specification's panels: straight, quadratic and cubic Bezier, circular arcs
(GarmentCode's curvature objects), their control points relative to the edge, and the panels'
XYZ Euler rotations."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CURVES = ("quadratic", "cubic", "circle")
"""The curvature objects of GarmentCode's newer specification (``{"type": ..., "params":
...}``); the older writes a quadratic's control point as a bare pair."""


@dataclass(frozen=True)
class Edge:
    start: int
    end: int
    control: tuple[float, float] | None = None
    """Relative control point (a, b) of a quadratic Bezier (a cubic's first), or None."""
    control2: tuple[float, float] | None = None
    """A cubic Bezier's second relative control point."""
    arc: tuple[float, bool, bool] | None = None
    """A circular arc from start to end: (radius [spec units], large-arc flag, sweep flag), the
    SVG arc's flags as GarmentCode writes them: sweep true turns counter-clockwise about the
    centre (the arc bulges to the right of start -> end)."""

    @property
    def kind(self) -> str:
        """"straight", "quadratic", "cubic" or "circle"."""
        if self.arc is not None:
            return "circle"
        if self.control2 is not None:
            return "cubic"
        return "straight" if self.control is None else "quadratic"


def bezier(p0, c, p1, t):
    t = np.asarray(t, float)[:, None]
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * c + t ** 2 * p1


def cubic(p0, c0, c1, p1, t):
    t = np.asarray(t, float)[:, None]
    return ((1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c0 + 3 * (1 - t) * t ** 2 * c1
            + t ** 3 * p1)


def circular_arc(p0, p1, radius: float, large: bool, sweep: bool, t):
    """Points of a circular arc from p0 to p1 at the fractions ``t`` of its angle (the SVG
    arc's convention; a radius shorter than half the chord is taken as half the chord)."""
    chord = p1 - p0
    d = float(np.linalg.norm(chord))
    r = max(float(radius), d / 2)
    left = perp(chord) / d
    h = np.sqrt(max(r * r - d * d / 4, 0.0))
    centre = (p0 + p1) / 2 + (h if bool(large) != bool(sweep) else -h) * left
    a0 = np.arctan2(*(p0 - centre)[::-1])
    a1 = np.arctan2(*(p1 - centre)[::-1])
    turn = (a1 - a0) % (2 * np.pi) if sweep else -((a0 - a1) % (2 * np.pi))
    a = a0 + np.asarray(t, float) * turn
    return centre + r * np.stack([np.cos(a), np.sin(a)], axis=1)


def perp(v):
    return np.array([-v[1], v[0]])


def absolute_control(p0, p1, rel):
    e = p1 - p0
    return p0 + rel[0] * e + rel[1] * perp(e)


def relative_control(p0, p1, absolute):
    e = p1 - p0
    m = np.stack([e, perp(e)], axis=1)
    return tuple(float(v) for v in np.linalg.solve(m, np.asarray(absolute, float) - p0))


def euler_xyz(degrees) -> np.ndarray:
    """Rotation matrix of XYZ Euler angles in degrees (X applied first, as in Maya), (3, 3)."""
    x, y, z = np.radians(np.asarray(degrees, float))
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def euler_of(rotation: np.ndarray) -> list[float]:
    """XYZ Euler angles [deg] of a rotation matrix (the inverse of :func:`euler_xyz`)."""
    r = np.asarray(rotation, float)
    y = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1 - 1e-9:
        x = math.atan2(r[2, 1], r[2, 2])
        z = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put it all in x
        x = math.atan2(-r[1, 2], r[1, 1])
        z = 0.0
    return [math.degrees(x), math.degrees(y), math.degrees(z)]
