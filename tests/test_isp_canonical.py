"""Any garment cut into its category's canonical ISP panels (warpgarment.isp.canonical)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from warpgarment.geometry import arap, distortion, rigid_fit
from warpgarment.isp import canonical
from warpgarment.isp.data import lattice, nearest_label, occupancy

PATTERNS = Path(__file__).resolve().parents[2] / "shared" / "patterns"


def _square_grid(n=6, size=0.3):
    u, v = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    pts = np.stack([u.ravel(), v.ravel()], 1)
    tri = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            tri += [(a, b, d), (a, d, c)]
    return pts, np.array(tri)


def test_arap_recovers_a_flat_sheet_from_a_distorted_start(rng):
    pts, tri = _square_grid()
    start = pts @ np.array([[1.3, 0.2], [0.0, 0.8]]) + rng.normal(scale=0.005, size=pts.shape)
    flat = arap(tri, pts[tri], start, iterations=200)
    d = distortion(flat[tri], pts[tri])
    assert d["edge_distortion"] < 1e-4 and d["area_distortion"] < 1e-4
    r, t, res = rigid_fit(flat, pts)
    assert res < 1e-4


def test_arap_holds_its_pins_and_bends_the_sheet_only_as_they_ask(rng):
    pts, tri = _square_grid()
    left, right = np.flatnonzero(pts[:, 0] < 1e-9), np.flatnonzero(pts[:, 0] > 0.3 - 1e-9)
    # pins that a rigid motion meets (the sheet moved 5 cm to -u): the sheet stays rigid
    pins = (left, np.zeros(len(left), np.int64), np.full(len(left), -0.05))
    flat = arap(tri, pts[tri], pts, iterations=100, pins=pins)
    assert np.abs(flat[left, 0] + 0.05).max() < 1e-3
    assert distortion(flat[tri], pts[tri])["edge_distortion"] < 1e-3
    # pins no rigid motion meets (the right edge pulled 3 cm outwards): held, the sheet stretched
    pins = (np.r_[left, right], np.zeros(len(left) + len(right), np.int64),
            np.r_[np.zeros(len(left)), np.full(len(right), 0.33)])
    flat = arap(tri, pts[tri], pts, iterations=100, pins=pins)
    assert np.abs(flat[right, 0] - 0.33).max() < 3e-3 and np.abs(flat[left, 0]).max() < 3e-3
    assert 0.02 < distortion(flat[tri], pts[tri])["edge_distortion"] < 0.1


def test_rigid_fit_and_upright():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(20, 2))
    a = 0.4
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    r, t, res = rigid_fit(src, src @ rot.T + [0.1, -0.2])
    assert np.allclose(r, rot) and np.allclose(t, [0.1, -0.2]) and res < 1e-12
    mirrored = src * [-1, 1]
    assert rigid_fit(src, mirrored)[2] > 0.1          # no reflection by default
    r, _, res = rigid_fit(src, mirrored, reflect=True)
    assert np.linalg.det(r) < 0 and res < 1e-12
    line = np.array([[0.3, 0.0], [0.35, 0.5], [0.4, 1.0]])      # leaning to +u
    r, t = canonical.upright(line)
    out = line @ r.T + t
    assert np.allclose(out[:, 0], 0.0, atol=1e-12) and out[2, 1] > out[0, 1]


def _panel_iou(a, b, resolution=240):
    pts = np.concatenate([a.outline, b.outline])
    lo, hi = pts.min(0) - 0.02, pts.max(0) + 0.02
    grid = lattice(np.stack([lo, hi]), resolution)
    ia, ib = occupancy([a], grid), occupancy([b], grid)
    return float((ia & ib).sum() / (ia | ib).sum())


def _label_agreement(cut_panel, own_panel):
    """The fraction (by length) of the cut outline whose label is the own outline's nearest."""
    labels = tuple(sorted(set(own_panel.labels) | set(cut_panel.labels)))
    o = cut_panel.outline
    mid = (o + np.roll(o, -1, axis=0)) / 2
    length = np.linalg.norm(np.roll(o, -1, axis=0) - o, axis=1)
    own = np.array(labels)[nearest_label(mid, [own_panel], labels)]
    return float(length[own == np.array(cut_panel.labels)].sum() / length.sum())


