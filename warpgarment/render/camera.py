"""The Camera: orthographic or perspective, posed about the body's up axis.

Dimensions: N points, H x W image.

Frames. World: metres, Y up, the body facing +Z. Camera: x right, y up, z toward the viewer (the
camera looks down its -z axis), origin at the camera's ``target``. With ``yaw = 0`` and
``pitch = 0`` the camera stands in front of the body (on +Z) and the camera axes equal the world
axes; ``yaw`` turns it about the world's +Y axis around the target (``pi``: the back view),
``pitch > 0`` raises it so that it looks down.

Pixels: ``(u, v)`` = (column, row) with the origin at the image's top left corner; the centre of
pixel (row i, column j) is at ``(j + 0.5, i + 0.5)``. Image rows go down, camera y goes up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

CameraKind = Literal["orthographic", "perspective"]


def _rotation(yaw: float, pitch: float) -> np.ndarray:
    """Camera-to-world rotation (3, 3): yaw about +Y after a pitch about +X (raising the eye)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(-pitch), math.sin(-pitch)
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    return ry @ rx


@dataclass(frozen=True)
class Camera:
    """A camera looking at ``target`` from ``distance`` along its yawed and pitched +z axis."""

    width: int
    """Image width [px]."""
    height: int
    """Image height [px]."""
    target: tuple[float, float, float] = (0.0, 1.0, 0.0)
    """World point at the image centre [m]."""
    yaw: float = 0.0
    """Turn about the world's +Y axis [rad]; 0 = in front of the body, pi = behind it."""
    pitch: float = 0.0
    """Elevation [rad]; positive looks down on the target."""
    distance: float = 3.0
    """Eye to target [m] (perspective: sets the projection; orthographic: only the depth origin)."""
    kind: CameraKind = "orthographic"
    extent: float = 2.0
    """Orthographic: the image height in world units [m]."""
    fov: float = 40.0
    """Perspective: the vertical field of view [deg]."""

    def __post_init__(self) -> None:
        if self.kind not in ("orthographic", "perspective"):
            raise ValueError(f"camera kind {self.kind!r}: expected 'orthographic' or 'perspective'")
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"camera {name}: expected a positive whole number of pixels, "
                                 f"got {value!r}")
        if not (self.distance > 0 and math.isfinite(self.distance)):
            raise ValueError(f"camera distance: expected a positive distance, got "
                             f"{self.distance!r}")
        if not (self.extent > 0 and math.isfinite(self.extent)):
            raise ValueError(f"camera extent: expected a positive size, got {self.extent!r}")
        if not 0.0 < self.fov < 180.0:
            raise ValueError(f"camera fov: expected degrees in (0, 180), got {self.fov!r}")
        target = tuple(float(t) for t in self.target)
        if len(target) != 3 or not all(math.isfinite(t) for t in target):
            raise ValueError(f"camera target: expected 3 finite coordinates, got {self.target!r}")
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # ---- construction -------------------------------------------------------------------------

    @classmethod
    def framing(cls, vertices, *, size: int | tuple[int, int] = 256, yaw: float = 0.0,
                pitch: float = 0.0, kind: CameraKind = "orthographic", margin: float = 0.04,
                distance: float = 3.0) -> Camera:
        """A camera that frames ``vertices`` (N, 3) [m] (a body): the points' projected box fills
        the image height (or width, whichever binds) up to ``margin`` of it on each side.

        ``size`` is the image side [px] or (width, height). The framing is computed for the yaw
        and pitch given; :meth:`turned` keeps it for the back view.
        """
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or not np.isfinite(v).all():
            raise ValueError(f"vertices: expected finite (N, 3) points, got shape {v.shape}")
        if not 0.0 <= margin < 0.5:
            raise ValueError(f"margin: expected a fraction in [0, 0.5), got {margin!r}")
        width, height = (size, size) if np.isscalar(size) else size
        rot = _rotation(yaw, pitch)
        centre = (v.min(0) + v.max(0)) / 2
        local = (v - centre) @ rot                    # camera axes, origin at the box centre
        lo, hi = local.min(0), local.max(0)
        mid = (lo + hi) / 2
        target = centre + rot @ np.array([mid[0], mid[1], 0.0])
        span = max(hi[1] - lo[1], (hi[0] - lo[0]) * height / width) / (1.0 - 2.0 * margin)
        if kind == "orthographic":
            return cls(width=width, height=height, target=tuple(target), yaw=yaw, pitch=pitch,
                       distance=distance, kind=kind, extent=float(span))
        # perspective: the front of the box (nearest the eye) must fit; solve for the fov
        near = distance - max(hi[2] - mid[2], 0.0)
        if near <= 0:
            raise ValueError(f"distance {distance} m: the camera would be inside the points")
        fov = math.degrees(2.0 * math.atan(span / 2.0 / near))
        return cls(width=width, height=height, target=tuple(target), yaw=yaw, pitch=pitch,
                   distance=distance, kind=kind, fov=fov)

    def turned(self, angle: float = math.pi) -> Camera:
        """The same camera turned by ``angle`` [rad] about the world's up axis through its target
        (``pi``: the back view)."""
        return replace(self, yaw=self.yaw + angle)

    def resized(self, width: int, height: int | None = None) -> Camera:
        """The same view at another image size (the vertical framing is kept)."""
        return replace(self, width=width, height=width if height is None else height)

    # ---- geometry -----------------------------------------------------------------------------

    @property
    def rotation(self) -> np.ndarray:
        """Camera-to-world rotation (3, 3): its columns are the camera's x, y, z in the world."""
        return _rotation(self.yaw, self.pitch)

    @property
    def eye(self) -> np.ndarray:
        """Camera position [m], (3,) (orthographic: the centre of the image plane)."""
        return np.asarray(self.target) + self.rotation[:, 2] * self.distance

    @property
    def focal(self) -> float:
        """Perspective focal length [px]; orthographic: pixels per metre."""
        if self.kind == "orthographic":
            return self.height / self.extent
        return self.height / 2.0 / math.tan(math.radians(self.fov) / 2.0)

    def to_camera(self, points):
        """World points (N, 3) [m] -> camera frame (N, 3) [m], origin at the target.

        numpy in, numpy out; a torch tensor in, a differentiable torch tensor out.
        """
        rot, target = self.rotation, np.asarray(self.target)
        if _is_torch(points):
            import torch

            r = torch.as_tensor(rot, dtype=points.dtype, device=points.device)
            t = torch.as_tensor(target, dtype=points.dtype, device=points.device)
            return (points - t) @ r
        return (np.asarray(points, dtype=np.float64) - target) @ rot

    def depth(self, points):
        """Distance in front of the camera along its viewing axis [m], (N,)."""
        return self.distance - self.to_camera(points)[..., 2]

    def project(self, points):
        """World points (N, 3) [m] -> pixel coordinates (N, 2) (column, row), pixel centres at
        half-integers. Differentiable for a torch tensor."""
        c = self.to_camera(points)
        if self.kind == "orthographic":
            scale = self.focal
            u = self.width / 2.0 + c[..., 0] * scale
            v = self.height / 2.0 - c[..., 1] * scale
        else:
            d = self.distance - c[..., 2]
            u = self.width / 2.0 + self.focal * c[..., 0] / d
            v = self.height / 2.0 - self.focal * c[..., 1] / d
        if _is_torch(points):
            import torch

            return torch.stack([u, v], dim=-1)
        return np.stack([u, v], axis=-1)

    def screen(self, points) -> np.ndarray:
        """(N, 3) float64 of (column, row, depth [m]): what the rasteriser takes."""
        pixels = self.project(np.asarray(points, dtype=np.float64))
        return np.concatenate([pixels, self.depth(points)[:, None]], axis=1)

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """World ray origins (H, W, 3) [m] and unit directions (H, W, 3) through every pixel
        centre. Orthographic rays start on the plane through the eye."""
        rot = self.rotation
        cols = (np.arange(self.width) + 0.5 - self.width / 2.0) / self.focal
        rows = (self.height / 2.0 - (np.arange(self.height) + 0.5)) / self.focal
        x, y = np.meshgrid(cols, rows)
        if self.kind == "orthographic":
            local = np.stack([x, y, np.full_like(x, self.distance)], axis=-1)
            origins = local @ rot.T + np.asarray(self.target)
            directions = np.broadcast_to(-rot[:, 2], origins.shape).copy()
        else:
            d = np.stack([x, y, -np.ones_like(x)], axis=-1)
            directions = d / np.linalg.norm(d, axis=-1, keepdims=True) @ rot.T
            origins = np.broadcast_to(self.eye, directions.shape).copy()
        return origins, directions

    def view_directions(self, points) -> np.ndarray:
        """Unit vectors (N, 3) in the camera frame from each point toward the eye (orthographic:
        +z everywhere)."""
        c = np.asarray(self.to_camera(points))
        if self.kind == "orthographic":
            return np.broadcast_to(np.array([0.0, 0.0, 1.0]), c.shape).copy()
        d = np.array([0.0, 0.0, self.distance]) - c
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    # ---- serialisation ------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """Plain JSON-ready values (angles in radians, lengths in metres)."""
        return {"kind": self.kind, "width": self.width, "height": self.height,
                "target": list(self.target), "yaw": self.yaw, "pitch": self.pitch,
                "distance": self.distance, "extent": self.extent, "fov": self.fov}

    @classmethod
    def from_dict(cls, data: dict) -> Camera:
        """Inverse of :meth:`to_dict`; a missing or unknown key is a ValueError naming it."""
        if not isinstance(data, dict):
            raise ValueError(f"camera: expected a mapping, got {type(data).__name__}")
        required = ("kind", "width", "height", "target")
        missing = [k for k in required if k not in data]
        if missing:
            raise ValueError(f"camera: missing key(s) {missing}")
        known = {"kind", "width", "height", "target", "yaw", "pitch", "distance", "extent", "fov"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"camera: unknown key(s) {unknown}")
        try:
            return cls(**{k: (tuple(v) if k == "target" else v) for k, v in data.items()})
        except TypeError as exc:
            raise ValueError(f"camera: {exc}") from None


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def reframe(image: np.ndarray, source: Camera, target: Camera, *, nearest: bool) -> np.ndarray:
    """An image seen by orthographic camera ``source`` as camera ``target`` (same view
    direction) sees it."""
    import cv2

    world = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    # project() puts pixel centres at half-integers, OpenCV at integers
    a = (source.project(world) - 0.5).astype(np.float32)
    b = (target.project(world) - 0.5).astype(np.float32)
    m = cv2.getAffineTransform(a, b)
    return cv2.warpAffine(image, m, (target.width, target.height),
                          flags=cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0)
