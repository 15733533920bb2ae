"""The published processed-input layout (``fit --processed``) and the Anny registration it uses.

No SMPL model may be shipped, so the SMPL model file here is Anny's own rest mesh written in
SMPL's format (its 24 joints placed at Anny's, its skinning Anny's bones folded onto them): a
body from it is a posed Anny-like mesh the registration must recover, in SMPL's file format and
parameters."""

import cv2
import numpy as np
import pytest

from warpgarment.body import body_model
from warpgarment.body.anny_model import SEMANTIC_BONES
from warpgarment.body.register import register_anny
from warpgarment.body.smpl_model import SEMANTIC_JOINTS, SMPLModel
from warpgarment.fit.prepared import LABELS
from warpgarment.fit.processed import (
    ALIGNED_PX_PER_M,
    LABEL_PX_PER_M,
    LABEL_SIZE,
    aligned_camera,
    convert_processed,
    published_alignment,
)
from warpgarment.render import Camera, decode_normals, render

SMPL_PARENTS = np.array([-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18,
                         19, 20, 21])


def anny_as_smpl(path):
    """Anny's default rest body as an SMPL model file (no shape or pose blend shapes)."""
    rest = body_model("anny").body()
    v, names = rest.vertices, rest.joint_names
    pos = {}
    for sem, bone in SEMANTIC_BONES.items():
        pos[SEMANTIC_JOINTS[sem]] = rest.joints[names.index(bone)]
    for j, (parent, step) in {10: (7, (0.0, -0.04, 0.1)), 11: (8, (0.0, -0.04, 0.1)),
                              22: (20, (0.08, -0.02, 0.0)), 23: (21, (-0.08, -0.02, 0.0))}.items():
        pos[j] = pos[parent] + np.asarray(step)
    reg = np.zeros((24, len(v)))
    for j in range(24):  # weights of 8 nearby vertices that reproduce the joint exactly
        near = np.argsort(((v - pos[j]) ** 2).sum(1))[:8]
        a = np.vstack([v[near].T, np.ones(8)])
        reg[j, near] = np.linalg.lstsq(a, np.append(pos[j], 1.0), rcond=None)[0]
    sem_of_bone = {b: SEMANTIC_JOINTS[s] for s, b in SEMANTIC_BONES.items()}
    bone_joint = []
    for b in range(len(names)):
        k = b
        while names[k] not in sem_of_bone and rest.parents[k] >= 0:
            k = rest.parents[k]
        bone_joint.append(sem_of_bone.get(names[k], 0))
    weights = np.zeros((len(v), 24))
    np.add.at(weights, (np.arange(len(v))[:, None].repeat(rest.skin_indices.shape[1], 1),
                        np.asarray(bone_joint)[rest.skin_indices]), rest.skin_weights)
    kintree = np.stack([np.where(SMPL_PARENTS < 0, 4294967295, SMPL_PARENTS), np.arange(24)])
    np.savez_compressed(path, v_template=v, shapedirs=np.zeros((len(v), 3, 10)),
                        posedirs=np.zeros((len(v), 3, 207), np.float32), J_regressor=reg,
                        weights=weights, kintree_table=kintree.astype(np.int64),
                        f=rest.faces)
    return path


@pytest.fixture(scope="module")
def smpl_file(tmp_path_factory):
    return anny_as_smpl(tmp_path_factory.mktemp("smpl") / "ANNY_AS_SMPL.npz")


POSE = np.zeros((24, 3))
POSE[0] = (0.0, 0.3, 0.0)       # turned a little
POSE[1] = (-0.35, 0.0, 0.05)    # left hip forward
POSE[5] = (0.4, 0.0, 0.0)       # right knee bent
POSE[16] = (0.0, 0.0, -0.9)     # left arm down from the rest
POSE[17] = (0.0, 0.0, 0.9)
GARMENT_PARTS = ("hips", "upperleg_l", "upperleg_r")


