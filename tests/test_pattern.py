"""Sewing patterns, panel meshes, sewing and draping, for every category."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sim
from warpgarment.body.measure import measure
from warpgarment.garment import COARSE_SPACING, _transfer, drape
from warpgarment.io import write_ply
from warpgarment.pattern import (
    CATEGORIES,
    DESIGN_RANGES,
    FREE,
    make_pattern,
    mesh_panel,
    triangle_angles,
)
from warpgarment.sewing import sew, weld


@pytest.fixture(scope="module")
def measurements(anny_rest_body):
    return measure(anny_rest_body)


def _segments_cross(p, q, r, s):
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return orient(p, q, r) * orient(p, q, s) < 0 and orient(r, s, p) * orient(r, s, q) < 0


def check_pattern(pattern):
    labels = {}
    for panel in pattern.panels:
        n = len(panel.outline)
        smallest = 0.002 if panel.name.startswith("wb_") else 0.01  # a band: 3 cm tall
        assert len(panel.labels) == n and panel.area > smallest  # counter-clockwise
        for i in range(n):
            for j in range(i + 2, n):
                if (j + 1) % n == i:
                    continue
                assert not _segments_cross(panel.outline[i], panel.outline[(i + 1) % n],
                                           panel.outline[j], panel.outline[(j + 1) % n]), \
                    f"{pattern.category} {panel.name}: outline crosses itself"
        for label in panel.labels:
            if label not in FREE:
                labels.setdefault(label, set()).add(panel.name)
    assert labels
    if pattern.stitches is None:  # sewn by its labels: each seam's label on two panels
        assert all(len(v) == 2 for v in labels.values())


def check_sewn_mesh(pattern, spacing):
    sewing = sew(pattern, spacing)
    angles = triangle_angles(sewing.points, sewing.faces)
    assert angles.max() < 130.0 and angles.min() > 1.0
    x = np.zeros((len(sewing.points), 3))
    x[:, :2] = sewing.points
    pos, faces, face_uv, uv, seam_edges = weld(sewing, x)
    # the sewn mesh is manifold and consistently oriented (Cloth checks both), with no sliver
    cloth = sim.Cloth.from_pattern(uv, faces, face_uv=face_uv)
    assert cloth.face_count == len(faces) and len(seam_edges) > 0
    return sewing


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_makes_a_sound_pattern(category, measurements):
    for seed in range(3):
        pattern = make_pattern(category, measurements, seed=seed)
        check_pattern(pattern)
        check_sewn_mesh(pattern, 0.03)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_design_in_range_sews(data, measurements):
    category = data.draw(st.sampled_from(CATEGORIES))
    design = {name: data.draw(st.floats(lo, hi)) for name, (lo, hi) in
              DESIGN_RANGES[category].items()}
    pattern = make_pattern(category, measurements, **design)
    check_pattern(pattern)
    check_sewn_mesh(pattern, 0.035)


@pytest.mark.slow
@pytest.mark.parametrize("category", CATEGORIES)
def test_drape_closes_seams_without_penetration(category, anny_rest_body, measurements):
    garment = drape(make_pattern(category, measurements, seed=1), anny_rest_body, spacing=0.035)
    r = garment.report
    assert r["largest_seam_gap_before_welding"] < 1e-3
    assert r["largest_penetration"] < 1e-3
    assert abs(r["area_ratio"] - 1.0) < 0.05
    depth = -anny_rest_body.collider(query_radius=0.05).signed_distance(garment.rest_positions)
    assert float(depth.max()) < 1e-3
    cloth = garment.cloth()  # manifold, consistently oriented
    assert cloth.vertex_count == garment.vertex_count
    assert triangle_angles(garment.face_uv.reshape(-1, 2),
                           np.arange(3 * len(garment.faces)).reshape(-1, 3)).max() < 130
    # it is at rest: the simulator it is animated with moves nothing by 2 mm in 10 frames
    assert _motion_over_frames(garment, anny_rest_body, 10) < 2e-3


def _motion_over_frames(garment, body, frames):
    """Largest vertex motion [m] over ``frames`` frames at 30 fps from rest, the body still."""
    s = sim.Simulator(garment.cloth(), garment.rest_positions, body.collider(query_radius=0.05),
                      dt=1 / 30)
    for _ in range(frames):
        s.step()
    return float(np.linalg.norm(s.x.numpy() - garment.rest_positions, axis=1).max())


@pytest.mark.slow
def test_fine_drape_starts_from_the_coarse_one(anny_rest_body, measurements):
    """A mesh finer than COARSE_SPACING is draped at COARSE_SPACING first and placed from it."""
    pattern = make_pattern("skirt", measurements, seed=2, length=0.45)
    fine = drape(pattern, anny_rest_body, spacing=0.03)
    r = fine.report
    coarse_sewing = sew(pattern, COARSE_SPACING)
    assert r["coarse_vertices"] == len(weld(coarse_sewing, np.zeros((len(coarse_sewing.points),
                                                                       3)))[3])
    assert r["coarse_vertices"] < fine.vertex_count
    assert r["largest_penetration"] < 1e-3 and abs(r["area_ratio"] - 1.0) < 0.05
    assert _motion_over_frames(fine, anny_rest_body, 10) < 2e-3


def test_transfer_reproduces_the_coarse_surface(anny_rest_body, measurements):
    """Placed by pattern coordinates in the coarse triangles, a mesh lies on the coarse surface:
    the coarse mesh itself lands exactly on its draped positions, a finer one within a few mm
    (only its boundary vertices, outside the coarse boundary's chords, are extrapolated)."""
    pattern = make_pattern("skirt", measurements, seed=3)
    coarse = drape(pattern, anny_rest_body, spacing=COARSE_SPACING)
    same = _transfer(coarse, coarse.faces, coarse.face_uv, coarse.panel_ids)
    assert float(np.abs(same - coarse.rest_positions).max()) < 1e-9
    sewing = sew(pattern, 0.02)
    _, faces, face_uv, _, _ = weld(sewing, np.zeros((len(sewing.points), 3)))
    pos = _transfer(coarse, faces, face_uv, sewing.panel_ids)
    surface = sim.Collider(coarse.rest_positions, coarse.faces, query_radius=0.05)
    dist = np.abs(surface.signed_distance(pos).numpy())
    assert float(np.percentile(dist, 99)) < 2e-3 and float(dist.max()) < 1e-2


@pytest.mark.slow
def test_same_seed_same_bytes(tmp_path, anny_rest_body, measurements):
    out = []
    for k in range(2):
        g = drape(make_pattern("skirt", measurements, seed=5), anny_rest_body, spacing=0.04)
        write_ply(tmp_path / f"g{k}.ply", g.rest_positions, g.faces)
        out.append((tmp_path / f"g{k}.ply").read_bytes())
    assert out[0] == out[1]
    other = make_pattern("skirt", measurements, seed=6)
    assert other.design != make_pattern("skirt", measurements, seed=5).design


def test_pattern_input_errors(measurements):
    with pytest.raises(ValueError, match="category 'hat'"):
        make_pattern("hat", measurements)
    with pytest.raises(ValueError, match="unknown parameter"):
        make_pattern("skirt", measurements, sleeve=0.5)
    with pytest.raises(ValueError, match="outside its range"):
        make_pattern("skirt", measurements, flare=3.0)
    with pytest.raises(ValueError, match="spacing"):
        mesh_panel(make_pattern("skirt", measurements).panels[0], 0.0)


def test_seam_sides_of_slightly_different_lengths_are_cut_alike(measurements):
    # a traced outline's two sides of a seam differ by a few mm; each side's own count of
    # pieces may then differ, and both are cut into the larger one
    from warpgarment.pattern.mesh import segment_pieces

    pattern = make_pattern("skirt", measurements, seed=1)
    spacing = 0.035
    back = next(p for p in pattern.panels if p.side < 0)
    n = len(back.outline)
    i = next(k for k, lab in enumerate(back.labels) if lab not in FREE)
    a, b = back.outline[i], back.outline[(i + 1) % n]
    before = segment_pieces(a, b, spacing)
    # move the segment's end out along it until its own count grows by one
    d = (b - a) / np.linalg.norm(b - a)
    grown = b + d * (before * spacing - np.linalg.norm(b - a) + 1e-3)
    outline = back.outline.copy()
    outline[(i + 1) % n] = grown
    assert segment_pieces(a, grown, spacing) == before + 1
    panels = tuple(replace(p, outline=outline) if p is back else p for p in pattern.panels)
    sewing = sew(replace(pattern, panels=panels), spacing)
    # every seam pair joins one front and one back vertex; the longer count on both sides
    assert len(sewing.seams) == len(sew(pattern, spacing).seams) + 1
    side = np.array([p.side for p in panels])[sewing.vertex_panels]
    assert np.all(side[sewing.seams[:, 0]] != side[sewing.seams[:, 1]])


def test_seam_labels_are_the_stitches_of_a_front_view_pattern(measurements):
    from warpgarment.pattern.pattern import label_stitches

    skirt = make_pattern("skirt", measurements, seed=4)
    assert skirt.front_view and skirt.stitches is None
    seams = skirt.seams()
    # each seam segment of the front is sewn once, to the back, the two running along
    sewn = [i for i, lab in enumerate(skirt.panels[0].labels) if lab not in FREE]
    assert sorted(stitch.a[1] for stitch in seams) == sewn
    assert all(stitch.along and stitch.a[0] == 0 and stitch.b[0][0] == 1 for stitch in seams)
    for stitch in seams:
        assert skirt.panels[0].labels[stitch.a[1]] == \
            skirt.panels[1].labels[stitch.b[0][1]]
    # a closed jacket's front halves lie on one side: sewn against each other
    jacket = make_pattern("jacket", measurements, seed=3, wide=True, closed=1.0, length=0.3)
    centre = [stitch for stitch in jacket.seams()
              if jacket.panels[stitch.a[0]].labels[stitch.a[1]] == "centre_front"]
    assert len(centre) == 1 and not centre[0].along
    assert {centre[0].a[0], centre[0].b[0][0]} == {0, 1}
    # sewn the wrong way round (along, as a front to a back), the halves' faces would be
    # flipped against each other along the seam: refused as such, not handed to the simulator
    wrong = tuple(replace(stitch, along=True) if stitch == centre[0] else stitch
                  for stitch in jacket.seams())
    with pytest.raises(ValueError, match="not consistently oriented"):
        sew(replace(jacket, stitches=wrong), 0.035)
    # a pattern with stitches of its own keeps them
    gored = make_pattern("skirt", measurements, seed=4, panels=4)
    assert not gored.front_view and gored.seams() is gored.stitches
    # a seam label on one panel only is a design error, named
    front = skirt.panels[0]
    lonely = replace(front, labels=tuple("lonely" if lab == "side_l" else lab
                                         for lab in front.labels))
    with pytest.raises(ValueError, match="seam 'lonely' is on 1 panels"):
        label_stitches("skirt", (lonely, skirt.panels[1]))


@pytest.mark.parametrize("category", CATEGORIES)
def test_widened_designs_sew(category, measurements):
    from warpgarment.pattern.designs import WIDE_RANGES

    for seed in range(6):
        pattern = make_pattern(category, measurements, seed=seed, wide=True)
        assert set(pattern.design) == set(WIDE_RANGES[category])
        check_pattern(pattern)
        check_sewn_mesh(pattern, 0.035)
    # the standard ranges draw what they always drew: no widened parameter appears
    assert set(make_pattern(category, measurements, seed=3).design) == set(
        DESIGN_RANGES[category])


def test_flared_trouser_legs(measurements):
    from warpgarment.pattern.designs import LEG_FLARE

    plain = make_pattern("trousers", measurements, wide=True, leg=1.0, width=0.05, flare=0.0)
    flared = make_pattern("trousers", measurements, wide=True, leg=1.0, width=0.05, flare=1.0)
    # no flare is the straight leg the standard ranges draw
    standard = make_pattern("trousers", measurements, leg=1.0, width=0.05,
                            ease=plain.design["ease"], waistline=plain.design["waistline"])
    assert np.array_equal(plain.panels[0].outline, standard.panels[0].outline)

    def leg_at(panel, y):
        """The +x leg's inseam and outseam x at height y."""
        pts, xs = panel.outline, []
        for a, b in zip(pts, np.roll(pts, -1, axis=0)):
            if (a[1] - y) * (b[1] - y) <= 0 and a[1] != b[1]:
                xs.append(a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]))
        xs = sorted(x for x in xs if x > 0)
        return np.array([xs[0], xs[-1]])

    hem_y = plain.panels[0].outline[:, 1].min()
    # down to the knee the flared leg is the straight one; its hem reaches out LEG_FLARE on
    # each side (the inner corner no nearer than 2 cm to the centre)
    for y in ((measurements.knee_y + measurements.crotch_y) / 2, measurements.knee_y):
        assert leg_at(flared.panels[0], y) == pytest.approx(leg_at(plain.panels[0], y))
    inner, outer = leg_at(plain.panels[0], hem_y + 1e-6)
    assert leg_at(flared.panels[0], hem_y + 1e-6) == pytest.approx(
        [max(inner - LEG_FLARE, 0.02), outer + LEG_FLARE], abs=1e-4)
    check_pattern(flared)
    check_sewn_mesh(flared, 0.035)
    # shorts end above the knee: nothing to flare
    shorts = make_pattern("trousers", measurements, wide=True, leg=0.3, flare=1.0)
    assert len(shorts.panels[0].outline) == len(plain.panels[0].outline)


