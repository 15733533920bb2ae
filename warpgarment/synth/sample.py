"""The sample format: one folder per sample, holding what ``warpgarment fit`` reads and the truth.

Dimensions: V garment vertices, F garment faces, N body vertices, J posed joints, H x W image.

``DIR/<id>/`` holds:

- ``normal.png``: the garment's camera-frame normals where it is the front surface, RGB
  ``round((n + 1) / 2 * 255)`` (x right, y up, z toward the viewer), black elsewhere.
- ``mask.png``: the garment's visible pixels, 255 inside, 0 outside (8-bit grey).
- ``body.json``: ``backend`` ("anny"), ``shape`` (phenotype -> value), ``pose`` (joint ->
  rotation vector [rad], the project's joint names), ``offset`` (root translation [m], 3 values),
  ``camera`` (:meth:`Camera.to_dict`).
- ``garment.ply``: the deformed ground-truth garment, world frame [m].
- ``sample.npz`` (arrays, see :data:`SAMPLE_KEYS`).

Files are written so that the same inputs give the same bytes (PNG by OpenCV, PLY by
:func:`warpgarment.io.write_ply`, the npz with fixed zip timestamps).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import cv2
import numpy as np

from ..io import json_text, ply_bytes

SAMPLE_KEYS: dict[str, str] = {
    "rest_positions": "(V, 3) float32 [m]: the garment draped at rest on the canonical body "
                      "(Anny's default shape, rest A-pose): what ISP learns",
    "positions": "(V, 3) float32 [m]: the deformed garment, world frame (Y up)",
    "faces": "(F, 3) int32: triangles, facing away from the body",
    "uv": "(V, 2) float32 [m]: pattern coordinates of each vertex (a seam vertex takes its first "
          "panel's)",
    "face_uv": "(F, 3, 2) float32 [m]: pattern coordinates of each face corner (the rest metric)",
    "panel_ids": "(F,) int32: panel of each face, into panel_names",
    "panel_names": "(P,) str: the panels' names (front/back, left/right for an open jacket)",
    "seam_edges": "(E, 2) int32: mesh edges on a seam",
    "category": "() str",
    "design": "() str: the design parameters as JSON",
    "garment_seed": "() int64: the seed the pattern was drawn with",
    "body_shape": "() str: the sampled body's phenotypes as JSON",
    "pose_joints": "(J,) str: joints of pose_rotations",
    "pose_rotations": "(J, 3) float32 [rad]: the body's pose as rotation vectors",
    "pose_offset": "(3,) float32 [m]: the root translation",
    "body_vertices": "(N, 3) float32 [m]: the posed body, world frame",
    "normals": "(H, W, 3) float32: the garment's normal map (0 off the garment), camera frame",
    "mask": "(H, W) bool: the garment's visible pixels",
    "body_mask": "(H, W) bool: the body's visible pixels (not behind the garment)",
    "front_parts": "(H, W) uint8: body part label, 0 background, 1 + index into PART_NAMES",
    "front_xyz": "(H, W, 3) float16 [m]: body surface position in the camera frame",
    "back_parts": "(H, W) uint8: the same seen from behind (camera turned pi about the up axis)",
    "back_xyz": "(H, W, 3) float16 [m]: back view positions, in the front camera's frame",
    "camera": "() str: the camera as JSON (Camera.to_dict)",
    "frame": "() int64: the simulated frame the state was taken at (30 fps, from the morph's "
             "start)",
    "canon_face_uv": "(F, 3, 2) float32 [m], only for a garment not drawn in its category's "
                     "canonical panels (a template's, a gored skirt's): each face corner's "
                     "coordinates in the canonical panels (warpgarment.isp.canonical.cut), what "
                     "ISP and D learn instead of face_uv",
    "canon_panel_ids": "(F,) int32: canonical panel of each face, into canon_panel_names",
    "canon_panel_names": "(C,) str: the canonical panels (front, back; an open jacket's halves)",
    "canon_panel_sides": "(C,) int32: +1 front, -1 back",
    "canon_outline": "(K,) x 2 float64 [m]: the canonical panels' outlines, one after another, "
                     "counter-clockwise in the front view",
    "canon_outline_panel": "(K,) int32: panel of each outline point",
    "canon_outline_labels": "(K,) str: label of the segment from each outline point to the next",
    "face_stiffness": "(F,) float32: each face's stiffness multiplier (its waistband's above 1), "
                      "only for a garment cut into canonical panels that has a waistband (the "
                      "cut's faces inherit their source faces')",
}
"""Every array in ``sample.npz``, with shape, type and units (the ``canon_*`` ones only where
the garment's pattern is not its category's canonical panels: :data:`CANONICAL_KEYS`;
``face_stiffness`` only where such a garment has a waistband)."""
CANONICAL_KEYS = frozenset(k for k in SAMPLE_KEYS if k.startswith("canon_"))
OPTIONAL_KEYS = CANONICAL_KEYS | {"face_stiffness"}
"""The arrays not every sample has."""


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            item = io.BytesIO()
            np.lib.format.write_array(item, np.asanyarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, item.getvalue())
    return buf.getvalue()


def png_bytes(image: np.ndarray) -> bytes:
    """RGB (H, W, 3) or grey (H, W) uint8 image as PNG bytes."""
    img = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError("image: could not be encoded as PNG")
    return buf.tobytes()


def sample_files(*, arrays: dict, body_json: dict, normal_png: np.ndarray,
                 mask_png: np.ndarray) -> dict[str, bytes]:
    """One sample's files: name -> bytes."""
    missing = sorted(set(SAMPLE_KEYS) - OPTIONAL_KEYS - set(arrays))
    if missing:
        raise ValueError(f"sample: missing array(s) {missing}")
    return {"normal.png": png_bytes(normal_png), "mask.png": png_bytes(mask_png),
            "body.json": json_text(body_json).encode(),
            "garment.ply": ply_bytes(arrays["positions"], arrays["faces"]),
            "sample.npz": _npz_bytes(arrays)}


def read_sample(folder) -> dict:
    """A sample folder's arrays (``sample.npz``) plus ``body`` (the parsed ``body.json``), with
    the JSON-valued keys (design, body_shape, camera) parsed."""
    folder = Path(folder)
    npz = folder / "sample.npz"
    if not npz.is_file():
        raise FileNotFoundError(f"{folder}: no sample.npz (not a sample folder)")
    with np.load(npz, allow_pickle=False) as data:
        out = {k: data[k] for k in data.files}
    for key in ("design", "body_shape", "camera"):
        out[key] = json.loads(str(out[key]))
    for key in ("category",):
        out[key] = str(out[key])
    out["body"] = json.loads((folder / "body.json").read_text())
    return out
