"""The deformation model D: shapes and dtypes of every stage, pixel-aligned sampling against a
direct bilinear lookup, a tiny model overfitting two samples, weights round trip, deterministic
inference through the whole chain (lattice -> latent -> mesh -> deformed garment), the
commands."""

import json

import numpy as np
import pytest
import torch
from conftest import TINY_GRID as GRID
from conftest import _tiny_config

from warpgarment.deform import DeformationModel, DeformNet
from warpgarment.deform.data import CHANNELS, bilinear_map, sample_body
from warpgarment.deform.model import sample_features
from warpgarment.deform.predict import save_weights

TINY = _tiny_config()


def test_table_shapes_and_truth(tiny_table, shirts):
    table = tiny_table
    from warpgarment.synth.sample import read_sample

    n, q = 4, GRID * GRID
    assert len(table) == n and table.images.shape == (n, CHANNELS, 64, 64)
    assert table.images.dtype == np.float16 and table.estimated.shape == (n, 4, 64, 64)
    assert table.skin.shape == (n, 2, q, 3) and table.positions.shape == (n, 2, q, 3)
    assert table.pix_front.shape == table.pix_back.shape == (n, 2, q, 2)
    assert table.occupied.dtype == np.bool_ and table.uv.shape == (2, q, 2)
    # both sides of every sample are covered somewhere, not everywhere
    cover = table.occupied.mean(-1)
    assert (cover > 0.05).all() and (cover < 0.9).all()
    # the true positions lie on the deformed garment (within a lattice cell of a vertex)
    s = read_sample(shirts / table.ids[0])
    from warpgarment.render import Camera

    cam = Camera.from_dict(s["camera"])
    x = cam.to_camera(s["positions"].astype(np.float64))
    pos = table.positions[0][table.occupied[0]]
    d = np.linalg.norm(pos[:, None] - x[None], axis=-1).min(1)
    assert d.max() < 0.08
    # the skinned prototype projects inside the image near the garment's mask
    pix = table.pix_front[0][table.occupied[0]]
    assert (np.abs(pix) < 1).mean() > 0.95


def test_a_grown_dataset_reuses_the_rows_of_an_earlier_table(tiny_table, shirts, shirt_prior,
                                                             tmp_path, monkeypatch):
    """A table over more samples copies the rows an earlier table of the same workdir (or of
    one beside it) holds, found by its rows.json, or, for a table written before it had one, as
    a table of the first N samples, and builds only the new ones; the result equals a fresh
    build."""
    import warpgarment.deform.data as data

    built = []
    real = data.sample_targets
    monkeypatch.setattr(data, "sample_targets", lambda s, *a, **k: built.append(1) or
                        real(s, *a, **k))
    for legacy in (False, True):
        work = tmp_path / f"case{int(legacy)}" / "work"
        data.build_table(shirts, "shirt", shirt_prior, work, grid=GRID, image_size=64,
                         limit=3, progress=False)
        (first,) = work.glob("table-*")
        if legacy:
            (first / "rows.json").unlink()
        built.clear()
        grown = data.build_table(shirts, "shirt", shirt_prior, work, grid=GRID, image_size=64,
                                 progress=False)
        assert len(built) == 1 and len(list(work.glob("table-*"))) == 2
        for name in ("images", "estimated", "skin", "pix_front", "pix_back", "occupied",
                     "positions"):
            np.testing.assert_array_equal(getattr(grown, name), getattr(tiny_table, name))
    # a workdir beside it (another DATA/deform_* folder) finds them too
    built.clear()
    data.build_table(shirts, "shirt", shirt_prior, work.parent / "beside", grid=GRID,
                     image_size=64, progress=False)
    assert len(built) == 0
    # another lattice shares no rows
    built.clear()
    data.build_table(shirts, "shirt", shirt_prior, work, grid=GRID + 2, image_size=64,
                     limit=2, progress=False)
    assert len(built) == 2
    # another family of estimated-normal errors shares no rows, and only its estimated images
    # differ
    built.clear()
    wide = data.build_table(shirts, "shirt", shirt_prior, work, grid=GRID, image_size=64,
                            limit=2, errors="wide", progress=False)
    assert len(built) == 2
    np.testing.assert_array_equal(wide.images, tiny_table.images[:2])
    assert not np.array_equal(wide.estimated, tiny_table.estimated[:2])
    with pytest.raises(ValueError, match="errors 'none'"):
        data.build_table(shirts, "shirt", shirt_prior, work, errors="none", progress=False)


