"""Photographs prepared by today's estimators (``fit --prepared DIR``) and bodies given as meshes
of any topology (``fit --body-mesh``), turned into the fitter's own inputs.

The prepared layout (the one the seed authors' follow-up publishes its inputs in; no SMPL model
file is needed, the body comes as a mesh), one folder, per photo ``N``::

    N_normal_align.png     camera-frame normals, rgb = (n + 1) / 2 * 255 in R, G, B order read
                           as RGB (x right, y up, z toward the viewer); the estimator's output
                           everywhere, so the garment label decides where the garment is
    N_seg_align.png        labels in the first channel: 60 shirt, 120 jacket, 180 trousers,
                           240 skirt (and dress); 0 elsewhere
    N_mask_full_align.png  the person (not needed here)
    N_crop_align.png       the photo, aligned (optional; drawn under the fit)
    N_body.ply             the body mesh (any topology) in the aligned frame
    ../smpl-<Category>/N_all.pt
                           optional: 4DHumans' output (``output.pred_vertices``,
                           ``output.pred_keypoints_3d``, ``output.pred_smpl_params``)

The aligned frame is orthographic, looking from +Z, with x and y in [-1, 1] across the (square)
image (x right, y up), the root joint at the origin and the body scaled by :data:`BODY_SCALE`
(0.8 for skirts and dresses, 1 otherwise): metres are aligned units / scale. The body mesh of a
torch file is a similarity (scale, a rotation by pi about x, a shift) of its ``pred_vertices``;
the similarity is recovered from the two and carries SMPL's 24 joints and the root rotation into
the aligned frame.

The priors are Anny's, so the given body is replaced by the Anny body registered to it
(:func:`warpgarment.body.register.register_anny`: joints and surface when there are joints, the
surface alone otherwise), the registration is refused when it stays far from the given surface
(:data:`MAX_SURFACE_MEAN_M`), and the images are re-framed into the camera ``warpgarment synth``
frames a body with (:meth:`warpgarment.render.Camera.framing`), which D was trained on.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np

from ..render import reframe

LABELS = {"shirt": 60, "jacket": 120, "trousers": 180, "skirt": 240, "dress": 240}
"""Label value of each category in the prepared (and the published) segmentation images."""
BODY_SCALE = {"skirt": 0.8, "dress": 0.8}
"""Scale of the aligned frame per category (aligned units per metre); 1 for the others."""
MAX_SURFACE_MEAN_M = 0.02
"""Largest mean distance [m] from the given body's surface to the registered Anny body's; a
registration further off is refused (the body is not a human body in the frame expected, or
its pose is too far from a standing start for the surface alone)."""
MIN_MASK_NEAR_BODY = 0.7
"""Least fraction of the garment's pixels within :data:`NEAR_BODY_M` of the body's silhouette."""
NEAR_BODY_M = 0.15
"""How far [m] from the body's silhouette a garment pixel may lie (a flared hem, a held skirt)."""
SMPL_JOINT_COUNT = 24


def read_body_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, faces (F, 3) int64) of a body mesh file (PLY, OBJ, ...)."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"body mesh {path}: no such file")
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many kinds on a file that is not a mesh
        raise ValueError(f"body mesh {path}: not a mesh file trimesh can read "
                         f"({type(exc).__name__}: {str(exc)[:80]})") from None
    v = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), np.float64)
    f = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 100 or len(f) < 100:
        raise ValueError(f"body mesh {path}: {len(v)} vertices and {len(f)} faces; expected a "
                         "triangle mesh of a body (at least 100 of each)")
    if not np.isfinite(v).all():
        raise ValueError(f"body mesh {path}: its vertices are not finite")
    return v, f


def register_body(vertices, *, joints: dict | None = None, init_pose: dict | None = None,
                  where: str = "body mesh", registration: dict | None = None,
                  progress: bool = False):
    """The Anny body registered to a body given by its surface (V, 3) [m] in the project's frame
    (and optionally its semantic joints); refused with a ValueError naming ``where`` and the
    figure when its mean surface distance exceeds :data:`MAX_SURFACE_MEAN_M`."""
    from ..body.register import register_anny

    reg = register_anny(vertices, joints, init_pose=init_pose, progress=progress,
                        **(registration or {}))
    if not reg.surface_mean_m <= MAX_SURFACE_MEAN_M:
        raise ValueError(f"{where}: the registered Anny body stays {reg.surface_mean_m * 1e3:.1f}"
                         f" mm (mean; 95th percentile {reg.surface_p95_m * 1e3:.1f} mm) from its"
                         f" surface, more than {MAX_SURFACE_MEAN_M * 1e3:.0f} mm: not a body in "
                         "the frame expected (metres, Y up, facing the camera)")
    return reg


