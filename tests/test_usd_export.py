"""USD stages: round trips, validation, atomic writes, bad input."""

import os

import numpy as np
import pytest
import trimesh
from conftest import grid_mesh

import usd_export as ue


def garment_asset(frames=1, rng=None):
    rng = rng or np.random.default_rng(0)
    pos, faces = grid_mesh(5, 0.4)
    pos = pos.astype(np.float32)
    pts = pos if frames == 1 else np.stack([pos + [0, 0.01 * t, 0] for t in range(frames)])
    panel = (np.arange(len(faces)) >= len(faces) // 2).astype(np.int64)
    return ue.MeshAsset(
        name="shirt", points=pts.astype(np.float32), faces=faces, uv=pos[:, [0, 2]] / 0.4,
        rest_points=pos, pattern=pos[:, [0, 2]], panel_ids=panel, panel_names=("front", "back"),
        seams=np.array([[0, 20], [1, 21]]), display_color=(0.2, 0.4, 0.8),
        material={"density": 426.0, "thickness": 4.7e-4, "youngs_modulus": 7e4,
                  "poisson_ratio": 0.485, "bending_multiplier": 50.0},
        attributes={"category": "shirt", "seed": 3, "design": [0.5, 0.25]})


def body_asset(frames=1):
    s = trimesh.creation.icosphere(2, radius=0.15)
    v = np.asarray(s.vertices, dtype=np.float32)
    pts = v if frames == 1 else np.stack([v + [0.01 * t, 0, 0] for t in range(frames)])
    return ue.MeshAsset(name="body", points=pts.astype(np.float32), faces=np.asarray(s.faces),
                        attributes={"backend": "anny"})


@pytest.mark.parametrize("ext", [".usda", ".usd", ".usdc"])
def test_round_trip_is_exact(tmp_path, ext):
    g = garment_asset(frames=4)
    b = body_asset(frames=4)
    path = ue.write_stage(tmp_path / f"stage{ext}", [g], fps=24, start_frame=1, body=b)
    assert ue.validation_errors(path) == []
    back = ue.read_stage(path)
    assert [a.name for a in back] == ["shirt", "body"]
    rg, rb = back
    np.testing.assert_array_equal(rg.points, g.points)
    np.testing.assert_array_equal(rg.faces, g.faces)
    np.testing.assert_array_equal(rg.uv, g.uv)
    np.testing.assert_array_equal(rg.rest_points, g.rest_points)
    np.testing.assert_array_equal(rg.pattern, g.pattern)
    np.testing.assert_array_equal(rg.panel_ids, g.panel_ids)
    assert rg.panel_names == g.panel_names
    np.testing.assert_array_equal(rg.seams, g.seams)
    assert rg.material == pytest.approx(g.material)
    assert rg.attributes["category"] == "shirt" and rg.attributes["seed"] == 3
    np.testing.assert_allclose(rg.attributes["design"], [0.5, 0.25])
    assert rb.collider and not rg.collider
    np.testing.assert_array_equal(rb.points, b.points)
    assert rb.attributes["backend"] == "anny"


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_states_are_variants_a_dcc_switches(tmp_path, ext):
    from dataclasses import replace

    from pxr import Usd, UsdGeom

    g = garment_asset()
    settled = g.points + np.float32([0.0, -0.02, 0.0])
    g = replace(g, state="fitted", states={"settled": settled})
    path = ue.write_stage(tmp_path / f"stage{ext}", [g], body=body_asset())
    assert ue.validation_errors(path) == []
    back = ue.read_stage(path)[0]
    assert back.state == "fitted" and set(back.states) == {"settled"}
    np.testing.assert_array_equal(back.points, g.points)
    np.testing.assert_array_equal(back.states["settled"], settled)
    # the composed stage shows the selected variant; selecting the other shows its points
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/World/shirt")
    vset = prim.GetVariantSets().GetVariantSet("state")
    assert sorted(vset.GetVariantNames()) == ["fitted", "settled"]
    vset.SetVariantSelection("settled")
    np.testing.assert_array_equal(np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get()), settled)
    extent = np.asarray(UsdGeom.Mesh(prim).GetExtentAttr().Get())
    np.testing.assert_allclose(extent[0], settled.min(0))
    # states need a name, one set of points, and the mesh's vertex count
    for bad, match in ((replace(g, state=""), "selected state needs a name"),
                       (replace(g, states={"fitted": settled}), "state name 'fitted'"),
                       (replace(g, states={"settled": settled[:3]}), r"state 'settled' must be"),
                       (replace(garment_asset(frames=3), state="a", states={"b": settled}),
                        "not to time samples")):
        with pytest.raises(ValueError, match=match):
            ue.write_stage(tmp_path / "bad.usda", [bad])
    assert not (tmp_path / "bad.usda").exists()