def test_a_table_made_by_worker_processes_equals_one_made_here(tiny_table, shirts,
                                                                shirt_prior, tmp_path,
                                                                monkeypatch):
    import warpgarment.deform.data as data

    monkeypatch.setattr(data, "TABLE_CHUNK", 1)  # a task a sample: both workers get some
    table = data.build_table(shirts, "shirt", shirt_prior, tmp_path / "work", grid=GRID,
                             image_size=64, progress=False, workers=2)
    for name in ("images", "estimated", "skin", "pix_front", "pix_back", "occupied",
                 "positions"):
        np.testing.assert_allclose(getattr(table, name), getattr(tiny_table, name), atol=1e-6)


def test_body_of_a_sample_is_its_body(shirts):
    from warpgarment.synth.sample import read_sample

    s = read_sample(shirts / min(p.name for p in shirts.iterdir() if p.is_dir()))
    body = sample_body(s)
    assert np.abs(body.vertices - s["body_vertices"]).max() < 1e-5


def test_bilinear_map_is_exact_on_linear_fields():
    from warpgarment.isp.data import lattice

    domain = np.array([[-0.5, 0.2], [0.7, 1.4]])
    grid = lattice(domain, 12)
    values = np.stack([grid[..., 0] * 2 + grid[..., 1], 3 - grid[..., 1]], -1)
    uv = np.random.default_rng(0).uniform([-0.4, 0.3], [0.6, 1.3], (50, 2))
    got = bilinear_map(values, domain, uv)
    np.testing.assert_allclose(got, np.stack([uv[:, 0] * 2 + uv[:, 1], 3 - uv[:, 1]], -1),
                               atol=1e-12)


def test_sampled_features_equal_a_direct_bilinear_lookup():
    rng = np.random.default_rng(1)
    levels = [torch.from_numpy(rng.normal(size=(2, c, h, h))).float()
              for c, h in ((3, 16), (5, 8))]
    pix = torch.from_numpy(rng.uniform(-0.9, 0.9, (2, 7, 2))).float()
    got = sample_features(levels, pix).numpy()
    assert got.shape == (2, 7, 8)
    for b in range(2):
        for q in range(7):
            want = []
            for f in levels:
                f = f[b].numpy()
                h, w = f.shape[1:]
                x = (pix[b, q, 0].item() + 1) / 2 * w - 0.5   # pixel centres at half-integers
                y = (pix[b, q, 1].item() + 1) / 2 * h - 0.5
                x0, y0 = int(np.floor(x)), int(np.floor(y))
                fx, fy = x - x0, y - y0
                want.append((1 - fy) * ((1 - fx) * f[:, y0, x0] + fx * f[:, y0, x0 + 1]) +
                            fy * ((1 - fx) * f[:, y0 + 1, x0] + fx * f[:, y0 + 1, x0 + 1]))
            np.testing.assert_allclose(got[b, q], np.concatenate(want), atol=1e-5)


def test_network_shapes_and_dtypes():
    torch.manual_seed(0)
    net = DeformNet(TINY)
    images = torch.randn(2, CHANNELS, 64, 64)
    normal, front, back = net.encode(images)
    assert len(normal) == len(front) == len(back) == 4
    assert [f.shape[-1] for f in normal] == [16, 8, 4, 2]
    pf, pb = torch.rand(2, 10, 2) * 2 - 1, torch.rand(2, 10, 2) * 2 - 1
    feats = net.point_features((normal, front, back), pf, pb)
    assert feats.shape == (2, 10, 3 * TINY.feature) and feats.dtype == torch.float32
    uvs = torch.cat([torch.rand(2, 10, 2), torch.ones(2, 10, 1)], -1)
    skin = torch.randn(2, 10, 3) * 0.3
    logit, pos = net(images, uvs, skin, pf, pb)
    assert logit.shape == (2, 10) and pos.shape == (2, 10, 3)
    # the head starts near the prototype
    assert float((pos - skin).abs().max()) < 0.2
    with pytest.raises(ValueError, match="images"):
        net.encode(torch.randn(1, 3, 64, 64))


