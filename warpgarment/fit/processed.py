"""Reading a folder laid out like the published code's processed inputs (``fit --processed``).

The published method prepares each photograph ``NAME`` with ECON (a front normal image and SMPL
parameters), SAM + SCHP (a garment label image) and an alignment step, into::

    processed/align/NAME_normal_align.png     ECON's normals, masked by the garment label and
                                              aligned to the training camera, 256 x 256
    processed/align/NAME_bni_v2.npz           SMPL pose (72), betas (10), trans (3), scale (3)
    processed/segmentation/NAME-sam-labeled.png
                                              garment labels at ECON's 512 x 512 crop: shirt 60,
                                              jacket 120, trousers 180, skirt (and dress) 240
    processed/pose-refine/NAME_smpl_opt.npz   optional refined pose and betas (used when there)

Frames, as the published code defines them: the aligned image is an orthographic view down -z
of the root-centred SMPL body (its pelvis joint at the origin), 102.4 px per metre (2.5 m across
256 px), x right, y up; the label image is the 512 x 512 view of the body scaled by ``scale`` and
moved by ``trans``, 255 px per metre. The alignment is the least-squares similarity that carries
the body's projected joints from the second frame to the first; it is recomputed here from the
SMPL joints and carries the label into the aligned frame, where it must agree with the aligned
normals' own foreground (they were masked by it before alignment).

The normal PNG is what OpenCV wrote from ECON's (x, y, z) array: its channels, in OpenCV's read
order (B, G, R), are x (right), y (up), z (towards the camera), each ``(n + 1) / 2 * 255``.
ECON's normals and this project's share that camera frame (the published fit compares them with
mesh normals in it unchanged).

The priors are Anny's, so the SMPL body (from the user's SMPL model file) is replaced by the
Anny body registered to it (:func:`warpgarment.body.register.register_anny`; its distance to the
SMPL surface is reported), and the images are re-framed into the camera ``warpgarment synth``
frames a body with, which D was trained on. The result is the project's own three inputs
(``normal.png``, ``mask.png``, ``body.json``), written for the fit and kept in its output.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .prepared import LABELS, registration_figures, write_inputs

ALIGNED_SIZE = 256
ALIGNED_PX_PER_M = 102.4
"""The aligned frame's scale: the published orthographic camera maps 1 m to 0.8 of the image's
half-height (128 px)."""
LABEL_SIZE = 512
LABEL_PX_PER_M = 255.0
MIN_AGREEMENT = 0.8
"""Least IoU between the aligned label and the aligned normals' foreground."""


def _find(folder: Path, name: str | None) -> tuple[Path, str]:
    root = folder / "processed" if (folder / "processed" / "align").is_dir() else folder
    align = root / "align"
    if not align.is_dir():
        raise ValueError(f"--processed {folder}: no align/ folder (expected the published "
                         "layout: processed/align, processed/segmentation)")
    names = sorted(p.name[: -len("_normal_align.png")] for p in align.glob("*_normal_align.png"))
    if name is None:
        if len(names) != 1:
            raise ValueError(f"--processed {folder}: {len(names)} images in {align} "
                             f"({', '.join(names[:8]) or 'none'}); name one with --image")
        name = names[0]
    elif name not in names:
        raise ValueError(f"--image {name!r}: no {name}_normal_align.png in {align}")
    return root, name


def _smpl_params(root: Path, name: str) -> dict:
    path = root / "align" / f"{name}_bni_v2.npz"
    if not path.is_file():
        raise ValueError(f"SMPL parameters {path}: no such file")
    want = {"pose": 72, "beta": None, "trans": 3, "scale": 3}
    with np.load(path, allow_pickle=False) as d:
        missing = [k for k in want if k not in d.files]
        if missing:
            raise ValueError(f"SMPL parameters {path}: missing array(s) {missing}")
        out = {k: np.asarray(d[k], np.float64).reshape(-1) for k in want}
    refined = root / "pose-refine" / f"{name}_smpl_opt.npz"
    if refined.is_file():
        with np.load(refined, allow_pickle=False) as d:
            for k in ("pose", "beta"):
                if k in d.files:
                    out[k] = np.asarray(d[k], np.float64).reshape(-1)
        path = refined
    for k, n in want.items():
        if n is not None and out[k].shape != (n,):
            raise ValueError(f"SMPL parameters {path}: {k} has {out[k].size} values, expected {n}")
        if not np.isfinite(out[k]).all():
            raise ValueError(f"SMPL parameters {path}: {k} is not finite")
    if (out["scale"] <= 0).any():
        raise ValueError(f"SMPL parameters {path}: scale {out['scale'].tolist()} must be positive")
    out["path"] = path
    return out