def test_high_low_and_slanted_hems(measurements):
    plain = make_pattern("skirt", measurements, length=0.6)
    hilo = make_pattern("skirt", measurements, length=0.6, hilo=0.2)
    slant = make_pattern("skirt", measurements, length=0.6, slant=0.16)
    hem_y = plain.panels[0].outline[:, 1].min()

    def hem_at(panel, x):
        """The hem's height at x: its segments' ends, in order of x."""
        k = np.flatnonzero(np.array(panel.labels) == "hem")
        pts = panel.outline[np.unique(np.concatenate([k, (k + 1) % len(panel.outline)]))]
        pts = pts[np.argsort(pts[:, 0])]
        return float(np.interp(x, pts[:, 0], pts[:, 1]))

    front, back = hilo.panels
    assert hem_at(front, 0.0) == pytest.approx(hem_y + 0.1)
    assert hem_at(back, 0.0) == pytest.approx(hem_y - 0.1)
    edge = front.outline[:, 0].max()   # the hem's +x end: the widest point
    assert hem_at(front, edge) == pytest.approx(hem_at(back, edge))   # the side seams meet
    f = slant.panels[0]
    assert hem_at(f, edge) - hem_at(f, -edge) == pytest.approx(0.16)
    # a short skirt's shaping is scaled down to keep its hem 5 cm below the hips
    short = make_pattern("skirt", measurements, length=0.3, hilo=0.25, slant=0.2)
    for p in short.panels:
        k = np.flatnonzero(np.array(p.labels) == "hem")
        hem = p.outline[np.concatenate([k, (k + 1) % len(p.outline)])]
        assert hem[:, 1].max() <= measurements.hip_y - 0.09 + 1e-9
    with pytest.raises(ValueError, match="outside its range"):
        make_pattern("skirt", measurements, hilo=0.5)