def test_tiny_model_overfits_two_samples(tiny_deform):
    _, history = tiny_deform
    # each step draws 128 random points per sample: judge the last 20 steps, not one draw
    first = history[0]
    last = {k: float(np.mean([h[k] for h in history[-20:]])) for k in first}
    assert last["error_mm"] < 0.25 * first["error_mm"] and last["error_mm"] < 8.0
    assert last["occupancy_acc"] > 0.9 and last["bce"] < 0.3


def test_weights_round_trip_and_deterministic_prediction(tiny_deform, shirt_prior, shirts,
                                                         tiny_table, tmp_path):
    from warpgarment.render import Camera
    from warpgarment.synth.sample import read_sample

    net, _ = tiny_deform
    path = tmp_path / "shirt.safetensors"
    save_weights(net, "shirt", path)
    model = DeformationModel.load("shirt", path, prior=shirt_prior)
    for (k, a), b in zip(net.state_dict().items(), model.net.state_dict().values()):
        assert torch.equal(a.half().float(), b), k
    with pytest.raises(ValueError, match="holds the 'shirt'"):
        DeformationModel.load("skirt", path, prior=shirt_prior)
    with pytest.raises(FileNotFoundError, match="train-deform"):
        DeformationModel.load("shirt", tmp_path / "nope.safetensors", prior=shirt_prior)

    s = read_sample(shirts / tiny_table.ids[0])
    body, cam = sample_body(s), Camera.from_dict(s["camera"])
    a = model.predict(s["normals"], s["mask"], body, cam, resolution=GRID * 2)
    b = model.predict(s["normals"], s["mask"], body, cam, resolution=GRID * 2)
    assert a.occupancy.shape == (2, 2 * GRID, 2 * GRID) and a.positions.shape[-1] == 3
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    np.testing.assert_array_equal(a.garment.positions, b.garment.positions)
    g = a.garment
    assert g.positions.shape == g.rest_positions.shape and np.isfinite(g.positions).all()
    g.cloth()  # a sewn, manifold mesh
    # the deformed garment is where the sample's garment is (a training sample)
    from warpgarment.isp.train import chamfer_x1e3

    cd = chamfer_x1e3(g.positions, g.faces, s["positions"].astype(np.float64), s["faces"])
    assert cd < 5.0
    # the prediction is clear of the body; without the clearance, as D puts it
    from warpgarment.deform.predict import CLEARANCE

    d = np.asarray(body.collider(query_radius=0.1).signed_distance(g.positions))
    assert d.min() > CLEARANCE - 1e-4
    as_d = model.predict(s["normals"], s["mask"], body, cam, resolution=GRID * 2,
                         clearance=None)
    moved = np.linalg.norm(as_d.garment.positions - g.positions, axis=1) > 1e-9
    assert as_d.cleared == 0 and a.cleared == moved.sum()
    np.testing.assert_array_equal(as_d.garment.faces, g.faces)
    far = model.predict(s["normals"], s["mask"], body, cam, resolution=GRID * 2,
                        clearance=0.02)  # most of a shirt is nearer the body than 2 cm
    assert far.cleared > max(a.cleared, len(g.positions) // 4)
    d = np.asarray(body.collider(query_radius=0.1).signed_distance(far.garment.positions))
    assert d.min() > 0.02 - 1e-3
    with pytest.raises(ValueError, match="mask"):
        model.predict(s["normals"], s["mask"][:10], body, cam)


def test_weights_carry_the_prototype_d_was_trained_with(tiny_deform, shirt_prior, shirts,
                                                        tiny_table, tmp_path):
    """A D saved with a prototype keeps predicting from it when loaded with a prior whose
    prototype differs (a prior trained again); one saved without takes the prior's."""
    from warpgarment.deform import Prototype
    from warpgarment.render import Camera
    from warpgarment.synth.sample import read_sample

    net, _ = tiny_deform
    own = Prototype.of(shirt_prior)
    shifted = Prototype(own.maps + np.array([0.0, 0.05, 0.0]), own.domain)
    with_proto, without = tmp_path / "a.safetensors", tmp_path / "b.safetensors"
    save_weights(net, "shirt", with_proto, shifted)
    save_weights(net, "shirt", without)
    a = DeformationModel.load("shirt", with_proto, prior=shirt_prior)
    b = DeformationModel.load("shirt", without, prior=shirt_prior)
    np.testing.assert_allclose(a.prototype.maps, shifted.maps, atol=1e-6)
    np.testing.assert_array_equal(b.prototype.maps, own.maps)
    for (k, x), y in zip(a.net.state_dict().items(), b.net.state_dict().values()):
        assert torch.equal(x, y), k
    s = read_sample(shirts / tiny_table.ids[0])
    body, cam = sample_body(s), Camera.from_dict(s["camera"])
    from warpgarment.deform.data import prototype_binding

    skin_a = a.lattice_points(body, cam, GRID).skin[0].numpy()
    expected = cam.to_camera(prototype_binding(shirt_prior, GRID, shifted).pose(body))
    np.testing.assert_allclose(skin_a, expected, atol=1e-5)
    step = np.linalg.norm(skin_a - b.lattice_points(body, cam, GRID).skin[0].numpy(), axis=1)
    # the 5 cm shift, posed by the skinning field (whose weights change along the shift)
    assert 0.03 < step.mean() < 0.07 and step.min() > 0.01
    a.save(tmp_path / "c.safetensors")  # and saving keeps it
    c = DeformationModel.load("shirt", tmp_path / "c.safetensors", prior=shirt_prior)
    np.testing.assert_array_equal(c.prototype.maps, a.prototype.maps)

    # an older file given the prototype of the prior it was trained with, network untouched
    from warpgarment.deform.train import embed_prototype
    from warpgarment.isp.prior import WEIGHTS_DIR as ISP_WEIGHTS

    (tmp_path / "a.json").write_text('{"category": "shirt"}')
    embed_prototype("shirt", ISP_WEIGHTS / "shirt.safetensors", weights=with_proto,
                    command="test")
    d = DeformationModel.load("shirt", with_proto, prior=shirt_prior)
    np.testing.assert_allclose(d.prototype.maps, own.maps, atol=1e-6)
    for (k, x), y in zip(d.net.state_dict().items(), b.net.state_dict().values()):
        assert torch.equal(x, y), k
    card = json.loads((tmp_path / "a.json").read_text())
    assert len(card["prototype"]["isp_weights_sha256"]) == 64
    assert card["prototype"]["command"] == "test"


def test_train_and_eval_commands(shirts, tmp_path, capsys):
    from warpgarment.cli import main

    out = tmp_path / "w" / "shirt.safetensors"
    args = ["train-deform", "--category", "shirt", "--data", str(shirts), "--epochs", "2",
            "--batch", "2", "--encoder", "convnext_zepto_rms", "--width", "32",
            "--workdir", str(tmp_path / "work"), "--out", str(out), "--quiet"]
    assert main(args) == 0
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["training_command"].startswith("warpgarment train-deform")
    assert len(card["history"]) == 2 and (tmp_path / "w" / "shirt_training.png").is_file()
    # resuming a finished run trains no further
    assert main(args + ["--resume", "--epochs", "2"]) == 0
    assert len(json.loads(out.with_suffix(".json").read_text())["history"]) == 2
    capsys.readouterr()
    # its checkpoint is not resumed on other samples (a grown or cut dataset)
    assert main(args + ["--resume", "--limit", "3"]) == 2
    assert "another --workdir" in capsys.readouterr().err
    assert main(["eval-deform", "--category", "shirt", "--data", str(shirts), "--weights",
                 str(out), "--split", "all", "--limit", "1", "--quiet", "--card"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(line) >= {"category", "count", "gt", "estimated", "seconds_per_image"}
    assert set(line["gt"]) == {"iou", "cd_x1e3"} and line["count"] == 1
    assert json.loads(out.with_suffix(".json").read_text())["eval"][-1]["count"] == 1
    assert line["clearance"] == 0.002
    assert main(["eval-deform", "--category", "shirt", "--data", str(shirts), "--weights",
                 str(out), "--split", "all", "--limit", "1", "--quiet", "--clearance", "-1"]) == 2
    assert "--clearance -1" in capsys.readouterr().err
    assert main(["train-deform", "--category", "shirt", "--data", str(tmp_path / "nope")]) == 2
    assert main(args[:-3] + ["--epochs", "0", "--out", str(out)]) == 2
    assert "--epochs 0" in capsys.readouterr().err
    assert main(args + ["--lr", "0"]) == 2 and "--lr 0" in capsys.readouterr().err
    # a warm restart starts from the weights it is given (at a vanishing rate it ends there) and
    # its card records them; it keeps their configuration
    again = tmp_path / "w2" / "shirt.safetensors"
    base = args[:-3] + ["--epochs", "1", "--init", str(out), "--out", str(again), "--quiet"]
    assert main(base + ["--lr", "1e-12"]) == 0
    from safetensors.torch import load_file

    before, after = load_file(str(out)), load_file(str(again))
    assert before.keys() == after.keys()
    assert all(torch.equal(before[k], after[k]) for k in before)
    init = json.loads(again.with_suffix(".json").read_text())["init"]
    assert init["weights"] == str(out) and len(init["sha256"]) == 64 and init["epochs"] == 2
    wide = [a if a != "32" else "48" for a in base]
    assert main(wide) == 2 and "--init" in capsys.readouterr().err
    missing = tmp_path / "none.safetensors"
    assert main(args[:-3] + ["--init", str(missing), "--out", str(again), "--quiet"]) == 2
    assert f"--init {missing}" in capsys.readouterr().err



def test_init_record_of_a_copy_of_the_shipped_weights(tmp_path):
    """A warm restart from a copy of the shipped weights, without its card beside it, records
    the shipped card's commands; a changed copy records only its path and SHA-256."""
    import hashlib
    import shutil

    from warpgarment.deform.predict import WEIGHTS_DIR
    from warpgarment.deform.train import _init_card, _init_record

    shipped = WEIGHTS_DIR / "shirt.safetensors"
    card = json.loads(shipped.with_suffix(".json").read_text())
    copy = tmp_path / "copy.safetensors"
    shutil.copyfile(shipped, copy)
    model = DeformationModel.load("shirt", copy)
    assert model.card == {}
    rec = _init_record(copy, model)
    assert rec["weights"] == str(copy)
    assert rec["sha256"] == hashlib.sha256(shipped.read_bytes()).hexdigest()
    assert rec["training_command"] == card["training_command"] != ""
    assert rec["epochs"] == len(card["history"]) > 0
    # the training picture draws the shipped history before the restart's epochs
    assert _init_card(copy, model)["history"] == card["history"]
    data = bytearray(copy.read_bytes())
    data[-1] ^= 1  # the last byte of a weight: still loadable, no longer the shipped file
    copy.write_bytes(bytes(data))
    rec = _init_record(copy, model)
    assert rec["training_command"] == "" and rec["epochs"] == 0
    assert _init_card(copy, model) == {}


def test_shipped_shirt_model(shirts, tiny_table):
    from warpgarment.deform.predict import WEIGHTS_DIR
    from warpgarment.render import Camera
    from warpgarment.synth.sample import read_sample

    path = WEIGHTS_DIR / "shirt.safetensors"
    assert path.stat().st_size < 15e6
    model = DeformationModel.load("shirt")
    card = model.card
    assert card["training_command"].startswith("warpgarment train-deform")
    assert card["data_command"].startswith("warpgarment synth") and card["eval"]
    s = read_sample(shirts / tiny_table.ids[3])
    pred = model.predict(s["normals"], s["mask"], sample_body(s), Camera.from_dict(s["camera"]))
    g = pred.garment
    assert np.isfinite(g.positions).all() and g.positions.shape == g.rest_positions.shape
    # D moves the garment onto the sample's body: nearer the true garment than its rest state
    from warpgarment.isp.train import chamfer_x1e3

    true = (s["positions"].astype(np.float64), s["faces"])
    assert chamfer_x1e3(g.positions, g.faces, *true) < 0.5 * chamfer_x1e3(g.rest_positions,
                                                                          g.faces, *true)


@pytest.mark.parametrize("name, params", [("convnext_atto", 3374520),
                                          ("convnext_femto", 4832784),
                                          ("convnext_pico", 8532672),
                                          ("convnext_zepto_rms", 1898912)])
def test_convnext_encoders(name, params):
    """The encoders have timm's architectures: its parameter counts (4 input channels, measured
    with timm 1.0.31's features_only models, whose outputs matched these to 0.0 on shared
    weights) and four levels at strides 4 to 32."""
    from warpgarment.deform.convnext import ConvNeXtFeatures

    m = ConvNeXtFeatures(name, 4)
    assert sum(p.numel() for p in m.parameters()) == params
    out = m(torch.randn(1, 4, 64, 64))
    assert [o.shape[1] for o in out] == m.channels
    assert [o.shape[-1] for o in out] == [16, 8, 4, 2]
    assert next(k for k in m.state_dict()).startswith("stem_0")


@pytest.mark.parametrize("category, goal", [("skirt", 5.74), ("trousers", 0.56),
                                            ("dress", 5.74), ("jacket", 0.88)])
@pytest.mark.slow
def test_shipped_model_on_an_unseen_garment(tmp_path, category, goal):
    """The shipped skirt, trousers, dress and jacket models on three unseen garments (seeds
    training never used): together moved much nearer their truth than their rest states, each
    within the issue's goal (twice the paper's fitted CD: skirt 2.87, trousers 0.28; the paper
    has no dress or jacket, held to the skirt's and the shirt's, 0.44), skirts and trousers with
    the prior's stiff waistband.
    (One garment alone can hang almost at its rest state: seed 4's skirt is 0.76 from it, where
    the prediction is 0.77.)"""
    from warpgarment.deform.predict import WEIGHTS_DIR
    from warpgarment.isp.train import chamfer_x1e3
    from warpgarment.render import Camera
    from warpgarment.synth import SynthConfig, synthesize
    from warpgarment.synth.sample import read_sample

    assert (WEIGHTS_DIR / f"{category}.safetensors").stat().st_size < 15e6
    model = DeformationModel.load(category)
    card = model.card
    assert card["category"] == category and card["eval"]
    assert card["training_command"].startswith(f"warpgarment train-deform --category {category}")
    predicted, rest = [], []
    for seed in (4, 5, 6):
        out = tmp_path / str(seed)
        synthesize(SynthConfig(category=category, count=1, seed=seed, samples_per_garment=1,
                               size=128, spacing=0.05), out, quiet=True)
        (folder,) = [p for p in out.iterdir() if (p / "sample.npz").is_file()]
        s = read_sample(folder)
        g = model.predict(s["normals"], s["mask"], sample_body(s),
                          Camera.from_dict(s["camera"])).garment
        assert np.isfinite(g.positions).all()
        assert (g.face_stiffness is not None) == (category in ("skirt", "trousers"))  # waistband
        if category == "jacket":   # the open front: two halves
            assert g.panel_names == ("front_l", "front_r", "back")
        true = (s["positions"].astype(np.float64), s["faces"])
        predicted.append(chamfer_x1e3(g.positions, g.faces, *true))
        rest.append(chamfer_x1e3(g.rest_positions, g.faces, *true))
    assert sum(predicted) < 0.7 * sum(rest) and max(predicted) < goal
