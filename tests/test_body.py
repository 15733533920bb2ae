"""Body models: SMPL on a synthetic model file, Anny, motions."""

import pickle
import sys
import types

import numpy as np
import pytest
import trimesh

from warpgarment.body import (JOINT_NAMES, MOTIONS, PART_NAMES, body_model, builtin_motion,
                              load_amass, rotvec_to_matrix)
from warpgarment.body.smpl_model import SMPL_JOINTS, SMPLModel


def synthetic_smpl(rng):
    """A tiny model in SMPL's format: 42 vertices, SMPL's 24-joint tree."""
    s = trimesh.creation.icosphere(1, radius=0.3)
    v = np.asarray(s.vertices) * [1.0, 2.0, 0.6]
    parents = np.array([-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
                        20, 21])
    weights = rng.random((len(v), 24)) ** 4
    weights /= weights.sum(1, keepdims=True)
    reg = rng.random((24, len(v)))
    reg /= reg.sum(1, keepdims=True)
    kintree = np.stack([np.where(parents < 0, 4294967295, parents), np.arange(24)])
    return {"v_template": v, "shapedirs": rng.normal(scale=0.01, size=(len(v), 3, 10)),
            "posedirs": rng.normal(scale=0.001, size=(len(v), 3, 207)), "J_regressor": reg,
            "weights": weights, "kintree_table": kintree.astype(np.int64),
            "f": np.asarray(s.faces, dtype=np.int64)}


def naive_smpl(d, betas, pose):
    """SMPL written out joint by joint and vertex by vertex."""
    v = d["v_template"] + np.einsum("vck,k->vc", d["shapedirs"], betas)
    j = d["J_regressor"] @ v
    rots = [rotvec_to_matrix(p) for p in pose.reshape(24, 3)]
    feat = np.concatenate([(r - np.eye(3)).ravel() for r in rots[1:]])
    v = v + np.einsum("vcp,p->vc", d["posedirs"], feat)
    parents = d["kintree_table"][0].astype(np.int64)
    g = [None] * 24
    for k in range(24):
        m = np.eye(4)
        m[:3, :3] = rots[k]
        m[:3, 3] = j[k] - (j[parents[k]] if k else 0)
        g[k] = m if k == 0 else g[parents[k]] @ m
    out = np.zeros_like(v)
    for i in range(len(v)):
        t = sum(d["weights"][i, k] * (g[k] @ np.block([[np.eye(3), -j[k][:, None]],
                                                       [np.zeros((1, 3)), np.ones((1, 1))]]))
                for k in range(24))
        out[i] = (t @ np.append(v[i], 1.0))[:3]
    return out


@pytest.fixture
def smpl_files(tmp_path, rng):
    d = synthetic_smpl(rng)
    npz = tmp_path / "SMPL_NEUTRAL.npz"
    np.savez(npz, **d)
    # the official .pkl: chumpy arrays and a scipy sparse regressor
    import scipy.sparse

    chumpy = types.ModuleType("chumpy")
    ch = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x):
            self.x = x

        def __reduce__(self):
            return (Ch, (), {"x": self.x})

        def __setstate__(self, state):
            self.__dict__.update(state)

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    ch.Ch = Ch
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = chumpy, ch
    try:
        raw = dict(d, shapedirs=Ch(d["shapedirs"]),
                   J_regressor=scipy.sparse.csc_matrix(d["J_regressor"]))
        pkl = tmp_path / "SMPL_NEUTRAL.pkl"
        pkl.write_bytes(pickle.dumps(raw, protocol=2))
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]
    return d, npz, pkl


def test_smpl_matches_a_naive_implementation(smpl_files, rng):
    d, npz, pkl = smpl_files
    betas = rng.normal(size=10)
    pose = rng.normal(scale=0.3, size=72)
    expected = naive_smpl(d, betas, pose)
    for path in (npz, pkl):
        body = SMPLModel(path).body(shape=betas, pose=pose)
        np.testing.assert_allclose(body.vertices, expected, atol=1e-10)
        # the blended transforms reproduce the vertices from the pose-corrected rest shape
        assert body.vertex_transforms.shape == (42, 4, 4)