def published_scene(folder, smpl_file, *, name="img", label=LABELS["skirt"],
                    scale=(1.02, 0.98, 1.0), trans=(0.02, -0.05, 0.0)):
    """A processed folder as the published preparation writes it, of an SMPL body whose hips and
    thighs stand in for the garment."""
    from warpgarment.body.types import PART_NAMES, translated

    body = SMPLModel(smpl_file).body(pose=POSE.reshape(-1))
    body = translated(body, -body.joints[0])
    scale, trans = np.asarray(scale), np.asarray(trans)
    parts = np.isin(body.parts, [PART_NAMES.index(p) for p in GARMENT_PARTS])
    garment_faces = parts[body.faces].all(1)

    def garment_view(vertices, camera):
        r = render([(vertices, body.faces)], camera)
        face = r.face_id[0] if r.face_id.ndim == 3 else r.face_id
        m = r.mask(0) & garment_faces[np.maximum(face, 0)]
        return r.normals, m

    n, m = garment_view(body.vertices, aligned_camera())
    align = folder / "processed" / "align"
    seg = folder / "processed" / "segmentation"
    align.mkdir(parents=True)
    seg.mkdir(parents=True)
    rgb = np.clip(np.round((n + 1) / 2 * 255), 0, 255).astype(np.uint8)
    rgb[~m] = 0
    cv2.imwrite(str(align / f"{name}_normal_align.png"), rgb)  # (x, y, z) in OpenCV's order
    big = Camera(width=LABEL_SIZE, height=LABEL_SIZE, target=(0.0, 0.0, 0.0),
                 extent=LABEL_SIZE / LABEL_PX_PER_M)
    _, m512 = garment_view(body.vertices * scale + trans, big)
    lab = np.zeros((LABEL_SIZE, LABEL_SIZE, 3), np.uint8)
    lab[m512] = label
    cv2.imwrite(str(seg / f"{name}-sam-labeled.png"), lab)
    np.savez(align / f"{name}_bni_v2.npz", pose=POSE.reshape(1, 72), beta=np.zeros((1, 10)),
             trans=trans[None], scale=scale[None])
    return body, garment_view


@pytest.mark.slow
def test_register_anny_recovers_a_posed_anny_body():
    am = body_model("anny")
    pose = {"hip_l": (-0.4, 0.0, 0.0), "knee_l": (0.5, 0.0, 0.0), "shoulder_r": (0.0, 0.0, 0.4),
            "pelvis": (0.0, 0.4, 0.0)}
    target = am.body(shape={"weight": 0.75, "height": 0.35}, pose=pose)
    shift = np.array([0.1, 0.9, -0.05])
    joints = {n: target.joints[target.joint_names.index(b)] + shift for n, b in SEMANTIC_BONES.items()}
    reg = register_anny(target.vertices + shift, joints, joint_iterations=50,
                        surface_iterations=70)
    assert reg.joint_rms_m < 0.01
    assert reg.surface_mean_m < 0.006 and reg.surface_p95_m < 0.02
    assert np.allclose(reg.offset, shift, atol=0.03)
    with pytest.raises(ValueError, match="missing the limb joint"):
        register_anny(target.vertices, {"hip_l": joints["hip_l"]})


def test_published_alignment_is_the_similarity_between_the_frames():
    rng = np.random.default_rng(0)
    joints = rng.normal(size=(24, 3)) * 0.3
    warp = published_alignment(joints, np.full(3, 1.1), np.array([0.05, -0.1, 0.2]))
    # a uniform scale: exact, label pixel -> aligned pixel
    k = ALIGNED_PX_PER_M / (LABEL_PX_PER_M * 1.1)
    assert np.allclose(warp[0, 0], k) and np.allclose(warp[1, 1], k)
    assert np.allclose(warp[[0, 1], [1, 0]], 0.0)
    j = joints - joints[0]
    p = np.array([LABEL_SIZE / 2 + LABEL_PX_PER_M * (j[3, 0] * 1.1 + 0.05),
                  LABEL_SIZE / 2 - LABEL_PX_PER_M * (j[3, 1] * 1.1 - 0.1), 1.0])
    assert np.allclose(warp @ p, [128 + ALIGNED_PX_PER_M * j[3, 0],
                                  128 - ALIGNED_PX_PER_M * j[3, 1]])