def registration_figures(reg) -> dict:
    """The registration's fit, for ``fit.json`` [mm]."""
    out = {"anny_surface_mean_mm": round(reg.surface_mean_m * 1e3, 2),
           "anny_surface_p95_mm": round(reg.surface_p95_m * 1e3, 2)}
    if np.isfinite(reg.joint_rms_m):
        out["anny_joint_rms_mm"] = round(reg.joint_rms_m * 1e3, 2)
    return out


def write_inputs(normals: np.ndarray, mask: np.ndarray, source, reg, out, *, size: int = 256,
                 where: str = "normal map", photo: np.ndarray | None = None) -> dict:
    """Write ``normal.png``, ``mask.png`` and ``body.json`` into ``out``: the normals (H, W, 3)
    and garment mask (H, W) seen by camera ``source`` re-framed into the camera that frames the
    registered body ``reg.body`` as ``synth`` frames bodies (``size`` px), and, with a
    ``photo`` (H, W, 3) uint8 in ``source``'s frame, ``photo.png`` in that camera, as many pixels
    across as the photo. Returns the body.json mapping."""
    from ..io import write_json
    from ..render import Camera, encode_normals, save_png

    camera = Camera.framing(reg.body.vertices, size=size)
    n = reframe(np.asarray(normals, np.float32), source, camera, nearest=False)
    # the mask's coverage, not its nearest pixel: a pixel is the garment's where most of the
    # source pixels around its centre are (nearest sampling of a finer label aliases its edge)
    m = reframe(np.asarray(mask, np.float32), source, camera, nearest=False) >= 0.5
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    m &= norm[..., 0] > 0.5
    n = np.where(m[..., None], n / np.maximum(norm, 1e-6), 0.0)
    if not m.any():
        raise ValueError(f"{where}: no garment pixel is left in the body's frame")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_png(out / "normal.png", encode_normals(n, m))
    save_png(out / "mask.png", np.repeat((m * 255).astype(np.uint8)[..., None], 3, -1))
    if photo is not None:
        big = camera.resized(photo.shape[1])
        save_png(out / "photo.png", reframe(photo, source, big, nearest=False))
    spec = {"backend": "anny", "shape": reg.shape, "pose": reg.pose,
            "offset": reg.offset.tolist(), "camera": camera.to_dict()}
    write_json(out / "body.json", spec)
    return spec