def test_smpl_rest_and_rigid_root(smpl_files):
    d, npz, _ = smpl_files
    model = SMPLModel(npz)
    rest = model.body()
    np.testing.assert_allclose(rest.vertices, d["v_template"], atol=1e-12)
    turn = np.zeros(72)
    turn[:3] = [0.0, 0.7, 0.0]
    turned = model.body(pose=turn)
    root = rest.joints[0]
    expected = (d["v_template"] - root) @ rotvec_to_matrix(np.array([0, 0.7, 0])).T + root
    np.testing.assert_allclose(turned.vertices, expected, atol=1e-12)
    semantic = model.body(pose={"pelvis": [0.0, 0.7, 0.0]})
    np.testing.assert_allclose(semantic.vertices, turned.vertices, atol=1e-12)
    assert set(np.unique(rest.parts)) <= set(range(len(PART_NAMES)))


def test_smpl_bad_files(tmp_path, smpl_files):
    d, _, _ = smpl_files
    with pytest.raises(FileNotFoundError, match="no such SMPL model file"):
        SMPLModel(tmp_path / "missing.pkl")
    broken = tmp_path / "broken.npz"
    np.savez(broken, **{k: v for k, v in d.items() if k != "weights"})
    with pytest.raises(ValueError, match=r"missing SMPL entries \['weights'\]"):
        SMPLModel(broken)
    bad = tmp_path / "bad.npz"
    np.savez(bad, **dict(d, posedirs=d["posedirs"][:, :, :10]))
    with pytest.raises(ValueError, match="posedirs"):
        SMPLModel(bad)
    junk = tmp_path / "junk.pkl"
    junk.write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match="not a readable SMPL model file"):
        SMPLModel(junk)
    with pytest.raises(ValueError, match="give model_path"):
        body_model("smpl")


class _Shell:
    """Reduces, when unpickled, to a shell command (a crafted model file's payload)."""

    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        import os

        return (os.system, (self.command,))


def test_smpl_pickle_runs_no_code(tmp_path, smpl_files):
    d, _, pkl = smpl_files
    marker = tmp_path / "ran"
    crafted = tmp_path / "crafted.pkl"
    crafted.write_bytes(pickle.dumps(dict(d, weights=_Shell(f"touch {marker}")), protocol=2))
    with pytest.raises(ValueError, match=r"crafted.pkl: not a readable SMPL model file .*"
                       r"(posix|os)\.system.*refused"):
        SMPLModel(crafted)
    assert not marker.exists()
    # a global outside the allowlist is refused even when it is harmless
    import collections

    odd = tmp_path / "odd.pkl"
    odd.write_bytes(pickle.dumps(dict(d, extra=collections.OrderedDict()), protocol=2))
    with pytest.raises(ValueError, match="collections.OrderedDict"):
        SMPLModel(odd)
    # the official layout (chumpy arrays, a scipy sparse regressor) still reads
    assert SMPLModel(pkl).data["J_regressor"].shape == (24, len(d["v_template"]))


@pytest.fixture(scope="module")
def anny():
    return body_model("anny")


def test_anny_rest_body_in_project_frame(anny):
    body = anny.body()
    v = body.vertices
    height = v[:, 1].max() - v[:, 1].min()
    assert 1.4 < height < 2.0
    head = body.parts == PART_NAMES.index("head")
    feet = np.isin(body.parts, [PART_NAMES.index("foot_l"), PART_NAMES.index("foot_r")])
    assert v[head, 1].mean() > v[feet, 1].mean() + 1.2
    # facing +Z: the toes are in front of the heels
    assert np.percentile(v[feet, 2], 95) > body.joints[body.joint_names.index("foot.L"), 2] + 0.08
    # the left hand is towards +X
    assert v[body.parts == PART_NAMES.index("hand_l"), 0].mean() > 0.3
    assert set(np.unique(body.parts)) == set(range(len(PART_NAMES)))
    np.testing.assert_allclose(body.skin_weights.sum(1), 1.0, atol=1e-9)
    # outward faces: a point in the torso is inside
    col = body.collider()
    torso = v[np.isin(body.parts, [PART_NAMES.index("torso_front"),
                                   PART_NAMES.index("torso_back")])].mean(0)
    assert float(col.signed_distance(torso[None], radius=0.3)[0]) < -0.05


