"""Rendering meshes into the images the method reads: normal maps, masks, depth, face ids, the
front two surface layers, and the body's part and xyz maps; and the fitter's visibility set.

Dimensions: V vertices, F faces, M meshes, H x W image.

Normal maps are in the camera frame (x right, y up, z toward the viewer), unit length, from the
meshes' vertex normals interpolated across each face. A surface seen from its inside (the inner
side of a garment through an opening) shows the normal facing the camera, as a photo-based normal
estimator would. Stored as PNG they use the usual encoding ``rgb = round((n + 1) / 2 * 255)``
(R = x, G = y, B = z) with black (0, 0, 0) for the background (see :func:`encode_normals`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.types import PART_NAMES
from .camera import Camera
from .raster import covered_faces, rasterize


@dataclass(frozen=True, eq=False)
class Render:
    """What a camera sees of a list of meshes. Layer 0 is the front surface."""

    camera: Camera
    normals: np.ndarray
    """Camera-frame unit normal of the front surface, 0 on the background, (H, W, 3) float32."""
    position: np.ndarray
    """World position of the front surface [m], 0 on the background, (H, W, 3) float32."""
    depth: np.ndarray
    """Depth of the front two layers along the viewing axis [m], inf where empty,
    (2, H, W) float32."""
    face_id: np.ndarray
    """Face index within its own mesh per layer, -1 where empty, (2, H, W) int32."""
    mesh_id: np.ndarray
    """Index of the mesh (in the list rendered) per layer, -1 where empty, (2, H, W) int32."""
    bary: np.ndarray
    """Barycentric weights of the front face's corners, (H, W, 3) float32."""
    mesh_count: int
    """How many meshes were rendered (M)."""

    @property
    def masks(self) -> np.ndarray:
        """Where each mesh is the front surface, (M, H, W) bool."""
        return np.stack([self.mesh_id[0] == k for k in range(self.mesh_count)])

    def mask(self, mesh: int) -> np.ndarray:
        """(H, W) bool: pixels whose front surface is mesh number ``mesh``."""
        return self.mesh_id[0] == mesh


def _mesh_arrays(mesh, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, faces (F, 3) int64) of a Garment (its deformed positions), a
    Body, anything with ``vertices`` and ``faces``, or a (vertices, faces) pair."""
    if isinstance(mesh, tuple) and len(mesh) == 2:
        v, f = mesh
    elif hasattr(mesh, "positions") and hasattr(mesh, "faces"):
        v, f = mesh.positions, mesh.faces
    elif hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        v, f = mesh.vertices, mesh.faces
    else:
        raise ValueError(f"{name}: expected a Garment, a Body or a (vertices, faces) pair, got "
                         f"{type(mesh).__name__}")
    v = np.asarray(v, dtype=np.float64)
    f = np.asarray(f, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
        raise ValueError(f"{name}: expected finite (V, 3) vertices, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= len(v))):
        raise ValueError(f"{name}: expected (F, 3) faces indexing its {len(v)} vertices")
    return v, f


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals (V, 3) of a counter-clockwise mesh, by Max's weights (each corner's
    face normal weighted by sin(angle) / (|e1| |e2|)), which are exact for a sphere's vertices."""
    tri = vertices[faces]
    out = np.zeros_like(vertices)
    for k in range(3):
        e1 = tri[:, (k + 1) % 3] - tri[:, k]
        e2 = tri[:, (k + 2) % 3] - tri[:, k]
        c = np.cross(e1, e2)
        w = 1.0 / np.maximum((e1 * e1).sum(1) * (e2 * e2).sum(1), 1e-30)
        np.add.at(out, faces[:, k], c * w[:, None])
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-20)


def _scene(meshes):
    arrays = [_mesh_arrays(m, f"meshes[{k}]") for k, m in enumerate(meshes)]
    if not arrays:
        raise ValueError("meshes: nothing to render")
    v_off = np.cumsum([0] + [len(v) for v, _ in arrays])
    f_off = np.cumsum([0] + [len(f) for _, f in arrays])
    verts = np.concatenate([v for v, _ in arrays])
    faces = np.concatenate([f + o for (_, f), o in zip(arrays, v_off[:-1])])
    return arrays, verts, faces, f_off


