"""The ISP shape prior: shapes of every stage, a tiny model overfitting two garments, weights round
trip, fit_latent, meshing into a sewn garment that drapes and simulates, the commands."""

import json

import numpy as np
import pytest
import torch

from warpgarment.isp.data import (
    GarmentRecord,
    build_table,
    coverage_maps,
    labels_of,
    lattice,
    occupancy,
    side_panels,
    signed_distance,
)
from warpgarment.isp.model import ISPConfig, ISPNet
from warpgarment.isp.prior import BEST_CODE_RESOLUTION, PRIOR_CACHE_ENV, ShapePrior
from warpgarment.isp.train import TrainSettings, _step, chamfer_x1e3


def _record(body, seed, spacing=0.05):
    """A skirt's record with quick rest positions (sewn, placed, welded; not draped)."""
    from warpgarment.body.measure import measure
    from warpgarment.pattern import make_pattern
    from warpgarment.sewing import place, sew, weld

    pattern = make_pattern("skirt", measure(body), seed=seed)
    sewing = sew(pattern, spacing)
    pos, faces, face_uv, _, _ = weld(sewing, place(sewing, pattern, body))
    return GarmentRecord(f"skirt_{seed}", "train", pattern, pos, faces, face_uv,
                         sewing.panel_ids)


@pytest.fixture(scope="module")
def records(anny_rest_body):
    return [_record(anny_rest_body, 3), _record(anny_rest_body, 11)]


@pytest.fixture(scope="module")
def tiny_prior(records):
    """A small prior overfitted to two skirts (a few hundred steps)."""
    torch.manual_seed(0)
    labels = labels_of(records)
    table = build_table(records, labels, sdf_points=2048, atlas_points=1024)
    return _overfit("skirt", records, labels, table)


def _overfit(category: str, records, labels, table) -> ShapePrior:
    """A small ISP (latent 8, width 64) overfitted to two garments' table in 500 steps."""
    net = ISPNet(ISPConfig(latent=8, width=64, shared=2, sdf_layers=2, label_layers=1,
                           atlas_layers=4), len(labels))
    latents = torch.nn.Parameter(torch.randn(2, 8) * 0.01)
    opt = torch.optim.Adam([{"params": net.parameters(), "lr": 2e-3},
                            {"params": [latents], "lr": 2e-3}])
    t = {k: torch.from_numpy(np.asarray(getattr(table, k))) for k in
         ("sdf_uv", "sdf", "label", "atlas_uv", "atlas_xyz")}
    gen = torch.Generator().manual_seed(0)
    settings = TrainSettings(sdf_points=512, atlas_points=256)
    for it in range(500):
        if it == 350:
            for g in opt.param_groups:
                g["lr"] *= 0.3
        losses = _step(net, latents, t, torch.arange(2), settings, gen)
        opt.zero_grad()
        losses["total"].backward()
        opt.step()
    proto, count = coverage_maps(records, table.domain, 32)
    return ShapePrior(category, net, latents.detach(), labels, table.domain, proto, count)


def _iou(prior, z, record, res=128):
    grid = prior.lattice(res)
    truth = np.stack([occupancy(side_panels(record.pattern, s), grid) for s in (1, -1)])
    pred = prior.panels(z, res).occupancy
    return (pred & truth).sum() / (pred | truth).sum(), truth


def test_table_shapes_and_signs(records):
    labels = labels_of(records)
    assert labels == ("hem", "side_l", "side_r", "waist")
    t = build_table(records, labels, sdf_points=64, atlas_points=32)
    assert t.sdf_uv.shape == (2, 2, 64, 2) and t.sdf.shape == (2, 2, 64)
    assert t.label.shape == (2, 2, 64) and t.atlas_xyz.shape == (2, 2, 32, 3)
    # the signed distance is negative inside the panel, zero on its outline
    panel = side_panels(records[0].pattern, 1)
    centre = panel[0].outline.mean(0, keepdims=True)
    assert signed_distance(centre, panel)[0] < 0
    assert abs(signed_distance(panel[0].outline[:1], panel)[0]) < 1e-12
    grid = lattice(t.domain, 16)
    assert grid.shape == (16, 16, 2) and grid[0, 0, 1] > grid[-1, 0, 1]  # row 0 at the top