def _hem_points(panel):
    """The hem's vertices of a panel, in order of x."""
    k = np.flatnonzero(np.array(panel.labels) == "hem")
    pts = panel.outline[np.unique(np.concatenate([k, (k + 1) % len(panel.outline)]))]
    return pts[np.argsort(pts[:, 0])]


def test_handkerchief_hems(measurements):
    plain = make_pattern("skirt", measurements, length=0.6, flare=0.8)
    hanky = make_pattern("skirt", measurements, length=0.6, flare=0.8, hanky=0.15)
    hem_y = _hem_points(plain.panels[0])[:, 1].min()
    for panel in hanky.panels:
        hem = _hem_points(panel)
        edge = hem[:, 0].max()
        # points at the centre and the sides at the skirt's length, the hem 15 cm higher halfway
        for x, y in ((0.0, hem_y), (edge, hem_y), (-edge, hem_y), (edge / 2, hem_y + 0.15),
                     (-edge / 2, hem_y + 0.15)):
            assert np.interp(x, hem[:, 0], hem[:, 1]) == pytest.approx(y)
    check_pattern(hanky)
    check_sewn_mesh(hanky, 0.035)
    # gored: a point at each gore's middle, the seams' ends higher; the stitches still join
    # side to side
    for count in (4, 8):
        gored = make_pattern("skirt", measurements, panels=count, length=0.6, flare=0.8,
                             hanky=0.15)
        gore = gored.panels[0]
        hem = _hem_points(gore)
        half = hem[:, 0].max()
        assert len(hem) == 3 and hem[1, 0] == pytest.approx(0.0)
        assert hem[0, 1] - hem[1, 1] == pytest.approx(min(0.15, half))
        labels = np.array(gore.labels)
        for s in gored.stitches:
            (a, ea), ((b, eb),) = s.a, s.b
            assert gored.panels[a].labels[ea] == gored.panels[b].labels[eb]
            assert gored.panels[a].labels[ea].startswith("seam_")
        assert (labels == "hem").sum() == 2
        check_pattern(gored)
        check_sewn_mesh(gored, 0.035)


