"""Triangle rasterisation in Warp: the front two surface layers per pixel, by depth-keyed
atomic min.

Dimensions: V vertices, F faces, L layers (1 or 2), H x W image.

Each face covers the pixel centres inside its projected triangle. A pixel keeps, per layer, the
smallest 64-bit key ``depth_bits << 32 | face``: layer 0 is the nearest surface, layer 1 the
nearest one behind it (a second pass over the faces, keeping keys above layer 0's). Coverage is
watertight: every edge function is evaluated from its lower vertex index to its higher one (so two
faces sharing an edge compute it bit for bit alike, up to sign) and a pixel centre exactly on a
shared edge belongs to exactly one of its faces (a top-left style tie rule). A second surface is
therefore never a neighbour of the first one's face on the same sheet.

The alternative, one ray per pixel against Warp's BVH (:func:`raycast`, the previews' method),
gives the same layers; ``bench/render.py`` measures both (the rasteriser is the faster one here:
most faces cover a few pixels and their setup is cheaper than a BVH traversal per pixel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)
_DEPTH_LEVELS = float(2**31)


@dataclass(frozen=True)
class Fragments:
    """What each pixel sees, per layer (layer 0 in front)."""

    face: np.ndarray
    """Face index into the rasterised face list, -1 where empty, (L, H, W) int32."""
    bary: np.ndarray
    """Barycentric weights of the face's corners at the pixel centre (perspective-correct),
    (L, H, W, 3) float32."""
    depth: np.ndarray
    """Depth along the camera axis [m], inf where empty, (L, H, W) float32."""


@wp.func
def _edge(pa: wp.vec2d, pb: wp.vec2d, p: wp.vec2d) -> wp.float64:
    return (pb[0] - pa[0]) * (p[1] - pa[1]) - (pb[1] - pa[1]) * (p[0] - pa[0])


@wp.func
def _edge_canonical(ia: int, ib: int, pa: wp.vec2d, pb: wp.vec2d, p: wp.vec2d) -> wp.float64:
    """Edge function of a -> b at p, always computed from the lower vertex index."""
    if ia < ib:
        return _edge(pa, pb, p)
    return -_edge(pb, pa, p)


@wp.func
def _inside(w: wp.float64, pa: wp.vec2d, pb: wp.vec2d) -> bool:
    """A pixel on the edge a -> b (w == 0) belongs to the face that walks the edge 'downward or
    rightward'; the face on the other side walks it the other way."""
    if w > wp.float64(0.0):
        return True
    if w < wp.float64(0.0):
        return False
    dy = pb[1] - pa[1]
    return dy > wp.float64(0.0) or (dy == wp.float64(0.0) and pb[0] - pa[0] > wp.float64(0.0))


@wp.kernel(enable_backward=False)
def _raster(screen: wp.array(dtype=wp.vec3d), faces: wp.array(dtype=wp.vec3i), width: int,
            height: int, perspective: int, depth_lo: wp.float64, depth_scale: wp.float64,
            front: wp.array(dtype=wp.uint64), second_pass: int, keys: wp.array(dtype=wp.uint64)):
    f = wp.tid()
    tri = faces[f]
    i0 = tri[0]
    i1 = tri[1]
    i2 = tri[2]
    s0 = screen[i0]
    s1 = screen[i1]
    s2 = screen[i2]
    if perspective != 0:
        if s0[2] <= wp.float64(0.0) or s1[2] <= wp.float64(0.0) or s2[2] <= wp.float64(0.0):
            return
    p0 = wp.vec2d(s0[0], s0[1])
    p1 = wp.vec2d(s1[0], s1[1])
    p2 = wp.vec2d(s2[0], s2[1])
    area = _edge_canonical(i0, i1, p0, p1, p2)
    if area == wp.float64(0.0):
        return
    if area < wp.float64(0.0):  # walk the triangle the positive way round
        j = i1
        i1 = i2
        i2 = j
        q1 = p1
        p1 = p2
        p2 = q1
        r1 = s1
        s1 = s2
        s2 = r1
        area = -area
    col_lo = wp.max(int(wp.ceil(wp.min(wp.min(p0[0], p1[0]), p2[0]) - wp.float64(0.5))), 0)
    col_hi = wp.min(int(wp.floor(wp.max(wp.max(p0[0], p1[0]), p2[0]) - wp.float64(0.5))),
                    width - 1)
    row_lo = wp.max(int(wp.ceil(wp.min(wp.min(p0[1], p1[1]), p2[1]) - wp.float64(0.5))), 0)
    row_hi = wp.min(int(wp.floor(wp.max(wp.max(p0[1], p1[1]), p2[1]) - wp.float64(0.5))),
                    height - 1)
    for row in range(row_lo, row_hi + 1):
        for col in range(col_lo, col_hi + 1):
            p = wp.vec2d(wp.float64(col) + wp.float64(0.5), wp.float64(row) + wp.float64(0.5))
            w2 = _edge_canonical(i0, i1, p0, p1, p)
            w0 = _edge_canonical(i1, i2, p1, p2, p)
            w1 = _edge_canonical(i2, i0, p2, p0, p)
            if _inside(w2, p0, p1) and _inside(w0, p1, p2) and _inside(w1, p2, p0):
                l0 = w0 / area
                l1 = w1 / area
                l2 = w2 / area
                z = l0 * s0[2] + l1 * s1[2] + l2 * s2[2]
                if perspective != 0:
                    z = wp.float64(1.0) / (l0 / s0[2] + l1 / s1[2] + l2 / s2[2])
                t = wp.clamp((z - depth_lo) * depth_scale, wp.float64(0.0), wp.float64(1.0))
                q = wp.uint64(t * wp.float64(2147483648.0))
                key = (q << wp.uint64(32)) | wp.uint64(f)
                pix = row * width + col
                if second_pass == 0:
                    wp.atomic_min(keys, pix, key)
                elif key > front[pix]:
                    wp.atomic_min(keys, pix, key)


