"""The fitter: the image terms against their definitions, gradients only through visible faces, a
short two-stage fit of a tiny D's sample that lowers its loss stage by stage, the flattening, the
barriers, settling and the settings (the commands: ``test_fit_command.py``)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from warpgarment.fit import FitSettings, ImageTarget, Observation, fit, image_losses
from warpgarment.fit.losses import (
    CD_SCALE,
    face_centres_normals,
    subdivision_weights,
    vertex_normals,
)
from warpgarment.render import Camera


def quick_settings(iterations: int, settle: int = 0, category: str = "shirt",
                   **more) -> FitSettings:
    """The category's settings with both stages capped at ``iterations`` and ``settle`` frames
    of settling."""
    return FitSettings.for_category(category, {"stage_a.iterations": iterations,
                                               "stage_b.iterations": iterations,
                                               "settle.frames": settle, **more})


def _square_target(size=32, lo=8, hi=20):
    mask = np.zeros((size, size), bool)
    mask[lo:hi, lo:hi] = True
    normals = np.zeros((size, size, 3), np.float32)
    normals[mask] = (0.0, 0.0, 1.0)
    return mask, normals


def test_chamfer_matches_brute_force():
    mask, normals = _square_target()
    target = ImageTarget.from_maps(normals, mask)
    pix = torch.tensor([[3.5, 4.5], [14.5, 14.5], [25.0, 10.0], [9.2, 30.0]])
    rows, cols = np.nonzero(mask)
    px = np.stack([cols + 0.5, rows + 0.5], 1)
    d_out = np.array([np.min(np.linalg.norm(px - p, axis=1)) for p in pix.numpy()])
    got = target.lookup(target.distance, pix)[:, 0].numpy()
    # the distance transform is exact at pixel centres and bilinear in between
    np.testing.assert_allclose(got[:2], np.maximum(d_out[:2] - 0.0, 0.0), atol=0.15)
    assert got[1] == pytest.approx(0.0, abs=1e-6)
    assert np.all(np.abs(got - d_out) < 1.0)


def test_losses_reach_only_visible_faces():
    mask, normals = _square_target()
    target = ImageTarget.from_maps(normals, mask)
    cam = Camera(width=32, height=32, target=(0.0, 0.0, 0.0), extent=2.0)
    # two triangles facing the camera, one inside the mask and one beside it
    x = torch.tensor([[-0.3, 0.3, 0.0], [0.0, 0.3, 0.0], [-0.3, 0.0, 0.0],
                      [0.6, -0.6, 0.0], [0.9, -0.6, 0.0], [0.6, -0.9, 0.0]],
                     dtype=torch.float64, requires_grad=True)
    faces = torch.tensor([[0, 2, 1], [3, 5, 4]])
    _, n = face_centres_normals(x, faces)
    assert torch.allclose(n[:, 2].abs(), torch.ones(2, dtype=torch.float64))
    visible = np.array([True, False])
    out = image_losses(x, faces, visible, cam, target, subdivision=1)
    (out["cd"] + out["normal"]).backward()
    assert x.grad[:3].abs().sum() > 0 and torch.all(x.grad[3:] == 0)
    # a face whose normal matches the map pays no forward normal term; CD is the formula's
    c = x[:3].detach().mean(0, keepdim=True)
    pix = cam.project(c)
    rows, cols = np.nonzero(mask)
    px = torch.from_numpy(np.stack([cols + 0.5, rows + 0.5], 1)).double()
    back = ((px - pix) ** 2).sum(1).mean()
    fwd = target.lookup(target.distance, pix.float())[0, 0].double() ** 2
    assert float(out["cd"]) == pytest.approx(float((back + fwd) / CD_SCALE), rel=1e-4)
    assert float(out["normal"]) == pytest.approx(0.0, abs=1e-6)


def test_subdivided_samples_match_their_definition():
    # the n x n subdivision's centres: n^2 distinct points inside the triangle, mean at its centre
    for n in (1, 2, 3, 4):
        w = subdivision_weights(n)
        assert w.shape == (n * n, 3) and np.all(w > 0)
        np.testing.assert_allclose(w.sum(1), 1.0)
        np.testing.assert_allclose(w.mean(0), 1 / 3)
        assert len(np.unique(np.round(w, 9), axis=0)) == n * n
    # the samples of the visible face, projected, give the formula's Chamfer; a flat face facing
    # the camera (interpolated normals equal to its own) pays no normal term
    mask, normals = _square_target()
    target = ImageTarget.from_maps(normals, mask)
    cam = Camera(width=32, height=32, target=(0.0, 0.0, 0.0), extent=2.0)
    x = torch.tensor([[-0.3, 0.3, 0.0], [0.0, 0.3, 0.0], [-0.3, 0.0, 0.0]], dtype=torch.float64)
    faces = torch.tensor([[0, 2, 1]])
    np.testing.assert_allclose(vertex_normals(x, faces).abs()[:, 2].numpy(), 1.0)
    out = image_losses(x, faces, np.array([True]), cam, target, subdivision=3)
    pts = torch.from_numpy(subdivision_weights(3)) @ x
    pix = cam.project(pts)
    rows, cols = np.nonzero(mask)
    px = torch.from_numpy(np.stack([cols + 0.5, rows + 0.5], 1)).double()
    back = torch.cdist(px, pix).min(1).values.pow(2).mean()
    fwd = target.lookup(target.distance, pix.float())[:, 0].double().pow(2).mean()
    assert float(out["cd"]) == pytest.approx(float((back + fwd) / CD_SCALE), rel=1e-4)
    assert float(out["normal"]) == pytest.approx(0.0, abs=1e-6)
    # the face lies inside the mask (no sample -> mask term): finer samples cover it better
    coarse = image_losses(x, faces, np.array([True]), cam, target, subdivision=1)
    assert float(out["cd"]) < float(coarse["cd"])


def _strain(garment, x):
    """Median |3D edge length / pattern edge length - 1| of the state ``x``."""
    p = np.asarray(x)[garment.faces]
    l3 = np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2)
    lp = np.linalg.norm(garment.face_uv[:, [1, 2, 0]] - garment.face_uv, axis=2)
    return float(np.median(np.abs(l3 / lp - 1)))


def test_flatten_pattern_keeps_the_fitted_lengths(shirt_prior):
    from warpgarment.fit.flatten import flatten_pattern

    g = shirt_prior.mesh(shirt_prior.latents[0], spacing=0.05)
    x = g.rest_positions
    flat, _ = flatten_pattern(g, x)
    # the atlas' rest state is a few % off its own pattern; its flattening far less
    assert _strain(flat, x) < 0.5 * _strain(g, x) and _strain(flat, x) < 0.02
    # each face keeps its orientation; a vertex's own coordinates are one of its corners'
    def signed(fuv):
        a, b = fuv[:, 1] - fuv[:, 0], fuv[:, 2] - fuv[:, 0]
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    assert np.all(np.sign(signed(flat.face_uv)) == np.sign(signed(g.face_uv)))
    assert np.any(np.all(np.isclose(flat.uv[g.faces], flat.face_uv), axis=2), axis=1).all()
    # the garment shrunk by 10% in 3D gives a pattern 10% smaller, outlines included
    small, _ = flatten_pattern(g, 0.9 * x)
    ratio = np.linalg.norm(np.diff(small.face_uv, axis=1), axis=2) / np.linalg.norm(
        np.diff(flat.face_uv, axis=1), axis=2)
    assert np.median(ratio) == pytest.approx(0.9, abs=2e-3)
    for a, b in zip(small.pattern.panels, flat.pattern.panels):
        assert a.area == pytest.approx(0.81 * b.area, rel=0.02)
    # an outline still bounds its panel's faces: their areas agree
    for k, panel in enumerate(flat.pattern.panels):
        faces_area = 0.5 * np.abs(signed(flat.face_uv[flat.panel_ids == k])).sum()
        assert abs(panel.area) == pytest.approx(faces_area, rel=0.03)
    # a skirt's waistband faces are shrunk by the grip, the other faces not
    from warpgarment.fit.flatten import WAISTBAND_GRIP
    from warpgarment.isp import ShapePrior

    prior = ShapePrior.load("skirt")
    skirt = prior.mesh(prior.latents[7], spacing=0.05)
    band = skirt.face_stiffness > 1
    gripped, _ = flatten_pattern(skirt, skirt.rest_positions)
    loose, _ = flatten_pattern(skirt, skirt.rest_positions, grip=1.0)
    ratio = signed(gripped.face_uv) / signed(loose.face_uv)
    np.testing.assert_allclose(ratio[band], WAISTBAND_GRIP ** 2)
    np.testing.assert_allclose(ratio[~band], 1.0)


def test_two_stage_fit_lowers_the_loss(tiny_model, shirts, tiny_table):
    from warpgarment.deform.data import sample_body
    from warpgarment.synth.sample import read_sample

    model, _ = tiny_model
    before = [p.detach().clone() for p in model.net.head.parameters()]
    s = read_sample(shirts / tiny_table.ids[0])
    obs = Observation(s["normals"], s["mask"], sample_body(s), Camera.from_dict(s["camera"]))
    r = fit(obs, model, quick_settings(25, settle=30), progress=False)
    a, b = r.stages["finetune"], r.stages["vertex"]
    assert 1 <= len(a.losses) <= 25 and 1 <= len(b.losses) <= 25
    assert min(h["total"] for h in a.losses) < a.losses[0]["total"]
    assert min(h["total"] for h in b.losses) < b.losses[0]["total"]
    # the hidden vertices are held at D's prediction: no move at the first iterate of stage A
    assert a.losses[0]["anchor"] == pytest.approx(0.0, abs=1e-9)
    assert all(h["anchor"] >= 0 for h in a.losses + b.losses)
    # the best iterate is the one returned
    assert a.losses[a.best_iteration]["total"] == min(h["total"] for h in a.losses)
    # the result is the fitted state; with settling, the settled one beside it, with its move,
    # on the same (re-flattened) pattern
    settled = r.stages["settle"]
    np.testing.assert_array_equal(r.garment.positions, b.positions)
    np.testing.assert_array_equal(r.settled.positions, settled.positions)
    np.testing.assert_array_equal(r.settled.rest_positions, r.garment.rest_positions)
    assert 1 <= settled.losses[0]["frames"] <= 30
    assert 1 <= settled.losses[0]["passes"] <= settled.losses[0]["frames"]
    # its pattern was re-flattened from the fitted state: far less strained by it than ISP's
    assert _strain(r.garment, b.positions) < 0.5 * _strain(r.prediction.garment, b.positions)
    move = np.linalg.norm(settled.positions - b.positions, axis=1).max()
    assert settled.losses[0]["largest_move_m"] == pytest.approx(move)
    mean = np.linalg.norm(settled.positions - b.positions, axis=1).mean()
    assert settled.losses[0]["mean_move_m"] == pytest.approx(mean)
    assert settled.losses[0]["corrections"] in (0, 1, 2)
    # at rest only where 10 frames of a fresh simulator at its own damping moved it < 1 mm
    st = settled.losses[0]
    assert isinstance(st["at_rest"], bool)
    if st["at_rest"]:
        assert st["check_move_m"] <= 1e-3
    assert r.garment.positions.shape == r.garment.rest_positions.shape
    # the model's own head is left as it was (stage A fine-tunes a copy)
    assert all(torch.equal(p, q) for p, q in zip(before, model.net.head.parameters()))


def test_stage_b_starts_from_both_and_keeps_the_lower_end(tiny_model, shirts, tiny_table):
    """``both``: stage B runs from stage A's result and from D's raw prediction and keeps the
    run that ends at the lower loss; the run from raw is stage B alone (eval's vertex_only row);
    ``finetune`` (the default) is the published schedule."""
    from warpgarment.deform.data import sample_body
    from warpgarment.synth.sample import read_sample

    model, _ = tiny_model
    s = read_sample(shirts / tiny_table.ids[0])
    obs = Observation(s["normals"], s["mask"], sample_body(s), Camera.from_dict(s["camera"]))
    r = fit(obs, model, quick_settings(15, **{"stage_b.start": "both"}), progress=False)
    runs = {k: r.stages[f"vertex_from_{k}"] for k in ("raw", "finetune")}
    chosen = r.stages["vertex"].settings
    ends = {k: run.losses[run.best_iteration]["total"] for k, run in runs.items()}
    assert chosen["end_loss"] == pytest.approx(ends)
    assert chosen["start"] == min(ends, key=ends.get)
    np.testing.assert_array_equal(r.stages["vertex"].positions, runs[chosen["start"]].positions)
    # each run starts where it says: its first iterate is its start, at the recorded loss
    for k in runs:
        assert runs[k].losses[0]["total"] == pytest.approx(chosen["start_loss"][k], rel=1e-9)
    assert chosen["start_loss"]["raw"] != chosen["start_loss"]["finetune"]
    alone = fit(obs, model, quick_settings(15, **{"stage_a.iterations": 0}), progress=False)
    np.testing.assert_allclose(alone.stages["vertex"].positions, runs["raw"].positions,
                               atol=1e-12)
    published = fit(obs, model, quick_settings(15), progress=False)
    np.testing.assert_allclose(published.stages["vertex"].positions,
                               runs["finetune"].positions, atol=1e-12)
    assert "vertex_from_raw" not in published.stages
    assert published.stages["vertex"].settings["start"] == "finetune"  # a shirt's default
    with pytest.raises(ValueError, match="stage_b.start 'middle'"):
        quick = quick_settings(15)
        fit(obs, model, replace(quick, stage_b=replace(quick.stage_b, start="middle")),
            progress=False)


def test_a_samples_true_garment_is_the_one_the_factory_draped(shirts, anny_rest_body):
    """``eval``'s truth_settled row settles the sample's own garment: made again from the
    sample, its rest drape is at rest on the canonical body as the factory left it."""
    from warpgarment.fit.evaluate import true_garment
    from warpgarment.fit.settle import settle
    from warpgarment.synth.sample import read_sample

    s = read_sample(next(p for p in sorted(shirts.iterdir()) if (p / "sample.npz").is_file()))
    g = true_garment(s)
    assert [p.name for p in g.pattern.panels] == list(g.panel_names)
    assert g.pattern.seed == int(s["garment_seed"])
    x, stats = settle(g, g.rest_positions, anny_rest_body, frames=60)
    assert stats["at_rest"] and np.linalg.norm(x - g.rest_positions, axis=1).max() < 2e-3


@pytest.mark.slow
def test_the_true_garment_of_a_template_and_a_widened_sample(tmp_path, anny_rest_body):
    """``eval`` on samples drawn from a template (cut into canonical panels) and from the
    widened generator: each sample's garment is made again from its manifest row (the
    template's variation, the widened design), waistband included, and its rest drape is at
    rest on the canonical body as the factory left it."""
    from warpgarment.deform.data import sample_rows
    from warpgarment.fit.evaluate import design_label, true_garment
    from warpgarment.fit.settle import settle
    from warpgarment.synth import SynthConfig, synthesize
    from warpgarment.synth.sample import read_sample

    template = Path(__file__).resolve().parents[2] / "shared" / "patterns" / \
        "skirt_4_panels.json"
    if not template.is_file():
        pytest.skip("the shared pattern templates are not here")
    for designs, templates in (("templates", (str(template),)), ("wide", ())):
        out = tmp_path / designs
        synthesize(SynthConfig(category="skirt", count=1, seed=7, samples_per_garment=1, size=64,
                               designs=designs, templates=templates), out, quiet=True)
        row = sample_rows(out, "skirt")[0]
        s = read_sample(out / row["id"])
        g = true_garment(s, row, templates)
        assert design_label(row) == ("template:skirt_4_panels" if templates else "wide")
        assert g.face_stiffness is not None  # the waistband
        x, stats = settle(g, g.rest_positions, anny_rest_body, frames=60)
        assert stats["at_rest"] and np.linalg.norm(x - g.rest_positions, axis=1).max() < 2e-3
        if templates:
            drawn = (s, row)
    with pytest.raises(ValueError, match="skirt_4_panels"):  # its template not among those given
        true_garment(*drawn, (str(tmp_path / "other.json"),))


def test_carried_strain_and_a_prestressed_flattening(shirt_prior):
    from warpgarment.fit.flatten import carried_strain, flatten_pattern

    g = shirt_prior.mesh(shirt_prior.latents[0], spacing=0.05)
    x = g.rest_positions
    eye = np.broadcast_to(np.eye(2), (len(g.faces), 2, 2))
    np.testing.assert_allclose(carried_strain(g, x, x), eye, atol=1e-9)
    # a state 10% larger everywhere carries a stretch of 1.1; its inverse shrinks by 1 / 1.1
    np.testing.assert_allclose(carried_strain(g, x, 1.1 * x), 1.1 * eye, atol=1e-9)
    pre = carried_strain(g, x, 1.1 * x, power=-1.0)
    np.testing.assert_allclose(pre, eye / 1.1, atol=1e-9)
    # flattening with it is flattening the shrunk state; a stretch along one way of the
    # pattern only shortens the pattern that way
    a, _ = flatten_pattern(g, x, prestress=pre)
    b, _ = flatten_pattern(g, x / 1.1)
    np.testing.assert_allclose(a.face_uv, b.face_uv, atol=1e-6)
    flat, _ = flatten_pattern(g, x)
    one = eye.copy()
    one[:, 0, 0] = 0.9  # each triangle's first edge shortened by 10%
    c, _ = flatten_pattern(g, x, prestress=one)
    e0 = np.linalg.norm(c.face_uv[:, 1] - c.face_uv[:, 0], axis=1) / np.linalg.norm(
        flat.face_uv[:, 1] - flat.face_uv[:, 0], axis=1)
    assert np.median(e0) < 0.95
    assert a.pattern.panels[0].area == pytest.approx(flat.pattern.panels[0].area / 1.21,
                                                     rel=0.02)


def test_a_crushed_triangle_can_keep_its_pattern_shape_when_flattened():
    from warpgarment.fit.flatten import collapsed_faces, flatten_pattern
    from warpgarment.isp import ShapePrior

    prior = ShapePrior.load("skirt")
    g = prior.mesh(prior.latents[7], spacing=0.05)
    x = np.asarray(g.rest_positions, np.float64).copy()
    assert not collapsed_faces(g, x).any()
    intact, _ = flatten_pattern(g, x)
    # crush one face: its first corner moved 95% of the way to the middle of its opposite edge
    # (flattened from its fitted shape it became a sliver of 6% of its area; all the way, the
    # flattening failed on a singular matrix)
    f = np.asarray(g.faces)
    k = len(f) // 2
    x[f[k, 0]] += 0.95 * (0.5 * (x[f[k, 1]] + x[f[k, 2]]) - x[f[k, 0]])
    assert collapsed_faces(g, x, ring=False).sum() == 1
    crushed = collapsed_faces(g, x)  # and the faces around it
    assert crushed[k] and 3 < crushed.sum() < 20

    def area(fuv):
        a, b = fuv[:, 1] - fuv[:, 0], fuv[:, 2] - fuv[:, 0]
        return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])

    # flattened from its fitted shape, the crushed face is a sliver; kept at its pattern shape
    # it is not
    assert area(flatten_pattern(g, x)[0].face_uv)[k] < 0.1 * area(g.face_uv)[k]
    flat, _ = flatten_pattern(g, x, keep=crushed)
    assert np.all(area(flat.face_uv)[crushed] > 0.3 * area(g.face_uv)[crushed])
    far = ~np.isin(f, f[crushed]).any(axis=1)
    assert np.median(np.abs(area(flat.face_uv)[far] / area(intact.face_uv)[far] - 1)) < 0.01
    x[f[k, 0]] = 0.5 * (x[f[k, 1]] + x[f[k, 2]])  # all the way: a line, always kept
    line, _ = flatten_pattern(g, x)
    assert np.isfinite(line.face_uv).all() and area(line.face_uv)[k] > 0.1 * area(g.face_uv)[k]
    from warpgarment.fit.flatten import carried_strain

    strain = carried_strain(g, x, 1.1 * x, power=-1.0)
    np.testing.assert_allclose(strain[k], np.eye(2))
    np.testing.assert_allclose(strain[far], np.broadcast_to(np.eye(2) / 1.1, strain[far].shape),
                               atol=1e-6)


def test_the_crush_barrier_costs_only_crushed_faces_and_pushes_them_open():
    from warpgarment.fit.energies import CRUSH_STRETCH, crush_energy

    # one right triangle in the pattern (edges 0.1 m), laid out in 3D
    rest = torch.tensor([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]], dtype=torch.float64)
    faces = torch.tensor([[0, 1, 2]])
    dm_inv = torch.linalg.inv(torch.tensor([[[0.1, 0.0], [0.0, 0.1]]], dtype=torch.float64))
    scale = torch.tensor([2.0], dtype=torch.float64)

    def energy(x):
        return crush_energy(x, faces, dm_inv, scale)

    assert float(energy(rest)) == 0.0
    # rotated and stretched: no cost (the barrier only sees compression)
    turn = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    assert float(energy(1.3 * rest @ turn.T)) == 0.0
    # squeezed along y to s of its length: sum scale (1 - s^2 / CRUSH_STRETCH^2)^2 below the knee
    for s in (0.9, 0.6, CRUSH_STRETCH):
        assert float(energy(rest * torch.tensor([1.0, s, 1.0]))) < 1e-12
    for s in (0.4, 0.2, 0.0):
        want = 2.0 * (1.0 - s**2 / CRUSH_STRETCH**2) ** 2
        np.testing.assert_allclose(float(energy(rest * torch.tensor([1.0, s, 1.0]))), want,
                                   rtol=1e-6)
    # crushed to a line and to a sliver by shear: the full cost, and the gradient opens it
    line = rest.clone()
    line[2] = torch.tensor([0.05, 1e-4, 0.0])
    x = line.clone().requires_grad_(True)
    e = energy(x)
    e.backward()
    assert float(e) > 1.9 and float(x.grad[2, 1]) < 0.0  # descent moves the corner off the line
    eps = 1e-7
    probe = line.clone()
    probe[2, 1] += eps
    np.testing.assert_allclose(float(x.grad[2, 1]), (float(energy(probe)) - float(e)) / eps,
                               rtol=1e-3)


def test_the_contact_term_draws_only_near_cloth_onto_the_body():
    import trimesh

    import sim
    from warpgarment.fit.energies import CONTACT_BAND, CONTACT_GAP, contact_energy

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))  # flat faces: exact distances
    collider = sim.Collider(box.vertices, box.faces, query_radius=0.05)
    near, far = CONTACT_BAND

    def energy(heights):
        x = torch.tensor([[0.1, 0.5 + h, -0.2] for h in heights], dtype=torch.float64)
        return contact_energy(x, collider), x

    # at or inside the gap, and beyond the band: nothing
    for h in (CONTACT_GAP, 0.5 * CONTACT_GAP, far, 0.04):
        assert float(energy([h])[0]) == 0.0
    # within the band's near part: (d - gap)^2 in cm^2; in its far part, tapered; a mean
    d = 0.5 * near
    np.testing.assert_allclose(float(energy([d])[0]), ((d - CONTACT_GAP) * 100) ** 2, rtol=1e-6)
    d2 = 0.5 * (near + far)
    want = 0.5 * (((d - CONTACT_GAP) * 100) ** 2 + 0.5 * ((d2 - CONTACT_GAP) * 100) ** 2)
    np.testing.assert_allclose(float(energy([d, d2])[0]), want, rtol=1e-6)
    # the gradient pulls the vertex straight down onto the face, as a finite difference says
    e, x = energy([d])
    x = x.clone().requires_grad_(True)
    e = contact_energy(x, collider)
    e.backward()
    g = x.grad[0].numpy()
    assert g[1] > 0.0 and abs(g[0]) < 1e-9 * g[1] and abs(g[2]) < 1e-9 * g[1]
    eps = 1e-6
    np.testing.assert_allclose(g[1], (float(energy([d + eps])[0]) - float(energy([d - eps])[0]))
                               / (2 * eps), rtol=1e-4)


def test_a_settling_at_rest_is_kept_over_one_that_is_not():
    from warpgarment.fit.settle import better

    rest, moving = {"at_rest": True}, {"at_rest": False}
    assert better(rest, 0.5, moving, 0.1) and not better(moving, 0.1, rest, 0.5)
    assert better(rest, 0.1, rest, 0.5) and not better(rest, 0.5, rest, 0.5)
    assert better(moving, 0.1, moving, 0.5)


def test_pattern_stretch_of_a_stretched_sheet():
    from types import SimpleNamespace

    from warpgarment.fit.flatten import pattern_stretch

    n = 6
    u, v = np.meshgrid(np.linspace(0, 0.5, n), np.linspace(0, 0.3, n), indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], 1)
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None]).ravel()
    faces = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)])
    sheet = SimpleNamespace(faces=faces, face_uv=uv[faces])
    # stretched x1.1 along u, shortened x0.9 along v, then turned and bent out of the plane
    x = np.stack([uv[:, 0] * 1.1, uv[:, 1] * 0.9, np.zeros(len(uv))], 1)
    c, s = np.cos(0.7), np.sin(0.7)
    x = x @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T
    np.testing.assert_allclose(pattern_stretch(sheet, x), [1.1, 0.9], rtol=1e-9)


def test_the_correction_score_ranks_the_truth_first(shirts, tiny_table):
    """``mask_score`` (the rule that keeps strain corrections): the true deformed garment scores
    best against its own image, a copy moved 2 cm aside worse."""
    from warpgarment.deform.data import sample_body
    from warpgarment.fit.settle import mask_score
    from warpgarment.synth.sample import read_sample

    s = read_sample(shirts / tiny_table.ids[0])
    obs = Observation(s["normals"], s["mask"], sample_body(s), Camera.from_dict(s["camera"]))
    x = s["positions"].astype(np.float64)
    m = mask_score(obs, s["faces"])
    assert m(x) < 0.05 < m(x + [0.02, 0.0, 0.0])


def test_the_settings_of_each_category_and_a_users_overrides():
    """The category table sets the jackets' visibility (the front surface, both stages), stage
    B's rate, start and contact term, and the skirts' crush barrier; the others run the defaults.
    A user's override is applied after the category's, so it holds for every category; a bad
    name or value is refused naming it."""
    from warpgarment.fit import STAGE_A, STAGE_B, parse_overrides

    jacket = FitSettings.for_category("jacket")
    assert jacket.stage_a.visibility == jacket.stage_b.visibility == "front"
    assert jacket.stage_b.lr == 2e-4 and jacket.stage_a.lr == 1e-4
    assert jacket.stage_b.start == "both"
    assert jacket.stage_b.weights["contact"] > 0 and "contact" not in jacket.stage_a.weights
    assert FitSettings.for_category("skirt").stage_b.weights["crush"] > 0
    for category in ("shirt", "trousers", "dress"):
        plain = FitSettings.for_category(category)
        assert plain == FitSettings() and plain.stage_a is STAGE_A and plain.stage_b is STAGE_B
    assert STAGE_B.visibility == "two_layers" and STAGE_B.start == "finetune"
    # the category's weights come after the defaults' (the order the loss sums them in)
    assert list(FitSettings.for_category("skirt").stage_b.weights) == list(STAGE_B.weights) + [
        "crush"]
    # a user's values hold for every category, jackets and skirts included
    mine = parse_overrides(["stage_b.lr=5e-5", "stage_b.weights.crush=0",
                            "stage_a.visibility=two_layers", "settle.frames=0",
                            "stage_a.iterations=7", "clearance=0"])
    for category in ("jacket", "skirt", "shirt"):
        s = FitSettings.for_category(category, mine)
        assert s.stage_b.lr == 5e-5 and s.stage_b.weights["crush"] == 0.0
        assert s.stage_a.visibility == "two_layers" and s.settle.frames == 0
        assert s.stage_a.iterations == 7 and isinstance(s.stage_a.iterations, int)
        assert s.clearance == 0.0 and s.stage_b.weights["cd"] == STAGE_B.weights["cd"]
    assert FitSettings.for_category("jacket", mine).stage_b.visibility == "front"
    for bad, says in (("stage_b.lr=0", "stage_b.lr"), ("stage_c.lr=1", "stage_c"),
                      ("stage_b.weights.shine=1", "shine"), ("stage_b.weights.cd=-1", "cd"),
                      ("stage_a.iterations=2.5", "stage_a.iterations"),
                      ("stage_b.start=lower", "lower"), ("stage_a.visibility=mask", "mask"),
                      ("settle=3", "settle"), ("clearance=0.2", "clearance"),
                      ("settle.frames=-1", "settle.frames"), ("lr", "NAME=VALUE")):
        with pytest.raises(ValueError, match=says):
            parse_overrides([bad])