def test_v_necklines(measurements):
    for category in ("shirt", "dress"):
        round_ = make_pattern(category, measurements, wide=True, neckline=0.15, vee=0.0)
        vee = make_pattern(category, measurements, wide=True, neckline=0.15, vee=1.0)
        front_r, front_v = round_.panels[0], vee.panels[0]
        neck_r = front_r.outline[np.array(front_r.labels) == "neck"]
        neck_v = front_v.outline[np.array(front_v.labels) == "neck"]
        # the same depth and width; a V lies on the straight line from the neck point down
        assert neck_v[:, 1].min() == pytest.approx(neck_r[:, 1].min())
        inner = neck_v[(neck_v[:, 0] > 0.0) & (neck_v[:, 0] < neck_v[:, 0].max())]
        top = neck_v[np.argmax(neck_v[:, 0])]
        bottom = neck_v[np.argmin(neck_v[:, 1])]
        slope = (top[1] - bottom[1]) / top[0]
        assert inner[:, 1] == pytest.approx(bottom[1] + slope * inner[:, 0])
        between = neck_r[(neck_r[:, 0] > 0) & (neck_r[:, 0] < top[0])]
        assert np.all(between[:, 1] < bottom[1] + slope * between[:, 0])  # the round one: lower
        check_pattern(vee)
        check_sewn_mesh(vee, 0.035)


