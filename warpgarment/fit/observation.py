"""Reading one image's observations: the normal map PNG (the renderer's encoding), the mask PNG and
``body.json`` (the format ``warpgarment synth`` writes; README). Every problem is a ValueError
naming the file and what is wrong with it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import read_json_file


@dataclass(frozen=True)
class Observation:
    """One image: the garment's normal map (camera frame) and mask, the body and the camera."""

    normal_map: np.ndarray
    """(H, W, 3) float32, unit inside the mask."""
    mask: np.ndarray
    """(H, W) bool."""
    body: object
    camera: object


def _image(path: Path, what: str) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise ValueError(f"{what} {path}: no such file")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"{what} {path}: not an image OpenCV can read")
    return img


def read_normal_map(path) -> tuple[np.ndarray, np.ndarray]:
    """(normals (H, W, 3) float32 camera frame, foreground (H, W) bool) of a normal-map PNG."""
    import cv2

    from ..render import decode_normals

    path = Path(path)
    img = _image(path, "normal map")
    if img.ndim != 3 or img.shape[2] < 3 or img.dtype != np.uint8:
        raise ValueError(f"normal map {path}: expected an 8-bit RGB image, got shape "
                         f"{img.shape} {img.dtype}")
    rgb = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    normals, valid = decode_normals(rgb)
    # an encoded unit vector has length 1 within the 8-bit steps; mid-grey (128, 128, 128) or
    # near it is a zero vector, no direction
    length = np.linalg.norm(rgb.astype(np.float32) / 255.0 * 2.0 - 1.0, axis=2)
    return normals, valid & (length > 0.5)


def read_mask(path) -> np.ndarray:
    path = Path(path)
    img = _image(path, "mask")
    if img.ndim == 3:
        img = img[..., :3].max(-1)
    return np.asarray(img) > (127 if img.dtype == np.uint8 else 0.5)


def body_from_spec(spec: dict, where: str = "body.json"):
    """The posed body and camera of a ``body.json`` mapping."""
    from ..body import body_model
    from ..deform.data import translated
    from ..render import Camera

    if not isinstance(spec, dict):
        raise ValueError(f"{where}: expected a JSON object")
    missing = [k for k in ("backend", "shape", "pose", "camera") if k not in spec]
    if missing:
        raise ValueError(f"{where}: missing key(s) {missing}")
    if spec["backend"] != "anny":
        raise ValueError(f"{where}: backend {spec['backend']!r}; this reader takes 'anny' bodies")
    for key in ("shape", "pose"):
        if not isinstance(spec[key], dict):
            raise ValueError(f"{where}: {key} is {type(spec[key]).__name__} {spec[key]!r:.40}, "
                             "expected an object of named values")
    for name, value in spec["shape"].items():
        if not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
            raise ValueError(f"{where}: shape {name!r} = {value!r}, expected a number in [0, 1]")
    offset = np.asarray(spec.get("offset", (0.0, 0.0, 0.0)), np.float64)
    if offset.shape != (3,) or not np.isfinite(offset).all():
        raise ValueError(f"{where}: offset {spec.get('offset')!r}, expected 3 finite numbers")
    try:
        body = body_model("anny").body(shape=spec["shape"], pose=spec["pose"])
        camera = Camera.from_dict(spec["camera"])
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return translated(body, offset), camera


def read_observation(normal, mask, body_json) -> Observation:
    """One image's observation from its three files."""
    normals, valid = read_normal_map(normal)
    m = read_mask(mask)
    if m.shape != normals.shape[:2]:
        raise ValueError(f"mask {mask}: {m.shape[1]} x {m.shape[0]} px, the normal map is "
                         f"{normals.shape[1]} x {normals.shape[0]}")
    if not m.any():
        raise ValueError(f"mask {mask}: it is empty (no garment pixel)")
    if (m & ~valid).mean() > 0.01 * max(m.mean(), 1e-9):
        raise ValueError(f"normal map {normal}: {int((m & ~valid).sum())} mask pixels have no "
                         "normal (black, or a zero vector)")
    normals = np.where((m & valid)[..., None], normals, 0.0).astype(np.float32)
    path = Path(body_json)
    spec = read_json_file(path, f"body {path}")
    body, camera = body_from_spec(spec, f"body {path}")
    if (camera.height, camera.width) != m.shape:
        raise ValueError(f"body {path}: its camera is {camera.width} x {camera.height} px, the "
                         f"images are {m.shape[1]} x {m.shape[0]}")
    return Observation(normals, m, body, camera)
