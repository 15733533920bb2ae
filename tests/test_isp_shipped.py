"""The shipped ISP priors, one a category: the weights and their card, a training code meshed
into a sewn garment with the category's seams, open edges and waistband, and fit_latent giving a
training code's own panels back."""

import numpy as np
import pytest

from warpgarment.isp.prior import ShapePrior


@pytest.mark.slow
def test_shipped_shirt_prior(anny_rest_body):
    from warpgarment.isp.prior import WEIGHTS_DIR

    path = WEIGHTS_DIR / "shirt.safetensors"
    assert path.stat().st_size < 5e6
    prior = ShapePrior.load("shirt")
    assert prior.card["category"] == "shirt" and prior.card["training_command"]
    z = prior.latents[5]
    g = prior.mesh(z)
    g.cloth()  # manifold
    # pushed out of the canonical body, no rest vertex starts inside it
    clear = prior.mesh(z, clear_of=anny_rest_body)
    depth = anny_rest_body.collider(query_radius=0.1).signed_distance(clear.rest_positions)
    assert float(depth.min()) > 0 and np.array_equal(clear.faces, g.faces)
    names = {lab for p in g.pattern.panels for lab in p.labels}
    assert {"side_l", "side_r", "top_l", "top_r", "hem", "neck"} <= names
    assert g.face_stiffness is None  # no waistband on a shirt
    # fitting a code to a training garment's own panels gives those panels back
    occ = prior.panels(z, 128).occupancy
    fitted = prior.panels(prior.fit_latent(occ[0], occ[1], iterations=50), 128).occupancy
    assert (fitted & occ).sum() / (fitted | occ).sum() > 0.97


@pytest.mark.slow
def test_shipped_skirt_prior():
    prior = ShapePrior.load("skirt")
    assert prior.card["category"] == "skirt" and prior.card["training_command"]
    assert len(prior.card["eval"]) >= 1
    g = prior.mesh(prior.latents[7])
    g.cloth()  # manifold
    assert {lab for p in g.pattern.panels for lab in p.labels} == {"hem", "side_l", "side_r",
                                                                  "waist"}
    # a waistband as the factory drapes skirts: the stiff faces are the highest ones
    from warpgarment.garment import WAISTBAND_STIFFNESS

    band = g.face_stiffness == WAISTBAND_STIFFNESS
    assert band.any() and np.all((g.face_stiffness == 1) | band)
    top = g.rest_positions[g.faces].mean(1)[:, 1]
    assert top[band].min() > np.median(top) and g.report["waistband_faces"] == band.sum()
    assert prior.mesh(prior.latents[7], waistband=None).face_stiffness is None


@pytest.mark.slow
def test_shipped_trousers_prior():
    from warpgarment.garment import WAISTBAND_STIFFNESS
    from warpgarment.isp.prior import WEIGHTS_DIR

    assert (WEIGHTS_DIR / "trousers.safetensors").stat().st_size < 5e6
    prior = ShapePrior.load("trousers")
    assert prior.card["category"] == "trousers" and prior.card["training_command"]
    assert prior.card["eval"][0]["panel_iou"] >= 0.97
    z = prior.latents[3]
    g = prior.mesh(z)
    g.cloth()  # manifold
    assert {lab for p in g.pattern.panels for lab in p.labels} >= {
        "waist", "inseam_l", "inseam_r", "outseam_l", "outseam_r", "hem_l", "hem_r"}
    # sewn into two legs: three open edges (the waist and two hems), the waist's the highest
    import trimesh

    mesh = trimesh.Trimesh(g.rest_positions, g.faces, process=False)
    edges = mesh.edges_sorted[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
    loops = trimesh.graph.connected_components(edges)
    assert len(loops) == 3
    heights = sorted(float(g.rest_positions[list(c), 1].mean()) for c in loops)
    assert heights[2] - heights[1] > 0.3  # the hems far below the waist
    band = g.face_stiffness == WAISTBAND_STIFFNESS
    assert band.any() and g.report["waistband_faces"] == band.sum()
    occ = prior.panels(z, 128).occupancy
    fitted = prior.panels(prior.fit_latent(occ[0], occ[1], iterations=50), 128).occupancy
    assert (fitted & occ).sum() / (fitted | occ).sum() > 0.97


@pytest.mark.slow
def test_shipped_dress_prior():
    from warpgarment.isp.prior import WEIGHTS_DIR

    assert (WEIGHTS_DIR / "dress.safetensors").stat().st_size < 5e6
    prior = ShapePrior.load("dress")
    assert prior.card["category"] == "dress" and prior.card["training_command"]
    assert all(e["panel_iou"] >= 0.97 and e["rest_cd_x1e3"] <= 0.2 for e in prior.card["eval"])
    z = prior.latents[5]
    g = prior.mesh(z)
    g.cloth()  # manifold
    assert {"side_l", "side_r", "top_l", "top_r", "hem", "neck"} <= {
        lab for p in g.pattern.panels for lab in p.labels}
    assert g.face_stiffness is None  # a dress has no waistband
    # one tube from the shoulders down: the hem, the neck and two arm openings are its open
    # edges, the hem the lowest, far below the neck
    import trimesh

    mesh = trimesh.Trimesh(g.rest_positions, g.faces, process=False)
    edges = mesh.edges_sorted[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
    loops = trimesh.graph.connected_components(edges)
    assert len(loops) == 4
    heights = sorted(float(g.rest_positions[list(c), 1].mean()) for c in loops)
    assert heights[-1] - heights[0] > 0.6
    occ = prior.panels(z, 128).occupancy
    fitted = prior.panels(prior.fit_latent(occ[0], occ[1], iterations=50), 128).occupancy
    assert (fitted & occ).sum() / (fitted | occ).sum() > 0.97


@pytest.mark.slow
def test_shipped_jacket_prior():
    """The jacket's front is two halves: the prior meshes them open, each centre edge free,
    hanging apart as the training jackets' do."""
    import trimesh

    from warpgarment.isp.prior import WEIGHTS_DIR

    assert (WEIGHTS_DIR / "jacket.safetensors").stat().st_size < 5e6
    prior = ShapePrior.load("jacket")
    assert prior.open_front and prior.card["training_command"]
    assert all(e["panel_iou"] >= 0.97 and e["rest_cd_x1e3"] <= 0.2 for e in prior.card["eval"])
    z = prior.latents[5]
    g = prior.mesh(z)
    g.cloth()  # manifold
    assert g.panel_names == ("front_l", "front_r", "back")
    assert {"opening_l", "opening_r", "side_l", "side_r", "top_l", "top_r"} <= {
        lab for p in g.pattern.panels for lab in p.labels}
    # open edges: the hem, the two openings and the neck make one loop, the cuffs two more
    mesh = trimesh.Trimesh(g.rest_positions, g.faces, process=False)
    edges = mesh.edges_sorted[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
    assert len(trimesh.graph.connected_components(edges)) == 3
    # the two centre edges hang apart below the chest
    x = g.rest_positions
    ends = []
    for k in (0, 1):
        on = np.unique(g.faces[g.panel_ids == k])
        centre = on[np.abs(g.uv[on, 0]) < 0.01]
        low = centre[x[centre, 1] < np.median(x[centre, 1])]
        ends.append(x[low, 0].mean())
    assert abs(ends[0] - ends[1]) > 0.05, ends
    occ = prior.panels(z, 128).occupancy
    fitted = prior.panels(prior.fit_latent(occ[0], occ[1], iterations=50), 128).occupancy
    assert (fitted & occ).sum() / (fitted | occ).sum() > 0.97