def _sleeve_points(panel):
    """The front panel's +x armpit, cuff bottom and cuff top."""
    o = panel.outline
    cuff = np.flatnonzero(np.array(panel.labels) == "cuff_l")[0]
    return o[cuff - 1], o[cuff], o[cuff + 1]


@pytest.mark.parametrize("sleeve", [0.3, 1.0])
def test_loose_close_and_belled_sleeves(sleeve, measurements):
    base = dict(sleeve=sleeve, length=0.3, ease=0.1, neckline=0.08, sleeve_room=0.0, bell=0.0)

    def front(**extra):   # (a design not given is the middle of its range)
        pattern = make_pattern("shirt", measurements, wide=True, **{**base, **extra})
        check_pattern(pattern)
        check_sewn_mesh(pattern, 0.035)
        return pattern.panels[0]

    arm = np.asarray(measurements.arm_direction)
    up = np.array([-arm[1], arm[0]]) * np.sign(arm[0])   # the arm's upward normal
    armpit, cuff, top = _sleeve_points(front())
    width = float(np.dot(top - cuff, up))
    for room in (-0.02, 0.05):   # the underarm line moves parallel, by room
        a, c, t = _sleeve_points(front(sleeve_room=room))
        assert float(np.dot(c - a, up)) == pytest.approx(float(np.dot(cuff - armpit, up)))
        assert float(np.dot(t - c, up)) == pytest.approx(width + room)
        assert (a[1] < armpit[1]) == (room > 0)   # a looser sleeve: a lower armhole
    a, c, t = _sleeve_points(front(bell=0.25))   # belled: the cuff wider by slope x reach
    assert a == pytest.approx(armpit)
    assert float(np.dot(t - c, up)) == pytest.approx(width + 0.25 * float(np.dot(c - a, arm)))
    # a crop top's loose belled sleeve that would pass its hem less than 4 cm farther out
    # takes half its room and bell
    crop = dict(base, sleeve=0.8, length=0.05, ease=0.06, neckline=0.04)
    loose = front(**{**crop, "sleeve_room": 0.06, "bell": 0.15})
    half = front(**{**crop, "sleeve_room": 0.03, "bell": 0.075})
    assert loose.outline == pytest.approx(half.outline)
    assert not np.allclose(loose.outline, front(**crop).outline)
    a, c, _ = _sleeve_points(loose)
    hem_side = loose.outline[1]
    assert c[1] < hem_side[1] < a[1]   # the underarm line passes the hem's height
    x_at_hem = a[0] + (a[1] - hem_side[1]) / (a[1] - c[1]) * (c[0] - a[0])
    assert x_at_hem >= hem_side[0] + 0.04