def test_a_split_triangles_pieces_are_never_flat():
    from warpgarment.pattern import triangle_angles

    # a triangle with a neighbour's split point on its edge (index 2, halfway from 1 to 3):
    # the quad's shorter diagonal (1-3) would leave the flat triangle (1, 2, 3)
    uv = np.array([[0.0, 0.0], [1.0, -0.2], [1.0, 0.0], [1.0, 0.2]])
    tris = canonical._fan([0, 1, 2, 3], uv)
    assert sorted(sorted(t) for t in tris) == [[0, 1, 2], [0, 2, 3]]
    # two split points on its edges (1 and 3): every fan from an original corner is flat
    uv = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    tris = np.asarray(canonical._fan([0, 1, 2, 3, 4], uv))
    assert len(tris) == 3 and triangle_angles(uv, tris).max() < 179
    # a plain convex quad: the diagonal whose triangles' largest angle is smaller
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.2, 0.3], [0.0, 0.2]])
    tris = canonical._fan([0, 1, 2, 3], uv)
    other = [(1, 2, 3), (1, 3, 0)] if sorted(tris[0]) == [0, 1, 2] else [(0, 1, 2), (0, 2, 3)]
    assert triangle_angles(uv, np.asarray(tris)).max() < triangle_angles(
        uv, np.asarray(other)).max()
    # each triangle keeps the polygon's orientation
    for t in tris:
        a, b, c = uv[list(t)]
        assert (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0] > 0


