"""Photographs prepared by today's estimators (``fit --prepared``) and bodies given as meshes
(``fit --body-mesh``).

The fixtures are factory samples rendered into the prepared layout: the sample's Anny body
written as the body PLY in the aligned frame, its normals and garment label rendered at 512 px,
and optionally a 4DHumans-style torch file whose vertices are a similarity of the PLY's."""

import json
import pickle

import cv2
import numpy as np
import pytest
import torch

from warpgarment.body.anny_model import SEMANTIC_BONES
from warpgarment.body.smpl_model import SEMANTIC_JOINTS
from warpgarment.fit.prepared import (
    BODY_SCALE,
    LABELS,
    MAX_SURFACE_MEAN_M,
    check_mask_near_body,
    convert_body_mesh,
    convert_prepared,
    read_4dhumans,
    read_body_mesh,
    register_body,
    similarity,
)
from warpgarment.io import write_ply
from warpgarment.render import Camera, render

ALIGNED = 512
GARMENT_OFFSET = 0.01  # the garment wins depth ties with the body, as the factory renders it
TORCH_SCALE, TORCH_SHIFT = 1.3, np.array([0.1, -0.2, 3.0])
FLIP = np.diag([1.0, -1.0, -1.0])  # a rotation by pi about x


def _sample(shirts, index=0):
    from warpgarment.deform.data import sample_body
    from warpgarment.synth.sample import read_sample

    folder = sorted(p for p in shirts.iterdir() if (p / "sample.npz").is_file())[index]
    s = read_sample(folder)
    return s, sample_body(s)


def _root(body):
    return body.joints[body.joint_names.index(SEMANTIC_BONES["pelvis"])]