def test_stage_metadata_and_first_frame_default(tmp_path):
    from pxr import Usd, UsdGeom, UsdPhysics

    g = garment_asset(frames=3)
    path = ue.write_stage(tmp_path / "anim.usda", [g], fps=30, start_frame=10, body=body_asset(3))
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (10, 12)
    assert stage.GetTimeCodesPerSecond() == 30
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/shirt"))
    default = np.asarray(mesh.GetPointsAttr().Get(Usd.TimeCode.Default()))
    np.testing.assert_array_equal(default, g.points[0])
    assert list(mesh.GetPointsAttr().GetTimeSamples()) == [10, 11, 12]
    assert mesh.GetPointsAttr().GetTimeSamples() == mesh.GetExtentAttr().GetTimeSamples()
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.GetInterpolation() == "faceVarying" and st.IsIndexed()
    body = stage.GetPrimAtPath("/World/body")
    assert body.HasAPI(UsdPhysics.CollisionAPI)
    subsets = UsdGeom.Subset.GetGeomSubsets(mesh, "face", "panel")
    assert sorted(s.GetPrim().GetName() for s in subsets) == ["back", "front"]


def test_malformed_assets_raise_before_writing(tmp_path):
    good = garment_asset()
    target = tmp_path / "x.usda"
    bad_faces = ue.MeshAsset(name="a", points=good.points, faces=good.faces + 100)
    with pytest.raises(ValueError, match="face index out of range"):
        ue.write_stage(target, [bad_faces])
    nan = good.points.copy()
    nan[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ue.write_stage(target, [ue.MeshAsset(name="a", points=nan, faces=good.faces)])
    with pytest.raises(ValueError, match="time-sample counts differ"):
        ue.write_stage(target, [garment_asset(frames=3)], body=body_asset(frames=4))
    with pytest.raises(ValueError, match="uv must have shape"):
        ue.write_stage(target, [ue.MeshAsset(name="a", points=good.points, faces=good.faces,
                                             uv=np.zeros((3, 2)))])
    with pytest.raises(ValueError, match="asset name"):
        ue.write_stage(target, [ue.MeshAsset(name="1 bad", points=good.points, faces=good.faces)])
    with pytest.raises(ValueError, match="expected a .usda"):
        ue.write_stage(tmp_path / "x.obj", [good])
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    target = ue.write_stage(tmp_path / "keep.usda", [garment_asset()])
    before = target.read_bytes()
    import usd_export.stage as stage_mod

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(stage_mod, "_write_mesh", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        ue.write_stage(target, [garment_asset()])
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["keep.usda"]


def test_read_missing_stage(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such stage"):
        ue.read_stage(tmp_path / "none.usda")


def test_skinned_mesh_round_trip_and_usdskel_skinning(tmp_path):
    from pxr import Gf, Usd, UsdSkel, Vt

    pos, faces = grid_mesh(5, 0.4)
    pos = pos.astype(np.float32)
    skeleton = ue.Skeleton(("root", "arm.L", "hand.L"), np.array([-1, 0, 1]),
                           np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.35, 0.0, 0.1]]))
    rng = np.random.default_rng(0)
    idx = np.stack([rng.permutation(3)[:2] for _ in range(len(pos))])
    w = rng.random((len(pos), 2))
    w /= w.sum(1, keepdims=True)
    asset = ue.MeshAsset(name="garment", points=pos, faces=faces, skeleton=skeleton,
                         joint_indices=idx, joint_weights=w.astype(np.float32))
    path = ue.write_stage(tmp_path / "skin.usda", [asset])
    assert ue.validation_errors(path) == []
    (back,) = ue.read_stage(path)
    np.testing.assert_array_equal(back.joint_indices, idx)
    np.testing.assert_allclose(back.joint_weights, w, rtol=1e-6)
    assert back.skeleton.joint_names == ("root", "arm_L", "hand_L")
    np.testing.assert_array_equal(back.skeleton.parents, [-1, 0, 1])
    # pose the skeleton (joint 1 turned about Z) and skin with OpenUSD: same as our own LBS
    stage = Usd.Stage.Open(str(path))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/garment_rig/skeleton"))
    bind = skel.GetBindTransformsAttr().Get()
    turn = Gf.Matrix4d(1.0).SetRotate(Gf.Rotation(Gf.Vec3d(0, 0, 1), 30.0))
    pivot = Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(0.2, 0.0, 0.0))
    posed = [bind[0], bind[1] * pivot.GetInverse() * turn * pivot,
             bind[2] * pivot.GetInverse() * turn * pivot]
    points = Vt.Vec3fArray.FromNumpy(pos.copy())
    assert UsdSkel.SkinPointsLBS(Gf.Matrix4d(1.0), Vt.Matrix4dArray(
        [b.GetInverse() * p for b, p in zip(bind, posed)]),
        Vt.IntArray.FromNumpy(idx.astype(np.int32).ravel()),
        Vt.FloatArray.FromNumpy(w.astype(np.float32).ravel()), 2, points)
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = (pos - [0.2, 0, 0]) @ rot.T + [0.2, 0, 0]
    expected = (w[:, :, None] * np.where((idx > 0)[:, :, None], moved[:, None], pos[:, None])).sum(1)
    np.testing.assert_allclose(np.asarray(points), expected, atol=1e-5)