@pytest.mark.slow
def test_convert_processed_gives_the_projects_inputs(tmp_path, smpl_file):
    from warpgarment.fit.observation import read_observation

    body, garment_view = published_scene(tmp_path / "photo", smpl_file)
    info = convert_processed(tmp_path / "photo", "skirt", smpl_file, tmp_path / "inputs",
                             registration={"joint_iterations": 50, "surface_iterations": 60})
    assert info["image"] == "img" and info["label_agreement_iou"] > 0.9
    assert info["anny_surface_mean_mm"] < 15 and info["anny_joint_rms_mm"] < 30
    obs = read_observation(*(tmp_path / "inputs" / f for f in
                             ("normal.png", "mask.png", "body.json")))
    # the re-framed images are what the registered body's own camera sees of the SMPL garment
    n, m = garment_view(body.vertices, obs.camera)
    iou = (m & obs.mask).sum() / (m | obs.mask).sum()
    assert iou > 0.9
    both = m & obs.mask
    cos = (n[both] * obs.normal_map[both]).sum(-1)
    assert np.degrees(np.arccos(np.clip(np.median(cos), -1, 1))) < 5.0
    # the body is Anny's, framed as synth frames bodies
    assert obs.body.backend == "anny"
    assert decode_normals(cv2.cvtColor(cv2.imread(str(tmp_path / "inputs" / "normal.png")),
                                       cv2.COLOR_BGR2RGB))[1].sum() == obs.mask.sum()


def test_convert_processed_refuses_bad_folders(tmp_path, smpl_file):
    with pytest.raises(ValueError, match="needs --smpl-model"):
        convert_processed(tmp_path, "skirt", None, tmp_path / "o")
    with pytest.raises(ValueError, match="no align/ folder"):
        convert_processed(tmp_path, "skirt", smpl_file, tmp_path / "o")
    published_scene(tmp_path / "a", smpl_file, label=LABELS["trousers"])
    with pytest.raises(ValueError, match="no pixel labelled 240"):
        convert_processed(tmp_path / "a", "skirt", smpl_file, tmp_path / "o")
    # parameters that do not belong to the images: the aligned label misses the normals
    published_scene(tmp_path / "b", smpl_file, trans=(0.3, 0.2, 0.0))
    np.savez(tmp_path / "b" / "processed" / "align" / "img_bni_v2.npz",
             pose=POSE.reshape(1, 72), beta=np.zeros((1, 10)), trans=np.zeros((1, 3)),
             scale=np.ones((1, 3)))
    with pytest.raises(ValueError, match="do not belong together"):
        convert_processed(tmp_path / "b", "skirt", smpl_file, tmp_path / "o")
    np.savez(tmp_path / "b" / "processed" / "align" / "img_bni_v2.npz",
             pose=POSE.reshape(1, 72), beta=np.zeros((1, 16)), trans=np.zeros((1, 3)),
             scale=np.ones((1, 3)))
    with pytest.raises(ValueError, match="img_bni_v2.npz with model .*at most 10 finite betas"):
        convert_processed(tmp_path / "b", "skirt", smpl_file, tmp_path / "o")
    (tmp_path / "b" / "processed" / "align" / "img_bni_v2.npz").unlink()
    with pytest.raises(ValueError, match="img_bni_v2.npz: no such file"):
        convert_processed(tmp_path / "b", "skirt", smpl_file, tmp_path / "o")
    with pytest.raises(ValueError, match="--image 'other'"):
        convert_processed(tmp_path / "a", "skirt", smpl_file, tmp_path / "o", name="other")