def test_tiny_model_overfits_two_garments(tiny_prior, records):
    for g, rec in enumerate(records):
        iou, _ = _iou(tiny_prior, tiny_prior.latents[g], rec)
        assert iou > 0.95, (g, iou)
    p = tiny_prior.panels(tiny_prior.latents[0], 64)
    assert p.sdf.shape == (2, 64, 64) and p.labels.shape == (2, 64, 64)
    proto, grid = tiny_prior.prototype()
    assert proto.shape == (2, 32, 32, 3) and grid.shape == (32, 32, 2)


def test_weights_round_trip(tiny_prior, tmp_path):
    path = tmp_path / "skirt.safetensors"
    tiny_prior.save(path)
    back = ShapePrior.load("skirt", path)
    z = tiny_prior.latents[1]
    assert np.array_equal(back.latents, tiny_prior.latents)
    assert np.allclose(back.panels(z, 32).sdf, tiny_prior.panels(z, 32).sdf)
    assert back.labels == tiny_prior.labels and np.allclose(back.domain, tiny_prior.domain)
    with pytest.raises(ValueError, match="holds the 'skirt' ISP prior"):
        ShapePrior.load("shirt", path)
    with pytest.raises(FileNotFoundError, match="train-isp"):
        ShapePrior.load("skirt", tmp_path / "missing.safetensors")


def test_training_codes_panels_are_kept_between_processes(tiny_prior, tmp_path, monkeypatch):
    """A prior's training-code panels (the latent fit's start) are written once into the cache
    folder under a hash of its weights and read back by the next process; a broken file is
    made again, and other weights get another file."""
    monkeypatch.setenv(PRIOR_CACHE_ENV, str(tmp_path / "cache"))
    tiny_prior.save(tmp_path / "skirt.safetensors")

    def fresh():
        return ShapePrior.load("skirt", tmp_path / "skirt.safetensors")

    made = fresh().training_occupancy()
    files = list((tmp_path / "cache").glob("skirt-codes-*.npy"))
    assert len(files) == 1 and made.shape == (2, 2, BEST_CODE_RESOLUTION ** 2)
    assert made.any() and not made.all()

    def refuse(*args, **kwargs):
        raise AssertionError("the panels were computed again")

    read = fresh()
    monkeypatch.setattr(read, "signed_distance", refuse)
    assert np.array_equal(read.training_occupancy(), made)
    files[0].write_bytes(b"not an array")
    assert np.array_equal(fresh().training_occupancy(), made)
    np.savez(files[0].with_suffix(".npz"), made)  # an archive where an array belongs
    files[0].with_suffix(".npz").replace(files[0])
    assert np.array_equal(fresh().training_occupancy(), made)
    assert np.load(files[0], allow_pickle=False).dtype == np.uint8  # made again
    other = fresh()
    other._latents = other._latents.flip(0)
    assert np.array_equal(other.training_occupancy(), made[::-1])
    assert len(list((tmp_path / "cache").glob("skirt-codes-*.npy"))) == 2


def test_fit_latent_recovers_a_training_garment(tiny_prior, records):
    _, truth = _iou(tiny_prior, tiny_prior.latents[1], records[1])
    z = tiny_prior.fit_latent(truth[0], truth[1], iterations=100)
    iou, _ = _iou(tiny_prior, z, records[1])
    assert iou > 0.95
    with pytest.raises(ValueError, match="occupancy"):
        tiny_prior.fit_latent(truth[0], truth[1][:10])
    # a given start: the library's own start gives the same code, another start another one
    own = tiny_prior.best_training_code(truth[0], truth[1])
    assert np.array_equal(tiny_prior.fit_latent(truth[0], truth[1], iterations=5),
                          tiny_prior.fit_latent(truth[0], truth[1], iterations=5, start=own))
    other = tiny_prior.latents[0] if not np.array_equal(own, tiny_prior.latents[0]) \
        else tiny_prior.latents[2]
    assert not np.allclose(tiny_prior.fit_latent(truth[0], truth[1], iterations=5, start=other),
                           tiny_prior.fit_latent(truth[0], truth[1], iterations=5))
    with pytest.raises(ValueError, match="latent code"):
        tiny_prior.fit_latent(truth[0], truth[1], start=np.zeros(3))