@wp.kernel(enable_backward=False)
def _resolve(screen: wp.array(dtype=wp.vec3d), faces: wp.array(dtype=wp.vec3i), width: int,
             perspective: int, keys: wp.array(dtype=wp.uint64), face_out: wp.array(dtype=wp.int32),
             bary_out: wp.array(dtype=wp.vec3f), depth_out: wp.array(dtype=wp.float32)):
    """Face, barycentric weights and depth of each pixel's winning key."""
    pix = wp.tid()
    key = keys[pix]
    if key == wp.uint64(0xFFFFFFFFFFFFFFFF):
        face_out[pix] = -1
        bary_out[pix] = wp.vec3f(0.0, 0.0, 0.0)
        depth_out[pix] = wp.float32(wp.inf)
        return
    f = int(key & wp.uint64(0xFFFFFFFF))
    tri = faces[f]
    s0 = screen[tri[0]]
    s1 = screen[tri[1]]
    s2 = screen[tri[2]]
    row = pix // width
    col = pix - row * width
    p = wp.vec2d(wp.float64(col) + wp.float64(0.5), wp.float64(row) + wp.float64(0.5))
    p0 = wp.vec2d(s0[0], s0[1])
    p1 = wp.vec2d(s1[0], s1[1])
    p2 = wp.vec2d(s2[0], s2[1])
    area = _edge(p0, p1, p2)
    l0 = _edge(p1, p2, p) / area
    l1 = _edge(p2, p0, p) / area
    l2 = _edge(p0, p1, p) / area
    z = l0 * s0[2] + l1 * s1[2] + l2 * s2[2]
    if perspective != 0:
        a0 = l0 / s0[2]
        a1 = l1 / s1[2]
        a2 = l2 / s2[2]
        z = wp.float64(1.0) / (a0 + a1 + a2)
        l0 = a0 * z
        l1 = a1 * z
        l2 = a2 * z
    face_out[pix] = f
    bary_out[pix] = wp.vec3f(wp.float32(l0), wp.float32(l1), wp.float32(l2))
    depth_out[pix] = wp.float32(z)