GARMENT_DEPTH_OFFSET = 0.01
"""How much [m] a garment wins depth ties with the body it rests on (:func:`render`'s
``depth_offsets`` for a garment drawn with its body)."""


def render(meshes, camera: Camera, *, depth_offsets=None) -> Render:
    """Render meshes (garments, bodies, (vertices, faces) pairs) together through ``camera``.

    Every mesh is two-sided; the front two surfaces of the whole scene are kept per pixel.

    Args:
        depth_offsets: optional distance [m] per mesh by which it wins depth ties: a garment
            drawn with 0.01 covers the body it rests on even where the body's curved surface
            pokes through its flat triangles between vertices (collision keeps vertices, not
            faces, outside the body).
    """
    arrays, verts, faces, f_off = _scene(meshes)
    bias = None
    if depth_offsets is not None:
        if len(depth_offsets) != len(arrays):
            raise ValueError(f"depth_offsets: expected one per mesh ({len(arrays)}), got "
                             f"{len(depth_offsets)}")
        bias = np.concatenate([np.full(len(v), float(o)) for (v, _), o in
                               zip(arrays, depth_offsets)])
    frags = rasterize(camera.screen(verts), faces, camera.width, camera.height,
                      perspective=camera.kind == "perspective", layers=2, depth_bias=bias)
    hit = frags.face[0] >= 0
    mesh_id = np.where(frags.face >= 0, np.searchsorted(f_off, frags.face, side="right") - 1, -1)
    face_id = np.where(frags.face >= 0, frags.face - f_off[np.maximum(mesh_id, 0)], -1)
    normals = np.concatenate([vertex_normals(v, f) for v, f in arrays])
    corners = faces[frags.face[0][hit]]                                     # (P, 3)
    w = frags.bary[0][hit].astype(np.float64)                               # (P, 3)
    n_world = np.einsum("pk,pkd->pd", w, normals[corners])
    x_world = np.einsum("pk,pkd->pd", w, verts[corners])
    n_cam = n_world @ camera.rotation
    # two-sided: show the side facing the camera
    facing = np.einsum("pd,pd->p", n_cam, camera.view_directions(x_world))
    n_cam[facing < 0] *= -1.0
    n_cam /= np.maximum(np.linalg.norm(n_cam, axis=1, keepdims=True), 1e-20)
    h, wd = camera.height, camera.width
    normal_map = np.zeros((h, wd, 3), np.float32)
    normal_map[hit] = n_cam
    position = np.zeros((h, wd, 3), np.float32)
    position[hit] = x_world
    return Render(camera=camera, normals=normal_map, position=position, depth=frags.depth,
                  face_id=face_id.astype(np.int32), mesh_id=mesh_id.astype(np.int32),
                  bary=frags.bary[0], mesh_count=len(arrays))


def visible_faces(garment, body, camera: Camera, *, front: bool = False,
                  garment_offset: float = 0.0, mask: np.ndarray | None = None) -> np.ndarray:
    """Which garment faces the fitter may see, (F,) bool. By default those in the front two
    surface layers of the garment and body rendered together at some pixel (the published
    visibility test, which also takes a garment's far side behind its near side, and the part
    of it just behind an arm). ``front``: only those that are the front surface somewhere, the
    garment winning depth ties with the body by ``garment_offset`` [m] as the image's mask was
    rendered (``render(depth_offsets=...)``); with a ``mask`` (H, W) bool, also those right
    behind the body's front surface at a pixel the mask says is garment (a garment that the
    image shows but the estimate still has behind or inside the body). No gradient;
    recomputed every fitting iteration."""
    from .raster import EMPTY, rasterize_keys

    gv, gf = _mesh_arrays(garment, "garment")
    bias = None
    if body is None:
        verts, faces = gv, gf
    else:
        bv, bf = _mesh_arrays(body, "body")
        verts = np.concatenate([gv, bv])
        faces = np.concatenate([gf, bf + len(gv)])
        if garment_offset:
            bias = np.concatenate([np.full(len(gv), float(garment_offset)), np.zeros(len(bv))])
    if mask is not None:
        mask = np.asarray(mask, bool)
        if not front or mask.shape != (camera.height, camera.width):
            raise ValueError(f"visible_faces: a mask goes with front=True and the camera's "
                             f"size {(camera.height, camera.width)}, got {mask.shape}")
        buffers, _, _ = rasterize_keys(camera.screen(verts), faces, camera.width, camera.height,
                                       perspective=camera.kind == "perspective", layers=2,
                                       depth_bias=bias)
        first, second = [np.where(k != EMPTY, (k & np.uint64(0xFFFFFFFF)).astype(np.int64), -1)
                         for k in (b.numpy() for b in buffers)]
        n = len(gf)
        seen = first[(first >= 0) & (first < n)]
        behind = (first >= n) & mask.reshape(-1) & (second >= 0) & (second < n)
        seen = np.concatenate([seen, second[behind]])
    else:
        seen = covered_faces(camera.screen(verts), faces, camera.width, camera.height,
                             perspective=camera.kind == "perspective", layers=1 if front else 2,
                             depth_bias=bias)
    out = np.zeros(len(gf), dtype=bool)
    out[seen[seen < len(gf)]] = True
    return out


