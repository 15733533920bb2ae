"""The renderer against analytic scenes: sphere normals and area, projection vs face ids, the back
view, visibility, layers, the camera's round trips."""

import math

import numpy as np
import pytest
import torch
import trimesh

from warpgarment.render import (Camera, body_maps, decode_normals, encode_normals, raycast, render,
                                visible_faces)


def sphere(radius=0.3, centre=(0.0, 1.0, 0.0), subdivisions=5):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(s.vertices) + np.asarray(centre), np.asarray(s.faces, np.int64)


def test_sphere_normals_and_area():
    v, f = sphere()
    cam = Camera(width=256, height=256, target=(0, 1, 0), extent=1.0)
    r = render([(v, f)], cam)
    radius_px = 0.3 * cam.focal
    assert abs(r.mask(0).sum() / (math.pi * radius_px**2) - 1) < 0.01
    origins, _ = cam.rays()
    xy = origins[..., :2] - [0.0, 1.0]
    rho = np.linalg.norm(xy, axis=-1)
    inner = rho < 0.9 * 0.3
    analytic = np.concatenate([xy, np.sqrt(np.maximum(0.09 - rho**2, 0))[..., None]], -1) / 0.3
    assert r.mask(0)[inner].all()
    assert np.abs(r.normals[inner] - analytic[inner]).max() < 1e-3
    # the second layer is the sphere's far side everywhere inside: coverage is watertight
    assert (r.face_id[1][inner] >= 0).all()
    tri = v[f[r.face_id[1][inner]]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (n[:, 2] < 0).all()
    assert (r.depth[1][inner] > r.depth[0][inner]).all()


@pytest.mark.parametrize("kind", ["orthographic", "perspective"])
def test_vertex_projects_onto_a_face_around_it(kind):
    v, f = sphere(subdivisions=3)
    cam = Camera.framing(v, size=200, yaw=0.4, pitch=0.2, kind=kind)
    r = render([(v, f)], cam)
    view = cam.view_directions(v) @ cam.rotation.T                  # world, toward the eye
    normal = (v - [0.0, 1.0, 0.0]) / 0.3
    front = np.flatnonzero(np.einsum("nd,nd->n", normal, view) > 0.3)
    px = cam.project(v[front])
    col, row = np.floor(px).astype(int).T
    faces_at = r.face_id[0][row, col]
    ring = [set(np.flatnonzero((f == i).any(1))) for i in front]
    assert all(face in around for face, around in zip(faces_at, ring))


def test_back_view_mirrors_front_view_of_a_symmetric_body():
    v, f = sphere(subdivisions=4)
    v = v.copy()
    v[:, 0] += 0.4 * (v[:, 1] - 1.0) ** 2 + 0.1 * (v[:, 1] - 1.0)   # asymmetric left-right
    v[:, 1] += 0.2 * v[:, 0]                                         # and tilted
    cam = Camera(width=128, height=128, target=(0.0, 1.0, 0.0), extent=1.0)
    front, back = render([(v, f)], cam), render([(v, f)], cam.turned())
    assert not np.array_equal(front.mask(0), front.mask(0)[:, ::-1])
    assert np.array_equal(back.mask(0), front.mask(0)[:, ::-1])
    mirrored = front.normals[:, ::-1] * np.array([-1.0, 1.0, 1.0], np.float32)
    assert np.abs(back.normals - mirrored).max() < 1e-4


def test_visibility_behind_and_in_front_of_the_body():
    body = sphere(radius=0.4)
    patch = trimesh.creation.box(extents=(0.2, 0.2, 0.01))
    pv, pf = np.asarray(patch.vertices), np.asarray(patch.faces)
    cam = Camera(width=128, height=128, target=(0, 1, 0), extent=1.2)
    behind = (pv + [0.0, 1.0, -0.6], pf)
    in_front = (pv + [0.0, 1.0, 0.6], pf)
    assert not visible_faces(behind, body, cam).any()
    r = render([behind, body], cam)
    assert r.masks.shape == (2, 128, 128) and not r.masks[0].any() and r.masks[1].any()
    seen = visible_faces(in_front, body, cam)
    # the patch's front and back faces are the front two layers; its edge faces are edge-on
    tri = in_front[0][pf]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    broad = np.abs(n[:, 2]) > 0.5 * np.linalg.norm(n, axis=1)
    assert seen[broad].all()
    # seen from behind, the patch behind the body is in front
    assert visible_faces(behind, body, cam.turned())[broad].all()


def test_front_visibility_sees_only_the_front_surface():
    """The published two layers also take a sheet's far side and a sheet just behind the body's
    near surface; ``front`` takes the near side only, with the mask's depth offset a sheet
    resting a little inside the body still counts as in front, and with a mask a sheet deep
    inside it counts where the mask says garment."""
    body = sphere(radius=0.4)
    cam = Camera(width=128, height=128, target=(0, 1, 0), extent=1.2)
    sheet = trimesh.creation.box(extents=(0.2, 0.2, 0.01))
    sv, sf = np.asarray(sheet.vertices), np.asarray(sheet.faces)
    tri = sv[sf]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    near = n[:, 2] > 0.5 * np.linalg.norm(n, axis=1)    # the side facing the camera (+z)
    far = n[:, 2] < -0.5 * np.linalg.norm(n, axis=1)
    outside = (sv + [0.0, 1.0, 0.6], sf)
    two, one = visible_faces(outside, body, cam), visible_faces(outside, body, cam, front=True)
    assert two[near].all() and two[far].all()
    assert one[near].all() and not one[far].any()
    # a 6 cm sheet whose near side lies 3-5 mm behind the sphere's front surface: hidden by
    # the body unless the garment wins ties by the offset the mask is rendered with
    small = sv * [0.3, 0.3, 1.0]
    inside = (small + [0.0, 1.0, 0.39], sf)
    assert visible_faces(inside, body, cam)[near].any()
    assert not visible_faces(inside, body, cam, front=True).any()
    assert visible_faces(inside, body, cam, front=True, garment_offset=0.01)[near].any()
    # 10 cm inside the body: seen through the body's front surface only where the mask says
    # garment
    deep = (small + [0.0, 1.0, 0.3], sf)
    everywhere = np.ones((128, 128), bool)
    assert not visible_faces(deep, body, cam, front=True, garment_offset=0.01).any()
    seen = visible_faces(deep, body, cam, front=True, garment_offset=0.01, mask=everywhere)
    assert seen[near].any() and not seen[far].any()
    assert not visible_faces(deep, body, cam, front=True, garment_offset=0.01,
                             mask=~everywhere).any()
    with pytest.raises(ValueError, match="mask"):
        visible_faces(deep, body, cam, front=True, mask=everywhere[:64])


def test_rasteriser_matches_ray_casting():
    v, f = sphere(subdivisions=4)
    box = trimesh.creation.box(extents=(0.3, 0.3, 0.3))
    bv = np.asarray(box.vertices) + [0.2, 1.1, 0.2]
    verts = np.concatenate([v, bv])
    faces = np.concatenate([f, np.asarray(box.faces) + len(v)])
    cam = Camera.framing(verts, size=96, yaw=0.3, pitch=0.1, kind="perspective")
    r = render([(verts, faces)], cam)
    o, d = cam.rays()
    rc = raycast(verts, faces, o, d)
    assert (r.face_id == rc.face).mean() > 0.995   # pixels straddling an edge may differ
    same = (r.face_id[0] == rc.face[0]) & (r.face_id[0] >= 0)
    assert np.abs(r.bary[same] - rc.bary[0][same]).max() < 1e-3


def test_camera_round_trips():
    cam = Camera(width=64, height=48, target=(0.1, 0.9, -0.2), yaw=0.7, pitch=0.3,
                 kind="perspective", fov=35.0, distance=2.5)
    assert Camera.from_dict(cam.to_dict()) == cam
    o, d = cam.rays()
    p = o + d * 2.0
    px = cam.project(p.reshape(-1, 3)).reshape(48, 64, 2)
    cols, rows = np.meshgrid(np.arange(64) + 0.5, np.arange(48) + 0.5)
    assert np.abs(px - np.stack([cols, rows], -1)).max() < 1e-9
    pts = torch.tensor(p.reshape(-1, 3)[:5], dtype=torch.float64, requires_grad=True)
    out = cam.project(pts)
    assert np.allclose(out.detach().numpy(), px.reshape(-1, 2)[:5])
    out.sum().backward()
    assert pts.grad is not None and torch.isfinite(pts.grad).all()
    with pytest.raises(ValueError, match="camera: missing key"):
        Camera.from_dict({"kind": "orthographic"})
    with pytest.raises(ValueError, match="camera kind"):
        Camera(width=4, height=4, kind="fisheye")


def test_framing_fills_the_height():
    v, f = sphere()
    v = v * [0.5, 3.0, 0.5]
    cam = Camera.framing(v, size=100, margin=0.05)
    rows = np.flatnonzero(render([(v, f)], cam).mask(0).any(1))
    assert rows[0] in (4, 5, 6) and rows[-1] in (93, 94, 95)


def test_normal_png_encoding_round_trip(rng):
    n = rng.normal(size=(8, 8, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mask = rng.random((8, 8)) > 0.3
    back, valid = decode_normals(encode_normals(n, mask))
    assert np.array_equal(valid, mask)
    assert np.abs(back[mask] - n[mask]).max() < 2.0 / 255 * 2
    with pytest.raises(ValueError, match="normal image"):
        decode_normals(np.zeros((4, 4), np.uint8))


def test_body_maps_left_and_right(anny_rest_body):
    from warpgarment.body import PART_NAMES

    cam = Camera.framing(anny_rest_body.vertices, size=96)
    maps = body_maps(anny_rest_body, cam)
    left = PART_NAMES.index("upperarm_l") + 1
    cols = np.arange(96)
    front_col = cols[np.nonzero(maps.front_parts == left)[1]].mean()
    back_col = cols[np.nonzero(maps.back_parts == left)[1]].mean()
    assert front_col > 48 > back_col          # the body's left is the image right from the front
    assert set(np.unique(maps.front_parts)) <= set(range(17))
    # xyz is in the front camera's frame for both views: the back surface has the smaller z
    both = (maps.front_parts > 0) & (maps.back_parts[:, ::-1] > 0)
    assert (maps.front_xyz[both][:, 2] > maps.back_xyz[:, ::-1][both][:, 2]).mean() > 0.99
    assert maps.stacked().shape == (2, 4, 96, 96)