def test_occasional_features_leave_the_other_draws(measurements):
    from warpgarment.pattern.designs import LATE_SHARES, WIDE_RANGES, WIDE_SHARES

    for category in WIDE_RANGES:
        shares, late = WIDE_SHARES.get(category, {}), LATE_SHARES.get(category, {})
        if not shares and not late:
            continue
        kept = {name: 0 for name in (*shares, *late)}
        for seed in range(40):
            d = make_pattern(category, measurements, seed=seed, wide=True).design
            # the stream: every range but the late ones, the shares, then each late value and
            # its share
            rng = np.random.default_rng(seed)
            drawn = {name: rng.uniform(lo, hi) for name, (lo, hi) in WIDE_RANGES[category].items()
                     if name not in late}
            keep = {name: rng.uniform() < share for name, share in shares.items()}
            for name, share in late.items():
                lo, hi = WIDE_RANGES[category][name]
                drawn[name] = rng.uniform(lo, hi)
                keep[name] = rng.uniform() < share
            assert set(d) == set(drawn)
            for name, value in drawn.items():   # every range drawn as before
                assert d[name] == pytest.approx(value if keep.get(name, True) else 0.0)
            for name in kept:
                kept[name] += d[name] != 0.0
        for name, share in {**shares, **late}.items():   # 40 draws: within three deviations
            assert abs(kept[name] / 40 - share) < 3 * np.sqrt(share * (1 - share) / 40)


@pytest.mark.parametrize("panels", [2, 6])
def test_a_gathered_waist_sews_a_longer_top_into_a_band(panels, measurements):
    from warpgarment.pattern.pattern import WAISTBAND_WIDTH

    gather = 0.8
    plain = make_pattern("skirt", measurements, seed=2, wide=True, panels=panels, gather=0.0)
    gathered = make_pattern("skirt", measurements, seed=2, wide=True, panels=panels,
                            gather=gather)
    # no gather: no band panel, the band is the skirt's top strip as in the standard ranges
    assert not any(p.name.startswith("wb_") for p in plain.panels)
    skirts = [p for p in gathered.panels if not p.name.startswith("wb_")]
    bands = [p for p in gathered.panels if p.name.startswith("wb_")]
    assert len(bands) == len(skirts) == panels
    top = max(p.outline[:, 1].max() for p in plain.panels)
    for band in bands:   # the band's top is the waist edge where the plain skirt's top is
        assert band.outline[:, 1].max() == pytest.approx(top)
        assert np.ptp(band.outline[:, 1]) == pytest.approx(WAISTBAND_WIDTH)
    # the skirts' top edges, sewn to the bands' bottoms, are 1 + gather times as long
    seams = gathered.seams()

    def length(k, e):
        o = gathered.panels[k].outline
        return float(np.linalg.norm(o[(e + 1) % len(o)] - o[e]))

    names = [p.name for p in gathered.panels]
    into = [st for st in seams if names[st.b[0][0]].startswith("wb_")
            and not names[st.a[0]].startswith("wb_")]
    assert len(into) == (2 * panels if panels == 2 else panels)  # two segments a front-view top
    skirt_top = sum(length(*st.a) for st in into)
    band_bottom = sum(length(*st.b[0]) for st in into)
    assert skirt_top / band_bottom == pytest.approx(1 + gather)
    # the hem is the plain skirt's: the same length and shape below the hips
    for a, b in zip(skirts, (p for p in plain.panels)):
        assert a.outline[:, 1].min() == pytest.approx(b.outline[:, 1].min())
    check_pattern(gathered)
    sewing = check_sewn_mesh(gathered, 0.035)
    # welded, the bands and the skirt are one piece of cloth
    _, faces, _, _, _ = weld(sewing, np.zeros((len(sewing.points), 3)))
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    graph = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(faces.max() + 1,) * 2)
    assert connected_components(graph, directed=False)[0] == 1