@pytest.mark.slow
@pytest.mark.parametrize("category", ["shirt", "skirt", "trousers", "dress", "jacket"])
def test_a_factory_garment_cuts_back_into_its_own_panels(category, anny_rest_body):
    from warpgarment.garment import make_garment

    garment = make_garment(category, anny_rest_body, seed=0, spacing=0.035)
    assert canonical.is_canonical(garment.pattern)
    c = canonical.cut(garment, anny_rest_body)
    assert c.report["split_panels"] == [] and c.report["holes"] == 0
    assert c.panel_names == tuple(p.name for p in garment.pattern.panels)
    for mine, own in zip(c.pattern.panels, garment.pattern.panels):
        assert mine.side == own.side
        assert _panel_iou(mine, own) >= 0.99, mine.name
        assert _label_agreement(mine, own) >= 0.97, mine.name
    assert c.report["edge_distortion"] < 1e-6
    # the cut garment is the same cloth; each face's canonical coordinates are its own
    assert len(c.garment.faces) == len(garment.faces)
    np.testing.assert_allclose(c.face_uv, garment.face_uv, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("gores", [4, 6, 8])
def test_a_gored_skirt_becomes_two_panels_that_drape_alike(gores, anny_rest_body):
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.isp.train import chamfer_x1e3
    from warpgarment.pattern import make_pattern

    pattern = make_pattern("skirt", measure(anny_rest_body), seed=3, panels=gores)
    original = drape(pattern, anny_rest_body, spacing=0.035)
    c = canonical.cut(original, anny_rest_body)
    assert c.panel_names == ("front", "back")
    for p in c.pattern.panels:
        assert set(p.labels) == {"hem", "waist", "side_l", "side_r"}
    assert c.report["area_distortion"] < 0.03 and c.report["edge_distortion"] < 0.02
    assert abs(c.pattern.area / pattern.area - 1) < 0.005
    # the cut mesh is the original surface; the two panels sew and drape to much the same
    assert chamfer_x1e3(c.garment.rest_positions, c.garment.faces, original.rest_positions,
                        original.faces) < 0.05
    again = drape(c.pattern, anny_rest_body, spacing=0.035)
    cd = chamfer_x1e3(again.rest_positions, again.faces, original.rest_positions,
                      original.faces)
    r = c.report
    print(f"{gores} gores: split {r['split_panels']}, area distortion "
          f"{r['area_distortion']:.3f}, edge distortion {r['edge_distortion']:.3f} / "
          f"{r['edge_distortion_p95']:.3f} (p95), rest CD x 10^3 {cd:.3f}")
    assert cd < 0.5   # the goal is 0.1: not reached (docs/ISP.md)


@pytest.mark.slow
def test_a_tee_templates_sleeves_go_to_their_sides(anny_rest_body):
    from warpgarment.garment import drape
    from warpgarment.pattern.grading import spec_pattern
    from warpgarment.pattern.spec import read_spec

    path = PATTERNS / "tee.json"
    if not path.is_file():
        pytest.skip("no shared/patterns")
    garment = drape(spec_pattern(read_spec(path), anny_rest_body)[0], anny_rest_body,
                    spacing=0.035)
    c = canonical.cut(garment, anny_rest_body, "shirt")
    g = c.garment
    front = {g.panel_names[i] for i in np.unique(g.panel_ids[c.panel_ids == 0])}
    back = {g.panel_names[i] for i in np.unique(g.panel_ids[c.panel_ids == 1])}
    assert front == {"front", "lfsleeve", "rfsleeve"} and back == {"back", "lbsleeve",
                                                                   "rbsleeve"}
    want = {"hem", "neck", "side_l", "side_r", "top_l", "top_r", "cuff_l", "cuff_r"}
    for p in c.pattern.panels:
        assert set(p.labels) == want, p.name
        # the body's left (+x) carries the _l labels
        lab = np.array(p.labels)
        assert p.outline[lab == "cuff_l", 0].min() > 0 > p.outline[lab == "cuff_r", 0].max()
    assert c.report["edge_distortion"] < 0.01
    # the canonical pattern sews: every seam label on two panels, of matching runs
    again = drape(c.pattern, anny_rest_body, spacing=0.035)
    assert again.report["largest_seam_gap_before_welding"] < 1e-3


@pytest.mark.slow
def test_a_wide_trousers_templates_inseams_keep_their_leg(anny_rest_body):
    """Drawn at this seed, the template's wide legs hang with their inner edges across x = 0:
    each inseam still takes its leg's hand, one run per panel, the two of equal length."""
    from warpgarment.garment import drape
    from warpgarment.isp.prior import seam_lengths
    from warpgarment.synth.factory import garment_pattern

    path = PATTERNS / "wb_pants_straight.json"
    if not path.is_file():
        pytest.skip("no shared/patterns")
    pattern = garment_pattern("trousers", "template", anny_rest_body, 1, path)
    c = canonical.cut(drape(pattern, anny_rest_body, spacing=0.035), anny_rest_body,
                      "trousers")
    for p in c.pattern.panels:
        runs = [lab for k, lab in enumerate(p.labels) if lab != p.labels[k - 1]]
        assert sorted(runs) == sorted(["hem_l", "hem_r", "inseam_l", "inseam_r", "outseam_l",
                                       "outseam_r", "waist"]), (p.name, runs)
    length = seam_lengths(c.pattern)
    assert length["inseam_l"] == pytest.approx(length["inseam_r"], rel=0.05)
    # its legs hang against each other, but the flattened legs lie apart: the two inseams
    # LEG_GAP apart from LEG_GAP / (2 LEG_SLOPE) under the crotch down to the hems
    for p in c.pattern.panels:
        lab = np.array(p.labels)
        left, right = p.outline[lab == "inseam_l"], p.outline[lab == "inseam_r"]
        crotch = max(left[:, 1].max(), right[:, 1].max())
        low = crotch - canonical.LEG_GAP / (2 * canonical.LEG_SLOPE)
        assert left[left[:, 1] < low, 0].min() >= canonical.LEG_GAP / 2 - 2e-3, p.name
        assert right[right[:, 1] < low, 0].max() <= -canonical.LEG_GAP / 2 + 2e-3, p.name


def _drape_and_cut(category, body, seed, **design):
    """A widened design drawn in two panels, draped with the factory's checks passing, and its
    cut into the front and back canonical panels."""
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import make_pattern
    from warpgarment.synth.factory import check_drape

    pattern = make_pattern(category, measure(body), seed=seed, wide=True, panels=2, **design)
    g = drape(pattern, body, spacing=0.035)
    assert check_drape(g, body) == ""
    c = canonical.cut(g, body)
    assert c.panel_names == ("front", "back")
    return pattern, g, c


@pytest.mark.slow
def test_a_gathered_skirt_drapes_and_is_cut_as_the_factory_cuts_it(anny_rest_body):
    from warpgarment.garment import settle_again, waist_drop, waistband_faces
    from warpgarment.isp.train import chamfer_x1e3
    from warpgarment.synth.factory import check_drape

    pattern, g, c = _drape_and_cut("skirt", anny_rest_body, 3, gather=1.0)
    assert abs(waist_drop(g, anny_rest_body)) < 0.02   # the band holds the gathered cloth up
    # the band panels are the stiff waistband, and only they
    bands = [k for k, name in enumerate(g.panel_names) if name.startswith("wb_")]
    stiff = waistband_faces(pattern, g.face_uv, g.panel_ids)
    assert len(bands) == 2 and np.array_equal(stiff, np.isin(g.panel_ids, bands))
    assert (g.face_stiffness[stiff] > 1).all() and (g.face_stiffness[~stiff] == 1).all()
    # cut into the two canonical panels and settled again, as the factory does: the same drape
    for p in c.pattern.panels:
        assert set(p.labels) == {"hem", "waist", "side_l", "side_r"}
    settled = settle_again(c.garment, anny_rest_body)
    assert check_drape(settled, anny_rest_body) == ""
    assert chamfer_x1e3(settled.rest_positions, settled.faces, g.rest_positions, g.faces) < 0.1


@pytest.mark.slow
def test_a_gathered_dress_is_cut_without_flat_or_wide_triangles(anny_rest_body):
    from warpgarment.garment import settle_again
    from warpgarment.pattern import triangle_angles
    from warpgarment.synth.factory import MAX_DRAPED_ANGLE, check_drape

    # two gores gathered into the bodice: the cut splits them along the sides, and the
    # bodice's triangles across the split waist seam carry the split points on their edges
    _, _, c = _drape_and_cut("dress", anny_rest_body, 0, gather=0.3)
    # no flat triangle (the simulator would refuse it) and none near the factory's limit
    assert triangle_angles(c.garment.rest_positions, c.garment.faces).max() < (
        MAX_DRAPED_ANGLE - 10)
    settled = settle_again(c.garment, anny_rest_body)   # the simulator takes the cut mesh
    assert check_drape(settled, anny_rest_body) == ""