def rasterize_keys(screen: np.ndarray, faces: np.ndarray, width: int, height: int, *,
                   perspective: bool, layers: int = 2,
                   depth_bias: np.ndarray | None = None) -> tuple[list, wp.array, wp.array]:
    """The per-layer key buffers (Warp arrays of H*W uint64) and the uploaded (unbiased)
    screen points and faces."""
    import sim

    sim.init_warp()
    if layers not in (1, 2):
        raise ValueError(f"layers: expected 1 or 2, got {layers!r}")
    screen = np.ascontiguousarray(screen, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    if len(faces) >= 2**32:
        raise ValueError("faces: at most 2^32 faces can be rasterised at once")
    s_wp = wp.array(screen, dtype=wp.vec3d, device="cpu")
    f_wp = wp.array(faces, dtype=wp.vec3i, device="cpu")
    keyed = s_wp
    if depth_bias is not None:  # layers decided on biased depths; what is reported is unbiased
        biased = screen.copy()
        biased[:, 2] -= np.asarray(depth_bias, dtype=np.float64)
        keyed = wp.array(biased, dtype=wp.vec3d, device="cpu")
        screen = biased
    z = screen[:, 2]
    lo = float(z.min()) if len(z) else 0.0
    span = float(z.max() - lo) if len(z) else 1.0
    scale = 1.0 / max(span * 1.0001, 1e-9)
    buffers = []
    for layer in range(layers):
        keys = wp.array(np.full(width * height, EMPTY, dtype=np.uint64), dtype=wp.uint64,
                        device="cpu")
        front = buffers[0] if layer else keys
        wp.launch(_raster, len(faces), inputs=[keyed, f_wp, width, height, int(perspective),
                                               lo, scale, front, layer, keys], device="cpu")
        buffers.append(keys)
    return buffers, s_wp, f_wp


def rasterize(screen: np.ndarray, faces: np.ndarray, width: int, height: int, *,
              perspective: bool = False, layers: int = 2,
              depth_bias: np.ndarray | None = None) -> Fragments:
    """Rasterise triangles given in screen space.

    Args:
        screen: (V, 3) float of (column, row, depth [m]) per vertex (``Camera.screen``).
        faces: (F, 3) int, either winding (two-sided).
        width, height: image size [px].
        perspective: interpolate 1/depth (perspective-correct) instead of depth.
        layers: 1 (front surface) or 2 (front two surfaces).
        depth_bias: optional (V,) [m] per vertex, brought forward by that much when deciding
            which surface is in front (the reported depths and weights are the true ones).
    """
    buffers, s_wp, f_wp = rasterize_keys(screen, faces, width, height, perspective=perspective,
                                         layers=layers, depth_bias=depth_bias)
    n = width * height
    face = np.empty((layers, height, width), np.int32)
    bary = np.empty((layers, height, width, 3), np.float32)
    depth = np.empty((layers, height, width), np.float32)
    for layer, keys in enumerate(buffers):
        f_out = wp.empty(n, dtype=wp.int32, device="cpu")
        b_out = wp.empty(n, dtype=wp.vec3f, device="cpu")
        d_out = wp.empty(n, dtype=wp.float32, device="cpu")
        wp.launch(_resolve, n, inputs=[s_wp, f_wp, width, int(perspective), keys],
                  outputs=[f_out, b_out, d_out], device="cpu")
        face[layer] = f_out.numpy().reshape(height, width)
        bary[layer] = b_out.numpy().reshape(height, width, 3)
        depth[layer] = d_out.numpy().reshape(height, width)
    return Fragments(face=face, bary=bary, depth=depth)


def covered_faces(screen: np.ndarray, faces: np.ndarray, width: int, height: int, *,
                  perspective: bool = False, layers: int = 2,
                  depth_bias: np.ndarray | None = None) -> np.ndarray:
    """Indices of the faces that are in the front ``layers`` surfaces at some pixel, sorted
    (``depth_bias`` as in :func:`rasterize`)."""
    buffers, _, _ = rasterize_keys(screen, faces, width, height, perspective=perspective,
                                   layers=layers, depth_bias=depth_bias)
    keys = np.concatenate([b.numpy() for b in buffers])
    keys = keys[keys != EMPTY]
    return np.unique((keys & np.uint64(0xFFFFFFFF)).astype(np.int64))


@wp.kernel(enable_backward=False)
def _cast(mesh: wp.uint64, origins: wp.array(dtype=wp.vec3f), directions: wp.array(dtype=wp.vec3f),
          layers: int, face_out: wp.array2d(dtype=wp.int32), bary_out: wp.array2d(dtype=wp.vec3f),
          t_out: wp.array2d(dtype=wp.float32)):
    pix = wp.tid()
    o = origins[pix]
    d = directions[pix]
    start = float(0.0)
    for layer in range(layers):
        face_out[layer, pix] = -1
        bary_out[layer, pix] = wp.vec3f(0.0, 0.0, 0.0)
        t_out[layer, pix] = wp.inf
    for layer in range(layers):
        q = wp.mesh_query_ray(mesh, o + d * start, d, 1.0e6)
        if not q.result:
            return
        face_out[layer, pix] = q.face
        bary_out[layer, pix] = wp.vec3f(q.u, q.v, 1.0 - q.u - q.v)
        t_out[layer, pix] = start + q.t
        start = start + q.t + 1.0e-5


def raycast(vertices: np.ndarray, faces: np.ndarray, origins: np.ndarray,
            directions: np.ndarray, *, layers: int = 2) -> Fragments:
    """The same layers by ray casting against a Warp BVH (one ray per pixel, restarted just past
    each hit). ``origins``/``directions``: (H, W, 3) world rays (``Camera.rays``). Depth here is
    the distance along the ray [m]."""
    import sim

    sim.init_warp()
    h, w, _ = origins.shape
    mesh = wp.Mesh(points=wp.array(np.asarray(vertices, np.float32), dtype=wp.vec3f, device="cpu"),
                   indices=wp.array(np.asarray(faces, np.int32).reshape(-1), dtype=wp.int32,
                                    device="cpu"))
    n = h * w
    f_out = wp.empty((layers, n), dtype=wp.int32, device="cpu")
    b_out = wp.empty((layers, n), dtype=wp.vec3f, device="cpu")
    t_out = wp.empty((layers, n), dtype=wp.float32, device="cpu")
    wp.launch(_cast, n, inputs=[mesh.id, wp.array(origins.reshape(-1, 3).astype(np.float32),
                                                  dtype=wp.vec3f, device="cpu"),
                                wp.array(directions.reshape(-1, 3).astype(np.float32),
                                         dtype=wp.vec3f, device="cpu"), layers],
              outputs=[f_out, b_out, t_out], device="cpu")
    # Warp's (u, v) weight the face's first two corners... as (u, v, 1 - u - v)
    return Fragments(face=f_out.numpy().reshape(layers, h, w),
                     bary=b_out.numpy().reshape(layers, h, w, 3),
                     depth=t_out.numpy().reshape(layers, h, w))