@pytest.mark.parametrize("panels", [2, 6])
def test_a_gathered_dress_sews_longer_gore_tops_to_its_bodice(panels, measurements):
    gather = 0.6
    plain = make_pattern("dress", measurements, seed=4, wide=True, panels=6, gather=0.0)
    gathered = make_pattern("dress", measurements, seed=4, wide=True, panels=panels,
                            gather=gather)
    # a bodice and gores (a two-panel dress too, in two gores)
    names = [p.name for p in gathered.panels]
    assert names == ["front", "back"] + [f"gore_{k}" for k in range(panels)]
    # the gores' tops, sewn to the bodice's waist, are 1 + gather times as long
    waist = [st for st in gathered.seams() if names[st.a[0]] in ("front", "back")
             and names[st.b[0][0]].startswith("gore_")]

    def length(k, e):
        o = gathered.panels[k].outline
        return float(np.linalg.norm(o[(e + 1) % len(o)] - o[e]))

    bodice = sum(length(*st.a) for st in waist)
    gores = sum(length(*st.b[0]) for st in waist)
    assert gores / bodice == pytest.approx(1 + gather)
    # the bodice is the plain dress's (its waist cut where other gores meet it), the hem at
    # the same height
    for a, b in zip(gathered.panels[:2], plain.panels[:2]):
        assert a.area == pytest.approx(b.area)
        y = measurements.waist_y + 1e-9
        np.testing.assert_allclose(a.outline[a.outline[:, 1] > y], b.outline[b.outline[:, 1] > y])
    assert min(p.outline[:, 1].min() for p in gathered.panels) == pytest.approx(
        min(p.outline[:, 1].min() for p in plain.panels))
    check_pattern(gathered)
    check_sewn_mesh(gathered, 0.035)


def test_closed_jackets(measurements):
    from warpgarment.pattern.designs import OPENING_MIN

    open_ = make_pattern("jacket", measurements, wide=True, length=0.3, closed=0.0)
    standard = make_pattern("jacket", measurements, length=0.3, ease=open_.design["ease"],
                            sleeve=open_.design["sleeve"], neckline=open_.design["neckline"])
    assert [p.labels for p in open_.panels] == [p.labels for p in standard.panels]
    for closed, labels in ((0.5, {"opening_l", "opening_r", "centre_front"}),
                           (1.0, {"centre_front"}), (0.02, {"opening_l", "opening_r",
                                                            "centre_front"})):
        pattern = make_pattern("jacket", measurements, wide=True, length=0.3, closed=closed)
        halves = pattern.panels[:2]
        assert {lab for p in halves for lab in p.labels if lab in labels | {"opening_l",
                                                                          "opening_r"}} == labels
        for p in halves:   # the sewn piece runs up from the hem along the centre
            k = p.labels.index("centre_front")
            a, b = p.outline[k], p.outline[(k + 1) % len(p.outline)]
            assert abs(a[0]) < 1e-12 and abs(b[0]) < 1e-12
            length = abs(a[1] - b[1])
            hem_y = p.outline[:, 1].min()
            assert min(a[1], b[1]) == pytest.approx(hem_y)
            opening = p.outline[p.outline[:, 0] == 0.0][:, 1].max() - hem_y
            expected = opening if closed == 1.0 else max(closed * opening, OPENING_MIN)
            assert length == pytest.approx(expected)
        # the halves' centre edges are sewn point to point (they traverse it in opposite
        # directions), and the sewn mesh is sound
        sewing = check_sewn_mesh(pattern, 0.035)
        side = np.array([p.side for p in pattern.panels])[sewing.vertex_panels]
        front = (side[sewing.seams[:, 0]] == 1) & (side[sewing.seams[:, 1]] == 1)
        assert front.sum() >= 3
        pairs = sewing.seams[front]
        np.testing.assert_allclose(sewing.points[pairs[:, 0]], sewing.points[pairs[:, 1]],
                                   atol=1e-9)