def test_anny_shape_and_pose(anny):
    rest = anny.body()
    tall = anny.body(shape={"height": 1.0})
    assert np.ptp(tall.vertices[:, 1]) > np.ptp(rest.vertices[:, 1]) + 0.05
    wrist = rest.joint_names.index("wrist.L")
    raised = anny.body(pose={"shoulder_l": [0.0, 0.0, 1.0]})
    assert raised.joints[wrist, 1] > rest.joints[wrist, 1] + 0.2
    # our skinning and frame change agree with Anny's own forward pass (its Warp LBS)
    import torch

    from warpgarment.body.anny_model import Z_UP_TO_Y_UP, _load

    m = _load()
    delta = torch.eye(4, dtype=m.dtype)[None, None].repeat(1, m.bone_count, 1, 1)
    delta[0, m.bone_labels.index("upperarm01.L"), :3, :3] = torch.from_numpy(
        rotvec_to_matrix(Z_UP_TO_Y_UP.T @ np.array([0.0, 0.0, 1.0])))
    theirs = m(pose_parameters=delta, phenotype_kwargs={k: 0.5 for k in m.phenotype_labels})
    np.testing.assert_allclose(raised.vertices, theirs["vertices"][0].numpy() @ Z_UP_TO_Y_UP.T,
                               atol=1e-9)
    rest_h = np.c_[raised.rest_vertices, np.ones(raised.vertex_count)]
    np.testing.assert_allclose(np.einsum("nij,nj->ni", raised.vertex_transforms, rest_h)[:, :3],
                               raised.vertices, atol=1e-9)
    with pytest.raises(ValueError, match="unknown Anny phenotype"):
        anny.body(shape={"size": 0.5})
    with pytest.raises(ValueError, match="must be in"):
        anny.body(shape={"height": 2.0})
    with pytest.raises(ValueError, match="unknown joint"):
        anny.body(pose={"tail": [0, 0, 1]})


@pytest.mark.parametrize("name", MOTIONS)
def test_builtin_motions_resample(name):
    m = builtin_motion(name)
    assert set(m.joints) <= set(JOINT_NAMES)
    rot30, off30 = m.sample(30)
    rot60, _ = m.sample(60)
    assert len(rot30) == int(round(m.duration * 30)) + 1
    np.testing.assert_allclose(rot60[::2][: len(rot30)], rot30, atol=1e-9)  # same instants agree
    if name == "still":
        assert np.abs(rot30).max() == 0.0  # the rest pose, held
    else:
        assert np.abs(rot30).max() > 0.03  # it moves
    # smooth at 60 fps: the angle between consecutive frames' rotations (a turning body's
    # rotation vector wraps at pi)
    from scipy.spatial.transform import Rotation

    r = rot60.reshape(-1, 3)
    turn = Rotation.from_rotvec(r[len(m.joints):]) * Rotation.from_rotvec(r[:-len(m.joints)]).inv()
    assert turn.magnitude().max() < 0.2
    if m.loop:
        long, _ = m.sample(30, frames=3 * len(rot30))
        np.testing.assert_allclose(long[len(rot30) - 1], long[2 * len(rot30) - 2], atol=1e-9)


def test_motion_errors_and_amass(tmp_path):
    with pytest.raises(ValueError, match="motion 'dance'"):
        builtin_motion("dance")
    poses = np.zeros((10, 156))
    poses[:, 3 * 16 + 2] = np.linspace(0, 1, 10)  # left shoulder about Z
    path = tmp_path / "seq.npz"
    np.savez(path, poses=poses, trans=np.zeros((10, 3)), mocap_framerate=120.0)
    m = load_amass(path)
    assert m.joints == SMPL_JOINTS and m.duration == pytest.approx(9 / 120)
    rot, _ = m.sample(240)
    assert rot.shape == (19, 24, 3)
    np.testing.assert_allclose(rot[:, 16, 2], np.linspace(0, 1, 19), atol=1e-9)
    np.savez(tmp_path / "bad.npz", poses=np.zeros((3, 10)))
    with pytest.raises(ValueError, match="not an AMASS pose sequence"):
        load_amass(tmp_path / "bad.npz")


def test_anny_builds_its_data_on_one_thread_under_a_file_lock(monkeypatch, tmp_path):
    # the built data's last bits follow torch's thread count; processes started together
    # must not read each other's half-written cache
    import fcntl

    import anny
    import torch

    from warpgarment.body import anny_model

    seen = {}

    def build():
        seen["threads"] = torch.get_num_threads()
        with open(anny_model.anny_cache_dir() / ".build.lock") as other:
            try:
                fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
                seen["locked"] = False
            except BlockingIOError:
                seen["locked"] = True
        return "model"

    monkeypatch.setattr(anny, "Anny", build)
    monkeypatch.setattr(anny_model, "_models", {})
    monkeypatch.setenv("WARPGARMENT_ANNY_CACHE", str(tmp_path))
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert anny_model._load() == "model"
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    assert seen == {"threads": anny_model.BUILD_THREADS, "locked": True}
    assert anny_model.anny_cache_dir().parent == tmp_path