def check_mask_near_body(mask: np.ndarray, body, camera, where: str) -> float:
    """The fraction of the garment mask's pixels within :data:`NEAR_BODY_M` of the body's
    silhouette; a ValueError naming ``where`` when it is under :data:`MIN_MASK_NEAR_BODY`."""
    import cv2

    from ..render import render

    silhouette = render([body], camera).mask(0).astype(np.uint8)
    k = 2 * int(np.ceil(NEAR_BODY_M * camera.focal)) + 1
    near = cv2.dilate(silhouette, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    fraction = float((mask & near).sum() / max(mask.sum(), 1))
    if fraction < MIN_MASK_NEAR_BODY:
        raise ValueError(f"{where}: only {fraction:.0%} of the garment's pixels lie within "
                         f"{NEAR_BODY_M * 100:.0f} cm of the body's silhouette (at least "
                         f"{MIN_MASK_NEAR_BODY:.0%} expected): the body is far from the mask")
    return fraction


def convert_body_mesh(normal, mask, body_mesh, camera_json, out, *, joints=None,
                      photo=None, size: int = 256, registration: dict | None = None,
                      progress: bool = False) -> dict:
    """``fit --body-mesh BODY --camera CAMERA.json``: the normal map and mask (the project's
    encodings) seen by the camera of ``camera_json`` (:meth:`Camera.to_dict`), the body a mesh
    file in metres in that camera's world frame (Y up, facing the camera), ``joints`` an optional
    JSON file of semantic joint positions [m], ``photo`` an optional photo in the camera's frame.
    Writes the fit's inputs into ``out`` (:func:`write_inputs`; re-framed when the camera is
    orthographic and looks straight along -Z, kept as given otherwise) and returns what the
    registration measured."""
    from ..body.types import JOINT_NAMES
    from ..render import Camera
    from .observation import read_mask, read_normal_map

    camera_json = Path(camera_json)
    if not camera_json.is_file():
        raise ValueError(f"--camera {camera_json}: no such file")
    try:
        camera = Camera.from_dict(json.loads(camera_json.read_text()))
    except (json.JSONDecodeError, ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"--camera {camera_json}: not a camera ({exc})") from None
    normals, valid = read_normal_map(normal)
    m = read_mask(mask)
    if m.shape != normals.shape[:2] or m.shape != (camera.height, camera.width):
        raise ValueError(f"mask {mask}: {m.shape[1]} x {m.shape[0]} px; the normal map is "
                         f"{normals.shape[1]} x {normals.shape[0]} and the camera "
                         f"{camera.width} x {camera.height}")
    if not m.any():
        raise ValueError(f"mask {mask}: it is empty (no garment pixel)")
    target = None
    if joints is not None:
        path = Path(joints)
        try:
            raw = json.loads(path.read_text())
            target = {k: np.asarray(v, np.float64) for k, v in raw.items()}
        except (OSError, json.JSONDecodeError, AttributeError, ValueError) as exc:
            raise ValueError(f"--joints {path}: expected a JSON object of semantic joint -> "
                             f"[x, y, z] ({exc})") from None
        unknown = sorted(set(target) - set(JOINT_NAMES))
        if unknown:
            raise ValueError(f"--joints {path}: unknown joint(s) {unknown}; expected names of "
                             f"{list(JOINT_NAMES)}")
    photo_rgb = None
    if photo is not None:
        from .run import read_photo

        photo_rgb = read_photo(photo, camera)
    vertices, _ = read_body_mesh(body_mesh)
    reg = register_body(vertices, joints=target, where=f"body mesh {body_mesh}",
                        registration=registration, progress=progress)
    check_mask_near_body(m & valid, reg.body, camera, f"body mesh {body_mesh}")
    straight = camera.kind == "orthographic" and camera.yaw == 0.0 and camera.pitch == 0.0
    if straight:
        write_inputs(normals, m & valid, camera, reg, out, size=size, where=f"normal map {normal}",
                     photo=photo_rgb)
    else:
        from ..io import write_json
        from ..render import encode_normals, save_png

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        save_png(out / "normal.png", encode_normals(normals, m & valid))
        save_png(out / "mask.png", np.repeat(((m & valid) * 255).astype(np.uint8)[..., None], 3,
                                             -1))
        if photo_rgb is not None:
            save_png(out / "photo.png", photo_rgb)
        write_json(out / "body.json", {"backend": "anny", "shape": reg.shape, "pose": reg.pose,
                                       "offset": reg.offset.tolist(),
                                       "camera": camera.to_dict()})
    return {"body_mesh": str(body_mesh), "camera": str(camera_json), "reframed": straight,
            **registration_figures(reg)}


# -- the prepared layout ------------------------------------------------------------------------

def read_4dhumans(path) -> dict:
    """4DHumans' output for one photo (``output.pred_vertices`` (1, N, 3),
    ``output.pred_keypoints_3d`` (1, K >= 24, 3), ``output.pred_smpl_params`` with
    ``global_orient`` (1, 1, 3, 3) and ``body_pose`` (1, 23, 3, 3)), as float64 numpy arrays.

    Read with ``torch.load(weights_only=True)``, numpy's array types allowed explicitly: a file
    that names anything else is refused, never run."""
    from ..io import load_torch

    path = Path(path)
    try:
        data = load_torch(path)
    except pickle.UnpicklingError as exc:
        # torch's message: a paragraph of advice, then what it met (a global, an opcode)
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        met = [ln for ln in lines if "GLOBAL" in ln or "Unsupported" in ln or "error" in ln]
        why = (met[-1] if met else lines[-1] if lines else type(exc).__name__)[:160]
        raise ValueError(f"4DHumans file {path}: refused without running it, it holds more than "
                         f"tensors and numpy arrays ({why})") from None
    except Exception as exc:  # a file torch cannot parse fails in many ways (struct, zip, ...)
        raise ValueError(f"4DHumans file {path}: not a torch file "
                         f"({type(exc).__name__}: {str(exc)[:80]})") from None
    out = data.get("output", data) if isinstance(data, dict) else None
    if not isinstance(out, dict):
        raise ValueError(f"4DHumans file {path}: expected a dictionary with an 'output' entry")
    params = out.get("pred_smpl_params")
    missing = [k for k in ("pred_vertices", "pred_keypoints_3d") if k not in out]
    if not isinstance(params, dict):
        missing.append("pred_smpl_params")
    else:
        missing += [f"pred_smpl_params.{k}" for k in ("global_orient", "body_pose")
                    if k not in params]
    if missing:
        raise ValueError(f"4DHumans file {path}: missing output.{', output.'.join(missing)}")

    def arr(x, shape, name):
        a = np.asarray(x.detach().cpu().numpy() if hasattr(x, "detach") else x, np.float64)
        if a.ndim != len(shape) or any(s is not None and a.shape[i] != s
                                       for i, s in enumerate(shape)):
            raise ValueError(f"4DHumans file {path}: {name} has shape {a.shape}, expected "
                             f"{tuple('N' if s is None else s for s in shape)}")
        if not np.isfinite(a).all():
            raise ValueError(f"4DHumans file {path}: {name} is not finite")
        return a[0]

    keypoints = arr(out["pred_keypoints_3d"], (1, None, 3), "pred_keypoints_3d")
    if len(keypoints) < SMPL_JOINT_COUNT:
        raise ValueError(f"4DHumans file {path}: pred_keypoints_3d holds {len(keypoints)} "
                         f"points, expected SMPL's {SMPL_JOINT_COUNT} joints first")
    return {"vertices": arr(out["pred_vertices"], (1, None, 3), "pred_vertices"),
            "joints": keypoints[:SMPL_JOINT_COUNT],
            "global_orient": arr(params["global_orient"], (1, 1, 3, 3), "global_orient")[0],
            "body_pose": arr(params["body_pose"], (1, 23, 3, 3), "body_pose")}


def similarity(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(scale, rotation (3, 3), shift (3,)) of the least-squares similarity carrying ``source``
    (N, 3) onto ``target`` (N, 3) (Umeyama 1991)."""
    ms, mt = source.mean(0), target.mean(0)
    a, b = source - ms, target - mt
    u, sig, vt = np.linalg.svd(b.T @ a / len(a))
    d = np.ones(3)
    d[2] = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag(d) @ vt
    scale = float((sig * d).sum() / (a ** 2).sum(1).mean())
    return scale, rot, mt - scale * rot @ ms


def _prepared_files(folder: Path, name: str | None) -> tuple[str, dict]:
    names = sorted(p.name[: -len("_normal_align.png")] for p in folder.glob("*_normal_align.png"))
    if name is None:
        if len(names) != 1:
            raise ValueError(f"--prepared {folder}: {len(names)} photos "
                             f"({', '.join(names[:8]) or 'no *_normal_align.png'}); name one "
                             "with --name")
        name = names[0]
    elif name not in names:
        raise ValueError(f"--name {name!r}: no {name}_normal_align.png in {folder}")
    files = {k: folder / f"{name}_{k}" for k in ("normal_align.png", "seg_align.png",
                                                 "crop_align.png", "body.ply")}
    for key in ("seg_align.png", "body.ply"):
        if not files[key].is_file():
            raise ValueError(f"--prepared {folder}: no {files[key].name} beside "
                             f"{name}_normal_align.png")
    return name, files


def _torch_file(folder: Path, name: str, category: str) -> Path | None:
    for parent in (folder.parent, folder):
        for sub in parent.iterdir() if parent.is_dir() else ():
            if sub.is_dir() and sub.name.lower() == f"smpl-{category}":
                path = sub / f"{name}_all.pt"
                if path.is_file():
                    return path
    return None


def _read_rgb(path: Path, what: str) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"{what} {path}: not an image OpenCV can read")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def convert_prepared(folder, category: str, out, *, name: str | None = None, size: int = 256,
                     registration: dict | None = None, progress: bool = False) -> dict:
    """Write the fit's inputs (``normal.png``, ``mask.png``, ``body.json``, and ``photo.png``
    when the folder holds the photo) for one photo of a prepared folder into ``out``; returns
    what was found and measured (the registration's joint RMS and surface distances [mm])."""
    import cv2

    from ..body import body_model
    from ..body.register import rest_arm_angle, smpl_initial_pose
    from ..body.smpl_model import SEMANTIC_JOINTS
    from ..render import Camera, decode_normals

    folder = Path(folder)
    if category not in LABELS:
        raise ValueError(f"--category {category!r}: the prepared labels cover "
                         f"{', '.join(LABELS)}")
    if not folder.is_dir():
        raise ValueError(f"--prepared {folder}: no such folder")
    name, files = _prepared_files(folder, name)
    rgb = _read_rgb(files["normal_align.png"], "normal image")
    h, w = rgb.shape[:2]
    if h != w:
        raise ValueError(f"normal image {files['normal_align.png']}: {w} x {h} px, the aligned "
                         "frame is square")
    normals, _ = decode_normals(rgb)
    lab = cv2.imread(str(files["seg_align.png"]), cv2.IMREAD_UNCHANGED)
    if lab is None:
        raise ValueError(f"segmentation {files['seg_align.png']}: not an image OpenCV can read")
    label = lab if lab.ndim == 2 else lab[..., 2]  # the first channel read as RGB
    if label.shape != (h, w):
        raise ValueError(f"segmentation {files['seg_align.png']}: {label.shape[1]} x "
                         f"{label.shape[0]} px, the normal image is {w} x {h}")
    mask = label == LABELS[category]
    if not mask.any():
        raise ValueError(f"segmentation {files['seg_align.png']}: no pixel labelled "
                         f"{LABELS[category]} ({category})")
    length = np.linalg.norm(rgb.astype(np.float32) / 255.0 * 2.0 - 1.0, axis=2)
    mask &= length > 0.5
    photo = _read_rgb(files["crop_align.png"], "photo") if files["crop_align.png"].is_file() \
        else None
    if photo is not None and photo.shape[0] != photo.shape[1]:
        raise ValueError(f"photo {files['crop_align.png']}: {photo.shape[1]} x {photo.shape[0]}"
                         " px, the aligned frame is square")

    scale = BODY_SCALE.get(category, 1.0)
    aligned, _ = read_body_mesh(files["body.ply"])
    vertices = aligned / scale
    joints = init = None
    pt = _torch_file(folder, name, category)
    if pt is not None:
        hm = read_4dhumans(pt)
        if len(hm["vertices"]) != len(aligned):
            raise ValueError(f"4DHumans file {pt}: {len(hm['vertices'])} vertices, "
                             f"{files['body.ply'].name} {len(aligned)}: they do not belong "
                             "together")
        k, rot, shift = similarity(hm["vertices"], aligned)
        residual = np.linalg.norm(k * hm["vertices"] @ rot.T + shift - aligned, axis=1).max()
        if residual > 0.01 * np.ptp(aligned, 0).max():
            raise ValueError(f"4DHumans file {pt}: its vertices are no similarity of "
                             f"{files['body.ply'].name} (residual {residual:.3f} aligned units)")
        smpl_joints = (k * hm["joints"] @ rot.T + shift) / scale
        joints = {n: smpl_joints[i] for n, i in SEMANTIC_JOINTS.items()}
        from scipy.spatial.transform import Rotation

        theta = np.zeros((SMPL_JOINT_COUNT, 3))
        theta[0] = Rotation.from_matrix(rot @ hm["global_orient"]).as_rotvec()
        theta[1:] = Rotation.from_matrix(hm["body_pose"]).as_rotvec()
        init = smpl_initial_pose(theta, rest_arm_angle(body_model("anny")))
    reg = register_body(vertices, joints=joints, init_pose=init,
                        where=f"body mesh {files['body.ply']}", registration=registration,
                        progress=progress)
    source = Camera(width=w, height=h, target=(0.0, 0.0, 0.0), extent=2.0 / scale)
    check_mask_near_body(mask, reg.body, source, f"body mesh {files['body.ply']}")
    write_inputs(normals, mask, source, reg, out, size=size,
                 where=f"normal image {files['normal_align.png']}", photo=photo)
    return {"photo": name, "folder": str(folder), "label": LABELS[category],
            "body_scale": scale, "torch_file": None if pt is None else str(pt),
            "photo_file": str(files["crop_align.png"]) if photo is not None else None,
            **registration_figures(reg)}