@dataclass(frozen=True)
class BodyMaps:
    """The body inputs of the deformation model, for the front view and the back view."""

    front_parts: np.ndarray
    """Part label per pixel, 0 background, 1 + index into PART_NAMES, (H, W) uint8."""
    front_xyz: np.ndarray
    """Body surface position in the front camera's frame [m] (origin at its target), 0 on the
    background, (H, W, 3) float32."""
    back_parts: np.ndarray
    """The same seen from behind (the camera turned pi about the up axis), (H, W) uint8."""
    back_xyz: np.ndarray
    """Back view's surface positions, also in the *front* camera's frame, (H, W, 3) float32."""

    def stacked(self) -> np.ndarray:
        """(2, 4, H, W) float32: per view, part label / 16 and xyz: the encoder's input."""
        views = []
        for parts, xyz in ((self.front_parts, self.front_xyz), (self.back_parts, self.back_xyz)):
            views.append(np.concatenate([parts[None].astype(np.float32) / len(PART_NAMES),
                                         np.moveaxis(xyz, -1, 0)]))
        return np.stack(views)


def body_maps(body, camera: Camera) -> BodyMaps:
    """Part segmentation and xyz maps of a body seen through ``camera`` and from behind."""
    if not hasattr(body, "parts"):
        raise ValueError("body: expected a Body (with per-vertex part labels)")
    out = []
    for cam in (camera, camera.turned()):
        r = render([body], cam)
        hit = r.face_id[0] >= 0
        corners = np.asarray(body.faces)[r.face_id[0][hit]]
        nearest = corners[np.arange(len(corners)), r.bary[hit].argmax(1)]
        parts = np.zeros((cam.height, cam.width), np.uint8)
        parts[hit] = np.asarray(body.parts)[nearest] + 1
        xyz = np.zeros((cam.height, cam.width, 3), np.float32)
        xyz[hit] = camera.to_camera(r.position[hit].astype(np.float64))
        out += [parts, xyz]
    return BodyMaps(*out)


def encode_normals(normals: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Camera-frame normals (H, W, 3) -> RGB uint8 (H, W, 3), ``round((n + 1) / 2 * 255)``;
    background (outside ``mask``, or where the normal is 0) black."""
    n = np.asarray(normals, dtype=np.float64)
    if n.ndim != 3 or n.shape[2] != 3:
        raise ValueError(f"normals: expected (H, W, 3), got {n.shape}")
    if mask is None:
        mask = np.linalg.norm(n, axis=2) > 0.5
    rgb = np.clip(np.round((n + 1.0) / 2.0 * 255.0), 0, 255).astype(np.uint8)
    rgb[~np.asarray(mask, bool)] = 0
    return rgb


def decode_normals(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RGB uint8 (H, W, 3) -> (unit normals (H, W, 3) float32, foreground (H, W) bool); black
    pixels are background."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"normal image: expected (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")
    valid = rgb.any(axis=2)
    n = rgb.astype(np.float32) / 255.0 * 2.0 - 1.0
    n /= np.maximum(np.linalg.norm(n, axis=2, keepdims=True), 1e-6)
    n[~valid] = 0.0
    return n, valid