def test_meshed_prior_garment_is_sewn_and_simulates(tiny_prior, records, anny_rest_body):
    import sim
    from warpgarment.garment import drape
    from warpgarment.pattern import triangle_angles
    from warpgarment.sewing import MAX_ANGLE

    g = tiny_prior.mesh(tiny_prior.latents[0], resolution=96, spacing=0.05)
    assert g.panel_names == ("front", "back")
    corners = np.arange(3 * len(g.faces)).reshape(-1, 3)
    assert triangle_angles(g.face_uv.reshape(-1, 2), corners).max() <= MAX_ANGLE
    g.cloth()  # manifold: the simulator's cloth builds
    edges = np.sort(np.concatenate([g.faces[:, [0, 1]], g.faces[:, [1, 2]], g.faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2
    # every seam joins the front to the back
    seams = {lab for p in g.pattern.panels for lab in p.labels if lab.startswith("side")}
    assert seams == {"side_l", "side_r"}
    for p in g.pattern.panels:
        assert {"side_l", "side_r"} <= set(p.labels)
    # the rest shape is near the true one
    assert chamfer_x1e3(g.rest_positions, g.faces, records[0].rest_positions,
                        records[0].faces, points=2000) < 1.0
    # the pattern drapes, and the garment simulates, with sim unchanged
    s = sim.Simulator(g.cloth(), g.rest_positions, anny_rest_body.collider(query_radius=0.05))
    for _ in range(3):
        s.step()
    assert np.isfinite(s.x.numpy()).all()
    draped = drape(g.pattern, anny_rest_body, spacing=0.06, settle_frames=5, max_iters=60,
                   settle_iterations=20)
    assert draped.vertex_count > 50 and np.isfinite(draped.rest_positions).all()


def test_seam_errors_compare_each_true_seam_with_the_predicted_one(records):
    from dataclasses import replace

    from warpgarment.isp.prior import seam_errors, seam_lengths

    truth = records[0].pattern
    lengths = seam_lengths(truth)
    assert set(lengths) == {"side_l", "side_r"} and min(lengths.values()) > 0.3
    assert seam_errors(truth, truth) == {"side_l": 0.0, "side_r": 0.0}
    # the left side seam labelled free hem on every panel: missing; the other at its length
    opened = replace(truth, panels=[replace(q, labels=tuple("hem" if lab == "side_l" else lab
                                                            for lab in q.labels))
                                    for q in truth.panels])
    assert seam_errors(opened, truth) == {"side_l": -1.0, "side_r": 0.0}
    assert seam_errors(None, truth) == {"side_l": -1.0, "side_r": -1.0}
    # the first half of the right seam's edges relabelled on each panel: about half short
    def halved(q):
        right = [k for k, lab in enumerate(q.labels) if lab == "side_r"]
        first = set(right[: len(right) // 2])
        return replace(q, labels=tuple("hem" if k in first else lab
                                       for k, lab in enumerate(q.labels)))

    error = seam_errors(replace(truth, panels=[halved(q) for q in truth.panels]), truth)
    assert error["side_l"] == 0.0 and -0.7 < error["side_r"] < -0.3


def test_chamfer_is_the_papers():
    # two parallel unit squares 10 cm apart: each direction's mean squared distance is 1e-2 m^2
    # (plus the samples' own spacing, about 1% of it)
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    cd = chamfer_x1e3(v, f, v + [0, 0, 0.1], f, points=4000)
    assert 20.0 <= cd < 20.0 * 1.05


@pytest.mark.slow
def test_a_resumed_training_table_is_kept_only_for_the_same_samples(records, tmp_path):
    """A folder whose samples were made again (same ids, other seam labels) gets a new table
    and no resumed checkpoint: both are keyed by the records' digest."""
    from dataclasses import replace

    from warpgarment.isp.train import _table, records_digest

    labels = labels_of(records)
    path, said = tmp_path / "table.npz", []
    digest = records_digest(records)
    first = _table(records, labels, path, 0, False, said.append, digest)
    again = _table(records, labels, path, 0, True, said.append, digest)
    assert len(said) == 1 and np.array_equal(again.label, first.label)
    p0 = records[0].pattern
    q = p0.panels[0]
    relabelled = replace(q, labels=tuple("hem" if lab == "waist" else lab for lab in q.labels))
    other = [replace(records[0], pattern=replace(p0, panels=[relabelled, *p0.panels[1:]])),
             records[1]]
    assert records_digest(other) != digest and [r.id for r in other] == [r.id for r in records]
    _table(other, labels, path, 0, True, said.append, records_digest(other))
    assert len(said) == 2


def test_train_and_eval_commands(tmp_path, capsys):
    from warpgarment.cli import main
    from warpgarment.synth import SynthConfig, synthesize

    data = tmp_path / "data"
    synthesize(SynthConfig(category="skirt", count=4, seed=2, samples_per_garment=1, size=64,
                           spacing=0.05), data, quiet=True)
    out = tmp_path / "w" / "skirt.safetensors"
    assert main(["train-isp", "--category", "skirt", "--data", str(data), "--epochs", "3",
                 "--width", "32", "--out", str(out), "--quiet"]) == 0
    assert out.is_file() and (tmp_path / "w" / "skirt_training.png").is_file()
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["epochs"] == 3 and card["training_command"].startswith("warpgarment train-isp")
    capsys.readouterr()
    assert main(["eval-isp", "--category", "skirt", "--data", str(data), "--weights", str(out),
                 "--split", "all", "--limit", "1", "--quiet", "--card"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["count"] == 1 and 0 <= line["panel_iou"] <= 1
    assert set(line) >= {"category", "count", "panel_iou", "rest_cd_x1e3", "seconds"}
    assert line["seam_error"] >= 0 and 0 <= line["short_seams"] <= 1
    assert json.loads(out.with_suffix(".json").read_text())["eval"][-1]["count"] == line["count"]
    assert main(["train-isp", "--category", "skirt", "--data", str(tmp_path / "nope")]) == 2
    assert main(["train-isp", "--category", "skirt", "--data", str(data), "--epochs", "0",
                 "--out", str(out)]) == 2
    assert "--epochs 0" in capsys.readouterr().err


def test_traced_points_project_onto_the_zero_level_within_reach(monkeypatch):
    """The Newton steps that put traced outline points on a code's zero level land exactly on
    it where the distance is well shaped, and move a point at most ``reach`` a step where it is
    nearly flat (an unbounded step threw points metres outside the domain)."""
    prior = ShapePrior.load("skirt")
    z = torch.as_tensor(prior.latents[0])
    pts = np.array([[0.0, -0.2], [0.012, -0.3], [-0.02, 0.0]])
    monkeypatch.setattr(prior, "signed_distance", lambda side, x, z_: x[:, 0] - 0.005)
    np.testing.assert_allclose(prior._project(0, pts, z, 0.01)[:, 0], 0.005, atol=1e-6)
    monkeypatch.setattr(prior, "signed_distance", lambda side, x, z_: 1e-4 * x[:, 0] + 1e-3)
    moved = prior._project(0, pts, z, 0.01, steps=4)
    np.testing.assert_allclose(pts[:, 0] - moved[:, 0], 0.04, atol=1e-6)
    np.testing.assert_allclose(moved[:, 1], pts[:, 1], atol=1e-7)


def test_a_prediction_that_does_not_sew_is_traced_again(tracings):
    """``mesh`` tries the projected tracing at each simplification, then the trace itself (the
    projection can fold an outline), then the occupancy opened (a sliver thinner than the mesh
    spacing): the first that sews is meshed. ``trace``'s opening takes the sliver away."""
    from warpgarment.isp.mesh import trace
    from warpgarment.isp.prior import MESH_FALLBACKS, MESH_SIMPLIFY

    inside = np.zeros((40, 40), bool)
    inside[10:30, 10:30] = True
    inside[19, 30:38] = True                      # a sliver one cell thin
    grid = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), -1)
    assert trace(inside, grid)[:, 0].max() == 37
    assert trace(inside, grid, opening=3)[:, 0].max() == 29

    prior = ShapePrior.load("skirt")
    tracings.sews = lambda t: t[1:] == MESH_FALLBACKS[2]   # only the opened, projected one
    g = prior.mesh(prior.latents[7])
    g.cloth()
    n = len(MESH_SIMPLIFY)
    tried = [t[1:] for t in tracings.tried]
    assert tried == [MESH_FALLBACKS[0]] * n + [MESH_FALLBACKS[1]] * n + [MESH_FALLBACKS[2]]
    tracings.tried.clear()
    tracings.sews = lambda t: False
    with pytest.raises(ValueError, match="could not be sewn: a stand-in"):
        prior.mesh(prior.latents[7])
    assert len(tracings.tried) == n * len(MESH_FALLBACKS)


@pytest.mark.slow
def test_fit_latent_keeps_a_code_with_panels_on_empty_maps():
    """Maps with no inside on a side (a failed prediction) would fit a code with no panel there,
    which cannot be meshed: the starting training code is returned instead."""
    prior = ShapePrior.load("shirt")
    occ = prior.panels(prior.latents[2], 64).occupancy
    # a fast fit (lr 0.3) to an empty front map empties the front panel (0 cells at 64 x 64)
    z = prior.fit_latent(np.zeros_like(occ[0]), occ[1], iterations=100, lr=0.3)
    panels = prior.panels(z, 64).occupancy
    assert panels[0].any() and panels[1].any()
    prior.mesh(z).cloth()  # it meshes and sews


@pytest.mark.slow
def test_a_code_that_cannot_be_sewn_moves_toward_a_training_code(monkeypatch):
    """``mesh_toward``: where a code's panels cannot be sewn, the first code on the way to the
    anchor that can is meshed (and recorded); ``best_training_code`` finds a training code
    from its own panels."""
    prior = ShapePrior.load("shirt")
    assert np.array_equal(prior.best_training_code(*prior.panels(prior.latents[5], 64).occupancy),
                          prior.latents[5])
    anchor = prior.latents[1]
    far = anchor + 2 * (prior.latents[2] - anchor)
    real = ShapePrior.mesh

    def mesh(self, z, **kwargs):   # codes more than 0.6 of the way out fail to sew
        if np.linalg.norm(np.asarray(z) - anchor) > 0.6 * np.linalg.norm(far - anchor):
            raise ValueError("could not be sewn (a stand-in)")
        return real(self, z, **kwargs)

    monkeypatch.setattr(ShapePrior, "mesh", mesh)
    garment, code = prior.mesh_toward(far, anchor)
    assert garment.report["latent_blend"] == 0.5
    np.testing.assert_allclose(code, anchor + 0.5 * (far - anchor), atol=1e-6)
    garment.cloth()
    garment, code = prior.mesh_toward(anchor + 0.1 * (far - anchor), anchor)
    assert "latent_blend" not in garment.report
    with pytest.raises(ValueError, match="a stand-in"):
        prior.mesh_toward(far, anchor, steps=(1.0, 0.75))


@pytest.mark.slow
def test_a_pattern_without_a_shoulder_seam_moves_toward_a_training_code(monkeypatch):
    """``mesh_toward`` wants every seam of the anchor at least half the anchor's length: where
    the label head calls a shirt's shoulder line open (the panels still sew, but the shirt
    would fall off the body), the first code on the way to the anchor that has it is meshed;
    where no step has it, the code itself, its report naming the short seam."""
    from dataclasses import replace

    from warpgarment.isp.prior import seam_lengths

    prior = ShapePrior.load("shirt")
    anchor = prior.latents[1]
    far = anchor + 1.2 * (prior.latents[2] - anchor)
    lengths = seam_lengths(prior.pattern(anchor))
    assert set(lengths) == {"side_l", "side_r", "top_l", "top_r"} and lengths["top_l"] > 0.1
    assert abs(lengths["top_l"] - lengths["top_r"]) < 0.01   # the shirt is symmetric
    real = ShapePrior.pattern
    reach = {"share": 0.6}

    def pattern(self, z, *args, **kwargs):   # codes far out lose their left shoulder seam
        pat = real(self, z, *args, **kwargs)
        if np.linalg.norm(np.asarray(z) - anchor) > reach["share"] * np.linalg.norm(far - anchor):
            pat = replace(pat, panels=tuple(
                replace(q, labels=tuple("neck" if lab == "top_l" else lab for lab in q.labels))
                for q in pat.panels))
        return pat

    monkeypatch.setattr(ShapePrior, "pattern", pattern)
    with pytest.raises(ValueError, match="top_l seam"):
        prior.mesh(far, seams={"top_l": 0.01})
    garment = prior.mesh(far)            # it sews without the seam
    assert "top_l" not in seam_lengths(garment.pattern)
    garment, code = prior.mesh_toward(far, anchor)
    assert garment.report["latent_blend"] == 0.5
    assert "short_seams" not in garment.report
    assert seam_lengths(garment.pattern)["top_l"] >= 0.5 * lengths["top_l"]
    np.testing.assert_allclose(code, anchor + 0.5 * (far - anchor), atol=1e-6)
    garment, code = prior.mesh_toward(far, anchor, steps=(1.0, 0.75))  # no step has it
    assert garment.report["short_seams"] == ["top_l"]
    assert "latent_blend" not in garment.report
    np.testing.assert_allclose(code, far, atol=1e-6)


def _open_jacket(body, seed, spacing=0.05, apart=0.05, **design):
    """A jacket's record in the prior's layout, its rest positions placed (not draped) with the
    two front halves moved ``apart`` [m] each away from the centre, as an open jacket hangs."""
    from warpgarment.body.measure import measure
    from warpgarment.isp.data import pattern_in_layout, to_layout
    from warpgarment.pattern import make_pattern
    from warpgarment.sewing import place, sew, weld

    pattern = make_pattern("jacket", measure(body), seed=seed, **design)
    sewing = sew(pattern, spacing)
    pos, faces, face_uv, _, _ = weld(sewing, place(sewing, pattern, body))
    names = [p.name for p in pattern.panels]
    assert names == ["front_l", "front_r", "back"]
    for k, sign in ((0, 1.0), (1, -1.0)):
        on = np.unique(faces[sewing.panel_ids == k])
        seam = np.unique(faces[sewing.panel_ids == 2])
        pos[np.setdiff1d(on, seam), 0] += sign * apart   # the side seams stay sewn to the back
    return GarmentRecord(f"jacket_{seed}", "train", pattern_in_layout(pattern), pos, faces,
                         to_layout(face_uv, sewing.panel_ids, names), sewing.panel_ids)


@pytest.mark.slow
def test_an_open_front_is_two_halves_apart_in_the_layout_and_meshes_open(anny_rest_body):
    """The jacket's front halves meet at u = 0 in the pattern; in the prior's layout they lie
    OPEN_FRONT_GAP apart, so a tiny prior learns the opening, meshes the front as two panels
    with free centre edges and puts those edges where the training garment's hang."""
    from warpgarment.isp.data import OPEN_FRONT_GAP

    records = [_open_jacket(anny_rest_body, 3), _open_jacket(anny_rest_body, 8)]
    front = side_panels(records[0].pattern, 1)
    assert [p.name for p in front] == ["front_l", "front_r"]
    assert front[0].outline[:, 0].min() == pytest.approx(OPEN_FRONT_GAP)
    assert front[1].outline[:, 0].max() == pytest.approx(-OPEN_FRONT_GAP)
    torch.manual_seed(0)
    labels = labels_of(records)
    assert {"opening_l", "opening_r"} <= set(labels)
    table = build_table(records, labels, sdf_points=2048, atlas_points=1024)
    # the layout's gap is outside the front panels (positive distance) and inside the back
    gap = np.array([[0.0, 0.2]])
    assert signed_distance(gap, front)[0] > 0.9 * OPEN_FRONT_GAP
    prior = _overfit("jacket", records, labels, table)
    assert prior.open_front
    iou, _ = _iou(prior, prior.latents[0], records[0])
    assert iou > 0.95
    g = prior.mesh(prior.latents[0], resolution=128, spacing=0.05)
    assert g.panel_names == ("front_l", "front_r", "back")
    g.cloth()   # manifold
    # the halves meet at u = 0 again in the mesh's pattern coordinates (within the traced
    # outline's precision), the left one at u > 0
    fl = g.face_uv[g.panel_ids == 0].reshape(-1, 2)
    fr = g.face_uv[g.panel_ids == 1].reshape(-1, 2)
    assert abs(fl[:, 0].min()) < 0.01 and abs(fr[:, 0].max()) < 0.01
    assert fl[:, 0].mean() > 0.1 and fr[:, 0].mean() < -0.1
    # the centre edges are free (boundary) edges, not welded to each other
    edges = np.sort(np.concatenate([g.faces[:, [0, 1]], g.faces[:, [1, 2]], g.faces[:, [2, 0]]]), 1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = np.unique(uniq[counts == 1])
    lefts = np.unique(g.faces[g.panel_ids == 0])
    rights = np.unique(g.faces[g.panel_ids == 1])
    assert not np.intersect1d(lefts, rights).size
    centre_l = np.intersect1d(boundary, lefts[np.abs(g.uv[lefts, 0]) < 0.01])
    centre_r = np.intersect1d(boundary, rights[np.abs(g.uv[rights, 0]) < 0.01])
    assert len(centre_l) >= 5 and len(centre_r) >= 5
    # the atlas puts the two centre edges where the training jacket's hang: 2 x 5 cm apart
    x_l = g.rest_positions[centre_l, 0].mean()
    x_r = g.rest_positions[centre_r, 0].mean()
    assert 0.08 < x_l - x_r < 0.12, (x_l, x_r)


@pytest.mark.slow
def test_a_closed_front_is_meshed_sewn_at_the_centre(anny_rest_body):
    """A closed jacket's halves lie apart in the layout as an open one's do, their centre edges
    labelled ``centre_front``: a tiny prior of one open and one closed jacket meshes the closed
    one's halves welded along the centre from the hem up, the open one's apart."""
    records = [_open_jacket(anny_rest_body, 3), _open_jacket(anny_rest_body, 8, apart=0.0,
                                                            closed=1.0)]
    torch.manual_seed(0)
    labels = labels_of(records)
    assert {"opening_l", "opening_r", "centre_front"} <= set(labels)
    table = build_table(records, labels, sdf_points=2048, atlas_points=1024)
    prior = _overfit("jacket", records, labels, table)
    assert prior.open_front
    shared = []
    for z in prior.latents:
        g = prior.mesh(z, resolution=128, spacing=0.05)
        assert g.panel_names == ("front_l", "front_r", "back")
        g.cloth()   # manifold, consistently oriented
        lefts, rights = (np.unique(g.faces[g.panel_ids == k]) for k in (0, 1))
        shared.append(np.intersect1d(lefts, rights))
    assert len(shared[0]) == 0
    assert len(shared[1]) >= 5
    # the welded vertices run down the centre of the front (at u = 0 in pattern space)
    g = prior.mesh(prior.latents[1], resolution=128, spacing=0.05)
    assert np.abs(g.uv[shared[1], 0]).max() < 0.02


def _square_outline(runs_, step=0.005):
    """Points (C, 2) and label names along a closed polyline through corners, densely: runs_ is
    [(label, start corner)], each run going to the next run's corner."""
    pts, names = [], []
    for k, (label, a) in enumerate(runs_):
        b = np.asarray(runs_[(k + 1) % len(runs_)][1], float)
        a = np.asarray(a, float)
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        t = np.arange(n)[:, None] / n
        pts.append(a + t * (b - a))
        names += [label] * n
    return np.concatenate(pts), names


def test_a_seam_ending_at_a_corner_found_on_one_side_only_sews_consistently_oriented():
    """A predicted seam (top_r) whose end corner differs between the sides (the front's turns into
    the cuff at the panel's corner, the back's into an armhole 5 cm before it) ends at one common
    corner on both sides: neither outline turns back on itself, and the sewn mesh is consistently
    oriented (such dresses failed Garment.cloth() before)."""
    from sim.cloth import _hinges
    from warpgarment.isp.mesh import outlines, pattern_from_outlines
    from warpgarment.sewing import sew, weld

    labels = ("hem", "side_l", "top_l", "neck", "top_r", "armhole_r", "cuff_r", "side_r")
    common = [("hem", (-0.2, -0.3)), ("side_l", (0.2, -0.3)), ("top_l", (0.2, 0.3)),
              ("neck", (0.05, 0.3)), ("top_r", (-0.05, 0.3))]
    front = common + [("cuff_r", (-0.2, 0.3)), ("side_r", (-0.2, 0.1))]
    back = common + [("armhole_r", (-0.15, 0.3)), ("cuff_r", (-0.2, 0.2)),
                     ("side_r", (-0.2, 0.1))]
    contours, point_labels = [], []
    for runs_ in (front, back):
        pts, names = _square_outline(runs_)
        contours.append(pts)
        point_labels.append(np.array([labels.index(n) for n in names]))
    panels = outlines(contours, point_labels, labels, "hem", tolerance=0.0015, min_edge=0.01)
    ends = []
    for outline, segs in panels:
        k = segs.index("top_r")
        stop = k + segs.count("top_r")
        run = outline[k:stop + 1]
        ends.append(run[-1])
        # the run goes one way along the top edge (u falls), never back
        assert np.all(np.diff(run[:, 0]) < 0), run
    assert np.allclose(ends[0], ends[1]) and ends[0][0] == pytest.approx(-0.175, abs=0.01)
    pattern = pattern_from_outlines("dress", panels)
    sewing = sew(pattern, 0.035)
    _, faces, _, _, _ = weld(sewing, np.zeros((len(sewing.points), 3)))
    _hinges(faces, int(faces.max()) + 1)   # raises when two faces of an edge disagree
