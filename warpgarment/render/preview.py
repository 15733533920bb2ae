"""A small renderer for PNG previews: flat-shaded triangles found by ray casting a Warp BVH.

Dimensions: V vertices, F faces, H x W image. Orthographic camera looking down -Z after a yaw
about +Y and a pitch about +X; Y up in the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import warp as wp


@dataclass(frozen=True)
class PreviewMesh:
    """A mesh to draw."""

    vertices: np.ndarray
    """(V, 3) float [m]."""
    faces: np.ndarray
    """(F, 3) int."""
    color: tuple[float, float, float] = (0.7, 0.7, 0.7)
    """Base colour, RGB in [0, 1]."""
    face_colors: np.ndarray | None = None
    """Optional (F, 3) RGB in [0, 1] per face."""


def _rotation(yaw: float, pitch: float) -> np.ndarray:
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    return rx @ ry


@wp.kernel(enable_backward=False)
def _cast_rays(mesh: wp.uint64, lo_x: float, lo_y: float, pixel: float, width: int, top: float,
               face: wp.array(dtype=wp.int32)):
    """Orthographic ray through each pixel centre along -Z; the first face hit, or -1."""
    tid = wp.tid()
    row = tid // width
    col = tid - row * width
    start = wp.vec3(lo_x + (float(col) + 0.5) * pixel, lo_y - (float(row) + 0.5) * pixel, top)
    q = wp.mesh_query_ray(mesh, start, wp.vec3(0.0, 0.0, -1.0), 1.0e6)
    face[tid] = wp.where(q.result, q.face, -1)


def preview(meshes: list[PreviewMesh], *, size: int = 512, yaw: float = 0.0, pitch: float = 0.25,
           bounds: tuple[np.ndarray, np.ndarray] | None = None, background=(1.0, 1.0, 1.0),
           title: str | None = None, supersample: int = 2) -> np.ndarray:
    """Draw meshes into an (H, W, 3) uint8 RGB image by ray casting (Warp BVH), lit from the
    camera's upper left, two-sided.

    Args:
        meshes: what to draw.
        size: image height and width [px].
        yaw, pitch: camera rotation [rad].
        bounds: (lo, hi) world box to frame (the meshes' own box by default), so that several
            frames of an animation share one framing.
        title: optional caption drawn at the top left.
        supersample: rays per pixel side, for antialiasing.
    """
    import sim

    sim.init_warp()
    rot = _rotation(yaw, pitch)
    verts = [np.asarray(m.vertices, float) @ rot.T for m in meshes]
    allv = np.concatenate(verts)
    if bounds is None:
        lo, hi = allv.min(0), allv.max(0)
    else:
        lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])]) @ rot.T
    c_lo, c_hi = corners.min(0), corners.max(0)
    extent = float((c_hi - c_lo)[:2].max()) / 0.9
    centre = (c_lo + c_hi) / 2
    offsets = np.cumsum([0] + [len(v) for v in verts])
    faces = np.concatenate([np.asarray(m.faces, np.int64) + o for m, o in zip(meshes, offsets)])
    colors = []
    light = np.array([-0.4, 0.6, 0.7])
    light /= np.linalg.norm(light)
    for m, v in zip(meshes, verts):
        tri = v[np.asarray(m.faces, np.int64)]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        shade = 0.3 + 0.7 * np.abs(n @ light)
        base = np.asarray(m.face_colors, float) if m.face_colors is not None else \
            np.tile(np.asarray(m.color, float), (len(tri), 1))
        colors.append(np.clip(base * shade[:, None], 0, 1))
    colors = np.concatenate([np.concatenate(colors), [np.asarray(background, float)]])
    mesh = wp.Mesh(points=wp.array(allv.astype(np.float32), dtype=wp.vec3),
                   indices=wp.array(faces.astype(np.int32).reshape(-1), dtype=wp.int32))
    n_px = size * supersample
    face = wp.empty(n_px * n_px, dtype=wp.int32)
    wp.launch(_cast_rays, n_px * n_px,
              inputs=[mesh.id, float(centre[0] - extent / 2), float(centre[1] + extent / 2),
                      extent / n_px, n_px, float(allv[:, 2].max() + 1.0)],
              outputs=[face], device="cpu")
    hit = face.numpy().reshape(n_px, n_px)
    img = (colors[hit] * 255).astype(np.float32)  # -1 picks the background row
    img = cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)
    img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if title:
        cv2.putText(img, title, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (30, 30, 30), 1,
                    cv2.LINE_AA)
    return np.ascontiguousarray(img)


def save_png(path, image: np.ndarray) -> None:
    """Write an RGB uint8 image as PNG, to a temporary name first."""
    from ..io import atomic_path

    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
            raise OSError(f"{path}: could not write PNG")


def contact_sheet(images: list[np.ndarray], *, columns: int = 4) -> np.ndarray:
    """Tile equally sized images into one, row by row."""
    h, w, _ = images[0].shape
    rows = -(-len(images) // columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = im
    return sheet