def published_alignment(joints: np.ndarray, scale: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """The published alignment (2, 3), label-image pixels -> aligned pixels: the least-squares
    uniform scale and shift between the root-centred joints (J, 3) seen in the two frames."""
    j = np.asarray(joints, np.float64)
    j = j - j[0]
    adj = j * scale + trans
    src = np.stack([LABEL_SIZE / 2 + LABEL_PX_PER_M * adj[:, 0],
                    LABEL_SIZE / 2 - LABEL_PX_PER_M * adj[:, 1]], -1)
    dst = np.stack([ALIGNED_SIZE / 2 + ALIGNED_PX_PER_M * j[:, 0],
                    ALIGNED_SIZE / 2 - ALIGNED_PX_PER_M * j[:, 1]], -1)
    a = np.zeros((2 * len(j), 3))
    a[:, 0] = src.reshape(-1)
    a[0::2, 1] = 1.0
    a[1::2, 2] = 1.0
    k, tx, ty = np.linalg.lstsq(a, dst.reshape(-1), rcond=None)[0]
    return np.array([[k, 0.0, tx], [0.0, k, ty]])


def aligned_camera():
    """The published aligned frame as a :class:`~warpgarment.render.Camera`."""
    from ..render import Camera

    return Camera(width=ALIGNED_SIZE, height=ALIGNED_SIZE, target=(0.0, 0.0, 0.0),
                  extent=ALIGNED_SIZE / ALIGNED_PX_PER_M)


def _square_image(path: Path, what: str, size: int, unreadable: str, expected: str):
    """The image at ``path`` (OpenCV's BGR), ``size`` pixels square, or a ValueError naming it
    (``what``) and saying ``unreadable`` or its size and ``expected``."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"{what} {path}: {unreadable}")
    if img.shape[:2] != (size, size):
        raise ValueError(f"{what} {path}: {img.shape[1]} x {img.shape[0]} px, {expected}")
    return img


def convert_processed(folder, category: str, smpl_model, out, *, name: str | None = None,
                      size: int = 256, registration: dict | None = None,
                      progress: bool = False) -> dict:
    """Write the project's inputs (``normal.png``, ``mask.png``, ``body.json``) for one image of
    a published processed folder into ``out``; returns what was found and measured.
    ``registration``: keyword arguments for :func:`~warpgarment.body.register.register_anny`."""
    import cv2

    from ..body import body_model
    from ..body.register import register_anny, rest_arm_angle, smpl_initial_pose
    from ..body.smpl_model import SEMANTIC_JOINTS, SMPLModel
    from ..io import write_json
    from ..render import decode_normals

    folder = Path(folder)
    if category not in LABELS:
        raise ValueError(f"--category {category!r}: the published labels cover "
                         f"{', '.join(LABELS)}")
    if smpl_model is None:
        raise ValueError("--processed needs --smpl-model PATH: the SMPL model file (.pkl or "
                         ".npz) the published bodies are given in")
    if not folder.is_dir():
        raise ValueError(f"--processed {folder}: no such folder")
    root, name = _find(folder, name)
    params = _smpl_params(root, name)

    normal_path = root / "align" / f"{name}_normal_align.png"
    label_path = root / "segmentation" / f"{name}-sam-labeled.png"
    img = _square_image(normal_path, "normal image", ALIGNED_SIZE, "not an image OpenCV can read",
                        f"the aligned frame is {ALIGNED_SIZE} x {ALIGNED_SIZE}")
    normals, valid = decode_normals(img)  # OpenCV's channel order is ECON's (x, y, z)
    lab = _square_image(label_path, "segmentation", LABEL_SIZE, "no such file, or not an image",
                        f"expected ECON's {LABEL_SIZE} x {LABEL_SIZE} crop")
    garment = lab[..., 0] == LABELS[category]
    if not garment.any():
        raise ValueError(f"segmentation {label_path}: no pixel labelled {LABELS[category]} "
                         f"({category})")

    smpl = SMPLModel(smpl_model)
    try:
        body = smpl.body(shape=params["beta"], pose=params["pose"])
    except ValueError as exc:
        raise ValueError(f"SMPL parameters {params['path']} with model {smpl_model}: "
                         f"{exc}") from None
    root_joint = body.joints[0].copy()
    warp = published_alignment(body.joints, params["scale"], params["trans"])
    label = cv2.warpAffine(garment.astype(np.uint8), warp, (ALIGNED_SIZE, ALIGNED_SIZE),
                           flags=cv2.INTER_NEAREST) > 0
    agreement = float((label & valid).sum() / max((label | valid).sum(), 1))
    if agreement < MIN_AGREEMENT:
        raise ValueError(f"segmentation {label_path}: its {category} label, aligned with the "
                         f"SMPL parameters, overlaps {normal_path}'s foreground at IoU "
                         f"{agreement:.2f} (< {MIN_AGREEMENT}); the files do not belong together")
    mask = valid & cv2.dilate(label.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)

    vertices = body.vertices - root_joint
    joints = {n: body.joints[i] - root_joint for n, i in SEMANTIC_JOINTS.items()}
    init = smpl_initial_pose(params["pose"], rest_arm_angle(body_model("anny")))
    reg = register_anny(vertices, joints, init_pose=init, progress=progress,
                        **(registration or {}))

    write_inputs(normals, mask, aligned_camera(), reg, out, size=size,
                 where=f"normal image {normal_path}")
    info = {"image": name, "folder": str(root), "smpl_model": str(smpl_model),
            "label": LABELS[category], "label_agreement_iou": round(agreement, 4),
            **registration_figures(reg),
            "smpl_root_joint": root_joint.tolist(),
            "trans": params["trans"].tolist(), "scale": params["scale"].tolist()}
    write_json(out / "processed.json", info)
    return info