def prepared_scene(folder, s, body, *, category="shirt", name="img", torch_file=False,
                   photo=True):
    """Write one photo ``name`` of a sample into ``folder`` in the prepared layout; returns the
    true garment positions [m] in the world frame."""
    folder.mkdir(parents=True, exist_ok=True)
    scale = BODY_SCALE.get(category, 1.0)
    root = _root(body)

    def aligned(x):
        return (np.asarray(x, np.float64) - root) * scale

    cam = Camera(width=ALIGNED, height=ALIGNED, target=(0.0, 0.0, 0.0), extent=2.0)
    r = render([(aligned(s["positions"]), s["faces"]), (aligned(body.vertices), body.faces)], cam,
               depth_offsets=(GARMENT_OFFSET * scale, 0.0))
    person = r.mask(0) | r.mask(1)
    rgb = np.clip(np.round((r.normals + 1) / 2 * 255), 0, 255).astype(np.uint8)
    rgb[~person] = (120, 130, 250)  # an estimator writes normals everywhere
    cv2.imwrite(str(folder / f"{name}_normal_align.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    seg = np.zeros((ALIGNED, ALIGNED, 3), np.uint8)
    seg[r.mask(0)] = LABELS[category]
    cv2.imwrite(str(folder / f"{name}_seg_align.png"), seg)
    cv2.imwrite(str(folder / f"{name}_mask_full_align.png"), person.astype(np.uint8) * 255)
    if photo:
        shade = (np.clip(r.normals[..., 2:], 0, 1) * 200 + 30).astype(np.uint8)
        cv2.imwrite(str(folder / f"{name}_crop_align.png"), np.repeat(shade, 3, -1))
    write_ply(folder / f"{name}_body.ply", aligned(body.vertices), body.faces)
    if torch_file:
        write_torch_file(folder.parent / f"smpl-{category.capitalize()}" / f"{name}_all.pt",
                         aligned(body.vertices), aligned(_smpl_joints(body)), s["body"]["pose"])
    return np.asarray(s["positions"], np.float64)


def _smpl_joints(body):
    """Anny's semantic joints at SMPL's 24 joint indices (the others at their parents')."""
    out = np.zeros((24, 3))
    for sem, index in SEMANTIC_JOINTS.items():
        out[index] = body.joints[body.joint_names.index(SEMANTIC_BONES[sem])]
    for index, parent in ((10, 7), (11, 8), (22, 20), (23, 21)):
        out[index] = out[parent]
    return out


def _smpl_rotations(pose: dict) -> np.ndarray:
    """SMPL's 24 rotation matrices for an Anny pose: the inverse of
    :func:`~warpgarment.body.register.smpl_initial_pose` (shoulders back to a T-pose rest)."""
    from scipy.spatial.transform import Rotation

    from warpgarment.body import body_model
    from warpgarment.body.register import rest_arm_angle

    arm = rest_arm_angle(body_model("anny"))
    theta = np.zeros((24, 3))
    for name, r in pose.items():
        theta[SEMANTIC_JOINTS[name]] = r
    for name, sign in (("shoulder_l", 1.0), ("shoulder_r", -1.0)):
        lift = Rotation.from_rotvec([0.0, 0.0, sign * arm])
        theta[SEMANTIC_JOINTS[name]] = (Rotation.from_rotvec(theta[SEMANTIC_JOINTS[name]]) *
                                  lift.inv()).as_rotvec()
    return Rotation.from_rotvec(theta).as_matrix()


def _to_4dhumans(points):
    """4DHumans' frame from the aligned one: the inverse of the similarity the layout names."""
    return ((np.asarray(points) - TORCH_SHIFT) / TORCH_SCALE) @ FLIP


def write_torch_file(path, vertices, joints, pose, **extra):
    path.parent.mkdir(parents=True, exist_ok=True)
    rot = _smpl_rotations(pose)
    keypoints = np.concatenate([_to_4dhumans(joints), np.zeros((21, 3))])
    output = {"pred_vertices": torch.from_numpy(_to_4dhumans(vertices)[None]).float(),
              "pred_keypoints_3d": torch.from_numpy(keypoints[None]).float(),
              "pred_smpl_params": {
                  "global_orient": torch.from_numpy(FLIP @ rot[0])[None, None].float(),
                  "body_pose": torch.from_numpy(rot[1:])[None].float(),
                  "betas": torch.zeros(1, 10)},
              "box_center": np.array([256.0, 256.0], np.float32), **extra}
    torch.save({"output": output}, path)


def _iou(a, b):
    return float((a & b).sum() / max((a | b).sum(), 1))


def _check_round_trip(inputs, truth, s, body):
    from warpgarment.fit.observation import read_observation

    obs = read_observation(*(inputs / f for f in ("normal.png", "mask.png", "body.json")))
    # the re-framed label is what the registered body's camera sees of the true garment
    r = render([(truth, s["faces"]), body], obs.camera, depth_offsets=(GARMENT_OFFSET, 0.0))
    assert _iou(r.mask(0), obs.mask) >= 0.98
    both = r.mask(0) & obs.mask
    cos = (r.normals[both] * obs.normal_map[both]).sum(-1)
    assert np.degrees(np.arccos(np.clip(np.median(cos), -1, 1))) < 3.0
    return obs


@pytest.mark.slow
def test_prepared_layout_gives_the_fit_inputs(shirts, tmp_path):
    """Without the torch file: the surface alone, from a standing start, in the skirts' 0.8
    frame (with it, the next test)."""
    s, body = _sample(shirts)
    truth = prepared_scene(tmp_path / "photos", s, body, category="skirt")
    info = convert_prepared(tmp_path / "photos", "skirt", tmp_path / "inputs")
    assert info["photo"] == "img" and info["body_scale"] == BODY_SCALE["skirt"] == 0.8
    assert info["torch_file"] is None and "anny_joint_rms_mm" not in info
    assert info["anny_surface_mean_mm"] <= 10.0
    obs = _check_round_trip(tmp_path / "inputs", truth, s, body)
    # the photo is carried into the same camera, at the photo's resolution
    photo = cv2.imread(str(tmp_path / "inputs" / "photo.png"))
    assert photo.shape[:2] == (2 * obs.camera.height, 2 * obs.camera.width)


@pytest.mark.slow
def test_fit_prepared_writes_both_states_and_the_photo_overlay(shirts, tiny_model, tmp_path,
                                                               monkeypatch, capsys):
    from warpgarment.cli import main

    s, body = _sample(shirts, 1)
    truth = prepared_scene(tmp_path / "photos", s, body, name="a", torch_file=True)
    prepared_scene(tmp_path / "photos", s, body, name="b", photo=False)
    out = tmp_path / "fit"
    _, weights = tiny_model
    args = ["fit", "--prepared", str(tmp_path / "photos"), "--category", "shirt", "--weights",
            str(weights), "--out", str(out), "--quiet", "--set", "stage_a.iterations=3",
            "--set", "stage_b.iterations=3", "--set", "settle.frames=5"]
    assert main(args) == 2  # two photos: which one?
    assert "name one with --name" in capsys.readouterr().err
    assert main(args + ["--name", "a"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"iou", "settled_iou"} <= set(line)
    for name in ("garment.ply", "settled.ply", "garment.usdc", "photo_overlay.png",
                 "inputs/normal.png", "inputs/mask.png", "inputs/body.json", "inputs/photo.png"):
        assert (out / name).is_file(), name
    report = json.loads((out / "fit.json").read_text())
    # with the torch file: joints and surface, in the others' 1.0 frame
    info = report["prepared"]
    assert info["photo"] == "a" and info["body_scale"] == 1.0 and info["torch_file"]
    assert info["anny_surface_mean_mm"] <= 10.0
    assert info["anny_joint_rms_mm"] < 15.0  # Anny's own joints, given as SMPL's
    _check_round_trip(out / "inputs", truth, s, body)
    assert set(report["states"]) == {"fitted", "settled"}
    overlay = cv2.imread(str(out / "photo_overlay.png"))
    photo = cv2.imread(str(out / "inputs" / "photo.png"))
    # the photo, then the fitted and the settled garment over it
    assert overlay.shape == (photo.shape[0], 3 * photo.shape[1], 3)
    assert np.abs(overlay[:, photo.shape[1]:2 * photo.shape[1]].astype(int) -
                  photo.astype(int)).max() > 50


def test_prepared_bad_input_is_refused_naming_the_file(shirts, tmp_path, capsys):
    from warpgarment.cli import main

    s, body = _sample(shirts)
    photos = tmp_path / "photos"
    prepared_scene(photos, s, body, name="img")
    out = tmp_path / "out"

    def refused(extra, match, folder=photos):
        assert main(["fit", "--prepared", str(folder), "--category", "shirt", "--out", str(out),
                     "--quiet", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, err
        assert not out.exists()
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]

    refused(["--name", "other"], "--name 'other': no other_normal_align.png")
    refused([], "no such folder", folder=tmp_path / "none")
    # a label with no pixel of the category
    assert main(["fit", "--prepared", str(photos), "--category", "trousers", "--out", str(out),
                 "--quiet"]) == 2
    assert "img_seg_align.png: no pixel labelled 180" in capsys.readouterr().err
    # a body mesh that is not a mesh
    broken = tmp_path / "broken"
    prepared_scene(broken, s, body, name="img")
    (broken / "img_body.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 2\n")
    refused([], "img_body.ply", folder=broken)
    # a torch file that lacks the keys, one that carries code, one of another body
    marker = tmp_path / "ran"
    bad_pt = tmp_path / "smpl-Shirt" / "img_all.pt"
    bad_pt.parent.mkdir()
    torch.save({"output": {"pred_vertices": torch.zeros(1, 5, 3)}}, bad_pt)
    refused([], "img_all.pt: missing output.pred_keypoints_3d")

    class Shell:
        def __reduce__(self):
            import os

            return (os.system, (f"touch {marker}",))

    bad_pt.write_bytes(pickle.dumps({"output": Shell()}))  # a plain pickle
    refused([], "img_all.pt: refused without running it")
    torch.save({"output": {"pred_vertices": Shell()}}, bad_pt)
    refused([], "GLOBAL posix.system")
    assert not marker.exists()
    write_torch_file(bad_pt, np.zeros((50, 3)), np.zeros((24, 3)), {})
    refused([], "img_all.pt: 50 vertices")


def test_read_4dhumans_and_the_similarity(tmp_path, anny_rest_body):
    rng = np.random.default_rng(0)
    v = anny_rest_body.vertices[::50]
    path = tmp_path / "x_all.pt"
    write_torch_file(path, v, v[:24], {})
    got = read_4dhumans(path)
    assert got["vertices"].shape == (len(v), 3) and got["joints"].shape == (24, 3)
    assert got["body_pose"].shape == (23, 3, 3)
    k, rot, shift = similarity(got["vertices"], v)
    assert k == pytest.approx(TORCH_SCALE, rel=1e-5)
    np.testing.assert_allclose(rot, FLIP, atol=1e-5)
    np.testing.assert_allclose(shift, TORCH_SHIFT, atol=1e-4)
    # a random similarity is found exactly
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    k2, r2, t2 = similarity(v, 0.7 * v @ q.T + [1.0, 2.0, 3.0])
    assert k2 == pytest.approx(0.7) and np.allclose(r2, q) and np.allclose(t2, [1, 2, 3])
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ValueError, match="junk.pt: not a torch file"):
        read_4dhumans(tmp_path / "junk.pt")


def test_body_far_from_the_mask_and_registrations_far_off_are_refused(anny_rest_body):
    body = anny_rest_body
    cam = Camera.framing(body.vertices, size=128)
    near = render([body], cam).mask(0)
    assert check_mask_near_body(near, body, cam, "b.ply") == 1.0
    far = np.zeros_like(near)
    far[:, :10] = True  # a strip at the image's edge, away from the body
    with pytest.raises(ValueError, match="b.ply: only 0% of the garment's pixels .* far from"):
        check_mask_near_body(far, body, cam, "b.ply")
    # a sphere is no body: the registration stays far from it and is refused with the figure
    import trimesh

    ball = trimesh.creation.icosphere(3, radius=0.6).vertices
    with pytest.raises(ValueError, match=r"ball.ply: the registered Anny body stays \d+\.\d mm"):
        register_body(ball, where="ball.ply",
                      registration={"joint_iterations": 5, "surface_iterations": 5})
    assert MAX_SURFACE_MEAN_M == 0.02


@pytest.mark.slow
def test_fit_body_mesh_registers_any_topology(shirts, tmp_path):
    """A body given as a mesh of another topology (the sample's Anny body subdivided) in the
    camera's frame, with the normal map and mask of its image: registered by its surface."""
    import trimesh

    from warpgarment.render import encode_normals, save_png

    s, body = _sample(shirts)
    cam = Camera.framing(body.vertices, size=512)  # a photo's resolution; the fit's is 256
    r = render([(s["positions"], s["faces"]), body], cam, depth_offsets=(GARMENT_OFFSET, 0.0))
    m = r.mask(0)
    save_png(tmp_path / "normal.png", encode_normals(r.normals, m))
    save_png(tmp_path / "mask.png", np.repeat((m * 255).astype(np.uint8)[..., None], 3, -1))
    (tmp_path / "camera.json").write_text(json.dumps(cam.to_dict()))
    # another topology: every triangle split in four
    remeshed = trimesh.Trimesh(*trimesh.remesh.subdivide(body.vertices, body.faces),
                               process=False)
    remeshed.export(tmp_path / "body.ply")
    v, f = read_body_mesh(tmp_path / "body.ply")
    assert len(v) != len(body.vertices)
    info = convert_body_mesh(tmp_path / "normal.png", tmp_path / "mask.png",
                             tmp_path / "body.ply", tmp_path / "camera.json", tmp_path / "in")
    assert info["reframed"] and info["anny_surface_mean_mm"] <= 10.0
    _check_round_trip(tmp_path / "in", np.asarray(s["positions"], np.float64), s, body)


def test_torch_files_are_read_without_running_code(tmp_path):
    """Training checkpoints and 4DHumans files: tensors, numbers, strings and numpy arrays and
    scalars come back; a file naming any other callable is refused before it runs."""
    from warpgarment.io import load_torch

    state = {"net": {"w": torch.ones(2)}, "history": [{"loss": np.float64(0.5)}],
             "ids": [np.str_("a")], "mask": np.array([True, False]), "epoch": 3}
    torch.save(state, tmp_path / "ok.pt")
    back = load_torch(tmp_path / "ok.pt")
    assert back["history"][0]["loss"] == 0.5 and back["epoch"] == 3
    assert torch.equal(back["net"]["w"], torch.ones(2)) and back["mask"].tolist() == [True, False]
    marker = tmp_path / "ran"

    class Shell:
        def __reduce__(self):
            import os

            return (os.system, (f"touch {marker}",))

    torch.save({"history": [Shell()]}, tmp_path / "bad.pt")
    with pytest.raises(pickle.UnpicklingError, match="posix.system"):
        load_torch(tmp_path / "bad.pt")
    assert not marker.exists()


def test_fit_sources_of_the_image_are_checked_before_any_work(tmp_path, capsys):
    from warpgarment.cli import main

    base = ["fit", "--category", "shirt", "--out", str(tmp_path / "out"), "--quiet"]
    cases = [
        (["--prepared", str(tmp_path), "--normal", "n.png"], "--prepared: it gives the image, "
         "not --normal"),
        (["--prepared", str(tmp_path), "--processed", str(tmp_path)], "--processed and "
         "--prepared: give one source"),
        (["--normal", "n.png", "--mask", "m.png", "--body-mesh", "b.ply"], "--body-mesh: needs "
         "--camera"),
        (["--normal", "n.png", "--mask", "m.png", "--body", "b.json", "--camera", "c.json"],
         "--camera: goes with --body-mesh"),
        (["--body-mesh", "b.ply", "--body", "b.json"], "--body-mesh: it gives the body, not "
         "--body"),
        (["--prepared", str(tmp_path / "none"), "--photo", "p.png"], "--photo: --prepared's "
         "folder holds its photo"),
        (["--prepared", str(tmp_path / "none")], "--prepared " + str(tmp_path / "none") +
         ": no such folder"),
    ]
    for extra, match in cases:
        assert main(base + extra) == 2, extra
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, err
    assert not (tmp_path / "out").exists()
