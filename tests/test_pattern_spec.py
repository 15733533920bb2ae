"""The JSON sewing-pattern specification of the public datasets: reading, checks, parameters,
export. Small specifications written here; the shared templates where the folder exists."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from warpgarment.garment import hem_evenness, hem_opening
from warpgarment.pattern.spec import STITCH_MAX_RATIO, SpecError, read_spec
from warpgarment.pattern.spec_edges import euler_xyz
from warpgarment.pattern.spec_write import to_spec

SHARED = Path(__file__).resolve().parents[2] / "shared" / "patterns"
TEMPLATES = sorted(SHARED.glob("*.json")) if SHARED.is_dir() else []


def square_skirt(curve=None, units=100.0, coords="relative"):
    """Two 60 x 50 cm panels (front at z = +15 cm, back at -15 cm turned 180 degrees) stitched
    at both sides; the front's top edge optionally curved."""
    top = {"endpoints": [2, 3]}
    if curve is not None:
        top["curvature"] = curve
    front = {"vertices": [[-30, -50], [30, -50], [30, 0], [-30, 0]],
             "edges": [{"endpoints": [0, 1]}, {"endpoints": [1, 2]}, top,
                       {"endpoints": [3, 0]}],
             "translation": [0, 100, 15], "rotation": [0, 0, 0]}
    back = json.loads(json.dumps(front))
    back["edges"][2] = {"endpoints": [2, 3]}
    back["translation"], back["rotation"] = [0, 100, -15], [0, 180, 0]
    stitches = [[{"panel": "front", "edge": 1}, {"panel": "back", "edge": 3}],
                [{"panel": "front", "edge": 3}, {"panel": "back", "edge": 1}]]
    return {"pattern": {"panels": {"front": front, "back": back}, "stitches": stitches},
            "properties": {"units_in_meter": units, "curvature_coords": coords},
            "parameters": {"length": {"type": "length", "value": 1, "range": [0.5, 1.5],
                                      "influence": [{"panel": p, "edge_list": [
                                          {"id": 1, "direction": "end"},
                                          {"id": 3, "direction": "start"}]}
                                          for p in ("front", "back")]},
                           "bulge": {"type": "curve", "value": 1, "range": [0.0, 2.0],
                                     "influence": [{"panel": "front", "edge_list": [2]}]}},
            "parameter_order": ["length", "bulge"]}


def test_lengths_outline_and_placement_in_metres():
    s = read_spec(square_skirt())
    assert s.edge_length("front", 0) == pytest.approx(0.6)
    assert s.edge_length("front", 1) == pytest.approx(0.5)
    assert s.area == pytest.approx(2 * 0.3, rel=1e-6)
    pts, owner = s.outline("front", 0.04)
    steps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    assert steps.max() <= 0.04 + 1e-9 and set(owner) == {0, 1, 2, 3}
    for corner in ([-0.3, -0.5], [0.3, -0.5], [0.3, 0.0], [-0.3, 0.0]):
        assert np.linalg.norm(pts - corner, axis=1).min() < 1e-9
    rot, t = s.placement("back")
    np.testing.assert_allclose(t, [0, 1.0, -0.15])
    np.testing.assert_allclose(rot @ [1, 0, 0], [-1, 0, 0], atol=1e-12)  # turned about Y
    np.testing.assert_allclose(euler_xyz([90, 0, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_curved_edge_relative_and_absolute_control_agree():
    # relative (0.5, 0.2) on the 60 cm top edge from (30, 0) to (-30, 0): perp of (-60, 0) is
    # (0, -60), so the control point is at (0, -12) and the curve's middle at (0, -6)
    rel = read_spec(square_skirt(curve=[0.5, 0.2]))
    mid = rel.edge_points("front", 2, samples=65)[32]  # t = 1/2
    np.testing.assert_allclose(mid, [0.0, -6.0], atol=1e-9)
    absolute = read_spec(square_skirt(curve=[0.0, -12.0], coords="absolute"))
    assert absolute.panels["front"].edges[2].control == pytest.approx((0.5, 0.2))
    # a parabolic arc's length, against its closed form
    a, h = 0.3, 0.06
    exact = math.sqrt(a ** 2 + 4 * h ** 2) + a ** 2 / (2 * h) * math.asinh(2 * h / a)
    assert rel.edge_length("front", 2) == pytest.approx(exact, rel=1e-3)
    assert rel.to_dict()["pattern"]["panels"]["front"]["edges"][2]["curvature"] == [0.5, 0.2]


def test_parameters_and_seeds_keep_stitches_matched():
    s = read_spec(square_skirt(curve=[0.5, 0.2]))
    longer = s.with_values({"length": 1.2})
    for panel in ("front", "back"):
        assert longer.edge_length(panel, 1) == pytest.approx(0.6)
        assert longer.edge_length(panel, 0) == pytest.approx(0.6)
    # the ends moved are the top ones ("end" of the rising edge 1, "start" of the falling 3)
    np.testing.assert_allclose(longer.panels["front"].vertices[:2], s.panels["front"].vertices[:2])
    flatter = s.with_values({"bulge": 0.5})
    assert flatter.panels["front"].edges[2].control == pytest.approx((0.5, 0.1))
    assert s.with_values({"length": 1.0}).to_dict() == s.to_dict()
    again = read_spec(longer.to_dict())
    np.testing.assert_allclose(again.panels["front"].vertices, longer.panels["front"].vertices)
    assert again.parameters["length"]["value"] == 1.2
    a, b = s.varied(3), s.varied(3)
    assert a.to_dict() == b.to_dict() and a.to_dict() != s.varied(4).to_dict()
    value = a.parameters["length"]["value"]
    assert 0.5 <= value <= 1.5
    assert a.edge_length("front", 1) == pytest.approx(0.5 * value)
    with pytest.raises(SpecError, match="no parameter 'width'"):
        s.with_values({"width": 2})


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["pattern"]["panels"]["front"].pop("edges"), "panel 'front': missing key 'edges'"),
    (lambda d: d["pattern"]["stitches"][0][1].update(panel="sleeve"),
     "stitch 0: no panel 'sleeve'"),
    (lambda d: d["pattern"]["stitches"][1][0].update(edge=7),
     "stitch 1: panel 'front' has no edge 7"),
    (lambda d: d["pattern"]["panels"]["back"]["vertices"].__setitem__(2, [float("nan"), 0]),
     "panel 'back' vertices: not finite"),
    (lambda d: d["pattern"]["panels"]["front"]["edges"].__setitem__(
        1, {"endpoints": [1, 1]}), "panel 'front' edge 1: zero length"),
    (lambda d: d["pattern"]["panels"]["front"]["vertices"].__setitem__(2, [-40, -20]),
     "panel 'front': its outline crosses itself"),
    (lambda d: d["pattern"]["panels"]["front"]["edges"].__setitem__(
        2, {"endpoints": [2, 0]}), "panel 'front' edge 2: ends at vertex 0"),
    (lambda d: d["pattern"]["panels"]["back"]["vertices"].__setitem__(2, [30, 250]),
     f"more than x{STITCH_MAX_RATIO:g} apart"),
    (lambda d: d.pop("pattern"), "missing key 'pattern'"),
])
def test_bad_specifications_name_the_panel_and_the_problem(edit, message):
    d = square_skirt()
    edit(d)
    with pytest.raises(SpecError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_spec(d, source="skirt.json")


def test_unreadable_files(tmp_path):
    with pytest.raises(SpecError, match="no such file"):
        read_spec(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(SpecError, match=f"{bad}: not JSON"):
        read_spec(bad)


@pytest.mark.skipif(not TEMPLATES, reason="the shared pattern templates are not here")
@pytest.mark.parametrize("path", TEMPLATES, ids=lambda p: p.stem)
def test_shared_templates_read_and_vary_within_their_ranges(path):
    s = read_spec(path)
    assert len(s.panels) >= 2 and s.stitches and 0.2 < s.area < 3.0
    for seed in range(3):
        v = s.varied(seed)  # checked: closed loops, no crossing, stitches within the ratio
        for name, par in v.parameters.items():
            lo, hi = np.asarray(par["range"], float).T if np.ndim(par["range"][0]) else \
                par["range"]
            assert np.all(np.asarray(lo) <= np.asarray(par["value"])) and \
                np.all(np.asarray(par["value"]) <= np.asarray(hi)), name
        # stitched sides that match in the template still match
        for refs in s.stitches:
            before = [s.edge_length(p, e) for p, e in refs]
            after = [v.edge_length(p, e) for p, e in refs]
            if max(before) / min(before) < 1.001:
                assert max(after) / min(after) < 1.01, refs
    round_trip = read_spec(s.to_dict())
    for name in s.panels:
        np.testing.assert_allclose(round_trip.outline(name, 0.01)[0], s.outline(name, 0.01)[0])


# --- sewing and draping specifications ------------------------------------------------------
def tube_skirt():
    """A front and a back trapezoid (36 cm wide at the top, 60 at the hem, 55 cm long) placed
    at the templates' waist, stitched at both sides, with a curved hem."""
    front = {"vertices": [[-30, -55], [30, -55], [18, 0], [-18, 0]],
             "edges": [{"endpoints": [0, 1], "curvature": [0.5, -0.08]},
                       {"endpoints": [1, 2]}, {"endpoints": [2, 3]}, {"endpoints": [3, 0]}],
             "translation": [0, -5, 17], "rotation": [0, 0, 0]}
    back = json.loads(json.dumps(front))
    back["translation"], back["rotation"] = [0, -5, -15], [0, 180, 0]
    stitches = [[{"panel": "front", "edge": 1}, {"panel": "back", "edge": 3}],
                [{"panel": "front", "edge": 3}, {"panel": "back", "edge": 1}]]
    return {"pattern": {"panels": {"front": front, "back": back}, "stitches": stitches},
            "properties": {"units_in_meter": 100}}


def assert_drape_checks(g, body, *, drop_cm=None):
    from warpgarment.garment import waist_drop
    from warpgarment.pattern.mesh import triangle_angles

    r = g.report
    g.cloth()  # manifold and consistently oriented, or it raises
    assert r["largest_seam_gap_before_welding"] < 1e-3
    assert r["largest_penetration"] < 1e-3
    assert abs(r["area_ratio"] - 1) < 0.05
    assert triangle_angles(g.face_uv.reshape(-1, 2),
                           np.arange(3 * len(g.faces)).reshape(-1, 3)).max() <= 130.0
    assert r["settle_motion_last_10_frames_m"] < 2e-3
    if drop_cm is not None:
        assert abs(waist_drop(g, body)) < drop_cm / 100


@pytest.fixture(scope="module")
def anny():
    from warpgarment.body import body_model

    return body_model().body()


def test_a_specification_sews_and_drapes_at_the_waist(anny):
    from warpgarment.garment import drape

    pattern = read_spec(tube_skirt(), source="tube.json").to_pattern()
    assert pattern.category == "garment" and len(pattern.stitches) == 2
    assert [len(c) for c in pattern.panels[0].curves] == [65, 2, 2, 2]
    assert pattern.panels[1].side == 1  # counter-clockwise, facing backwards by its rotation
    pattern = read_spec(tube_skirt(), source="tube_skirt.json").to_pattern()
    assert pattern.category == "skirt"
    g = drape(pattern, anny, spacing=0.05)
    assert g.report["waistband_faces"] > 0  # a skirt: a stiff strip along its top edge
    assert_drape_checks(g, anny, drop_cm=6.0)  # 72 cm at the top: 4 cm below the 67 cm waist
    # the two panels were closed into one tube: no open edge at the sides
    edges = np.sort(np.concatenate([g.faces[:, [0, 1]], g.faces[:, [1, 2]],
                                    g.faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = len(counts[counts == 1])
    hem_and_top = 2 * (np.ceil(0.6 * 1.0 / 0.05) + np.ceil(0.36 / 0.05))
    assert boundary <= hem_and_top + 4


def test_own_patterns_round_trip_through_the_specification(anny):
    """Export, read back, drape: the same garment (an own pattern's front and back panels come
    back with the same outlines, stitches and placement)."""
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import make_pattern

    own = make_pattern("skirt", measure(anny), seed=3)
    spec = json.loads(json.dumps(to_spec(own)))
    assert len(spec["pattern"]["stitches"]) == 4
    back = read_spec(spec).to_pattern(category="skirt")
    a, b = drape(own, anny, spacing=0.05), drape(back, anny, spacing=0.05)
    assert a.faces.shape == b.faces.shape
    assert np.abs(a.rest_positions - b.rest_positions).max() < 1e-3
    # a specification's pattern writes itself back too (curves as Bezier control points)
    tube = read_spec(tube_skirt()).to_pattern()
    again = read_spec(json.loads(json.dumps(to_spec(tube)))).to_pattern()
    for p, q in zip(tube.panels, again.panels):
        for c, d in zip(p.curves, q.curves):
            np.testing.assert_allclose(c, d, atol=1e-9)
        np.testing.assert_allclose(p.rotation, q.rotation, atol=1e-12)
        np.testing.assert_allclose(p.translation, q.translation, atol=1e-12)
    assert again.stitches == tube.stitches
    if TEMPLATES:  # rotations about several axes (the 8-panel skirt's) come back too
        s8 = read_spec(SHARED / "skirt_8_panels.json").to_pattern()
        back = read_spec(json.loads(json.dumps(to_spec(s8)))).to_pattern()
        for p, q in zip(s8.panels, back.panels):
            np.testing.assert_allclose(p.rotation, q.rotation, atol=1e-12)
            for c, d in zip(p.curves, q.curves):  # curved edges: their Bezier controls back
                np.testing.assert_allclose(c, d, atol=1e-9)


@pytest.mark.slow
@pytest.mark.skipif(not TEMPLATES, reason="the shared pattern templates are not here")
@pytest.mark.parametrize("name", ["tee", "skirt_8_panels"])
def test_shared_templates_drape(name, anny):
    """A tee (sleeves turned from the T-pose onto the arms) and an 8-panel flared skirt (panels
    placed at an angle, graded to her as `garment --pattern-spec` grades it, and resting at her
    waist); docs/spec_drapes.py drapes all of them at four variations."""
    from warpgarment.garment import drape
    from warpgarment.pattern.grading import spec_pattern

    # at 4 cm, a tee vertex pulled into Anny's right armpit used to step through the body's
    # surface beside the face it was pushed off and settle 1.2 mm inside (the simulator now
    # keeps a free vertex in the ball its contact query proves clear)
    spacing = 0.04 if name == "tee" else 0.05
    pattern, graded = spec_pattern(read_spec(SHARED / f"{name}.json"), anny)
    assert graded == (name == "skirt_8_panels")
    g = drape(pattern, anny, spacing=spacing)
    assert_drape_checks(g, anny, drop_cm=2 if graded else None)
    if name == "tee":  # it rests on the shoulders
        assert g.rest_positions[:, 1].max() > 0.4


@pytest.mark.slow
def test_garment_command_reads_and_writes_specifications(tmp_path):
    from warpgarment.cli import main

    bad = tube_skirt()
    bad["pattern"]["stitches"][1][0]["edge"] = 9
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert main(["garment", "--pattern-spec", str(tmp_path / "bad.json"), "--out",
                 str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()
    (tmp_path / "tube_skirt.json").write_text(json.dumps(tube_skirt()))
    out = tmp_path / "g"
    assert main(["garment", "--pattern-spec", str(tmp_path / "tube_skirt.json"), "--seed", "0",
                 "--spacing", "0.06", "--out", str(out), "--write-spec",
                 str(tmp_path / "written.json"), "--quiet"]) == 0
    report = json.loads((out / "garment.json").read_text())
    assert report["panels"] == 2 and report["category"] == "skirt"
    assert abs(report["rest_area_ratio"] - 1) < 0.05
    for f in ("garment.ply", "body.ply", "pattern.png", "drape.png"):
        assert (out / f).is_file()
    # a skirt drafted elsewhere is graded to her by default, and rests at her waist
    assert report["graded"] and abs(report["waist_drop_m"]) < 0.02
    written = read_spec(tmp_path / "written.json")
    assert len(written.panels) == 2 and written.drafted_here
    # the graded pattern written back is drafted for her: read again, it is not graded twice
    assert main(["garment", "--pattern-spec", str(tmp_path / "written.json"), "--spacing",
                 "0.06", "--out", str(tmp_path / "again"), "--quiet"]) == 0
    again = json.loads((tmp_path / "again" / "garment.json").read_text())
    assert not again["graded"] and abs(again["waist_drop_m"]) < 0.02
    assert main(["garment", "--pattern-spec", str(tmp_path / "tube_skirt.json"), "--seed", "0",
                 "--spacing", "0.06", "--out", str(tmp_path / "drafted"), "--as-drafted",
                 "--quiet"]) == 0
    drafted = json.loads((tmp_path / "drafted" / "garment.json").read_text())
    assert not drafted["graded"] and drafted["waist_drop_m"] > report["waist_drop_m"] + 0.02
    with pytest.raises(SystemExit):
        main(["garment", "--pattern-spec", str(tmp_path / "tube_skirt.json"), "--out",
              str(tmp_path / "both"), "--grade-waist", "--as-drafted"])
    assert not (tmp_path / "both").exists()


def test_usd_stage_keeps_the_pattern_and_the_waistband(tmp_path, anny):
    from warpgarment.export import read_garment_stage, write_garment_stage
    from warpgarment.garment import drape

    pattern = read_spec(tube_skirt(), source="tube_skirt.json").to_pattern()
    g = drape(pattern, anny, spacing=0.06)
    write_garment_stage(tmp_path / "skirt.usda", g, anny)
    data = read_garment_stage(tmp_path / "skirt.usda")
    np.testing.assert_array_equal(data["face_stiffness"], g.face_stiffness)
    again = read_spec(data["pattern_spec"]).to_pattern()
    assert [p.name for p in again.panels] == ["front", "back"]
    for p, q in zip(pattern.panels, again.panels):
        for c, d in zip(p.curves, q.curves):
            np.testing.assert_allclose(c, d, atol=1e-9)




@pytest.mark.slow
def test_a_gored_skirt_falls_evenly_around_the_body(anny):
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape, waist_drop
    from warpgarment.pattern import make_pattern

    m = measure(anny)
    with pytest.raises(ValueError, match="only a skirt or a dress"):
        make_pattern("shirt", m, panels=4)
    two = drape(make_pattern("skirt", m, seed=0, flare=1.0, length=0.6), anny, spacing=0.06)
    gored = make_pattern("skirt", m, seed=0, flare=1.0, length=0.6, panels=6)
    assert len(gored.panels) == 6 and len(gored.stitches) == 12
    six = drape(gored, anny, spacing=0.06)
    assert_drape_checks(six, anny, drop_cm=2.0)
    assert hem_evenness(six) < 0.5 * hem_evenness(two)
    assert abs(six.report["pattern_area"] - two.report["pattern_area"]) < \
        0.1 * two.report["pattern_area"]
    assert waist_drop(six, anny) is not None


@pytest.mark.slow
def test_a_gored_dress_is_a_bodice_sewn_to_gores(anny):
    """A full dress in 6 gores: the bodice's waist is cut where the gores' seams meet it (and
    the gores' tops where its side seams do), every stitch joins pieces of one length, and it
    drapes with its hem open around the body, where the two-panel dress's flare folds flat."""
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import make_pattern

    m = measure(anny)
    design = dict(seed=0, flare=1.0, length=0.6, sleeve=0.3)
    gored = make_pattern("dress", m, panels=6, **design)
    names = [p.name for p in gored.panels]
    assert names == ["front", "back"] + [f"gore_{k}" for k in range(6)]
    for st in gored.stitches:
        (pa, ea), ((pb, eb),) = st.a, st.b
        la = np.linalg.norm(np.diff(gored.panels[pa].curves[ea], axis=0))
        lb = np.linalg.norm(np.diff(gored.panels[pb].curves[eb], axis=0))
        assert la == pytest.approx(lb, abs=2e-3), (names[pa], ea, names[pb], eb)
    waist = [st for st in gored.stitches if names[st.b[0][0]].startswith("gore")
             and not names[st.a[0]].startswith("gore")]
    # the waist (girth waist_girth + ease) is cut at 6 gore seams and 2 side seams: 8 pieces
    assert len(waist) == 8
    total = sum(np.linalg.norm(np.diff(gored.panels[st.a[0]].curves[st.a[1]], axis=0))
                for st in waist)
    assert total == pytest.approx(m.waist_girth + gored.design["ease"], rel=1e-6)
    two = drape(make_pattern("dress", m, **design), anny, spacing=0.06)
    six = drape(gored, anny, spacing=0.06)
    assert_drape_checks(six, anny)
    # two flared panels fold flat at the side seams (the hem's hull 1.12 m round), six gores
    # open around the body (1.44 m)
    assert hem_opening(six) > 1.2 * hem_opening(two)


def drape_quick(pattern, body):
    from warpgarment.garment import drape

    return drape(pattern, body, spacing=0.05)


def test_a_one_to_many_stitch_sews(anny):
    """One side of the front sewn to two edges of the back (the format's one-to-many form),
    laid along it from its start."""
    from warpgarment.garment import drape

    d = tube_skirt()
    back = d["pattern"]["panels"]["back"]
    back["vertices"].append([-24, -27.5])  # the middle of its edge 3 (vertex 3 -> 0)
    back["edges"] = [{"endpoints": [0, 1]}, {"endpoints": [1, 2]}, {"endpoints": [2, 3]},
                     {"endpoints": [3, 4]}, {"endpoints": [4, 0]}]
    d["pattern"]["stitches"] = [
        [{"panel": "front", "edge": 1}, {"panel": "back", "edge": 4},
         {"panel": "back", "edge": 3}],
        [{"panel": "front", "edge": 3}, {"panel": "back", "edge": 1}]]
    pattern = read_spec(d, source="tube_skirt.json").to_pattern()
    assert pattern.stitches[0].b == ((1, 4), (1, 3))
    g = drape(pattern, anny, spacing=0.06)
    assert_drape_checks(g, anny)


V2 = sorted((SHARED / "v2").glob("*.json")) if (SHARED / "v2").is_dir() else []


@pytest.mark.parametrize("kind, params, bulge", [
    ("circle", [30.0, 0, 1], -1),   # sweep: counter-clockwise about the centre, bulging right
    ("circle", [30.0, 0, 0], 1),
    ("quadratic", [[0.5, 0.2]], 1),
    ("cubic", [[0.3, -0.2], [0.7, -0.2]], -1)])
def test_curvature_objects_of_the_newer_specification(kind, params, bulge):
    spec = read_spec(square_skirt({"type": kind, "params": params}), source="v2.json")
    assert spec.curvature_objects and spec.panels["front"].edges[2].kind == kind
    pts = spec.edge_points("front", 2)
    p0, p1 = pts[0], pts[-1]
    assert np.allclose(p0, [30, 0]) and np.allclose(p1, [-30, 0])
    # the top edge runs from +x to -x: its right is +y
    side = np.sign(pts[len(pts) // 2, 1]) * -1
    assert side == bulge
    if kind == "circle":   # a radius of half the chord: a half circle through both ends
        assert np.allclose(np.linalg.norm(pts - [0, 0], axis=1), 30.0)
    again = read_spec(spec.to_dict(), source="again.json")
    assert again.curvature_objects
    np.testing.assert_allclose(again.edge_points("front", 2), pts, atol=1e-9)
    assert spec.to_dict()["pattern"]["panels"]["front"]["edges"][2]["curvature"]["type"] == kind


@pytest.mark.parametrize("curvature, message", [
    ({"type": "spline", "params": []}, "curvature type 'spline'"),
    ({"type": "cubic", "params": [[0.5, 0.1]]}, "two control points"),
    ({"type": "circle", "params": [10.0, 0, 1]}, "shorter than half the edge"),
    ({"type": "quadratic", "params": [["a", 1]]}, "expected numbers")])
def test_bad_curvature_objects_name_the_edge(curvature, message):
    with pytest.raises(SpecError, match=message) as err:
        read_spec(square_skirt(curvature), source="bad.json")
    assert "panel 'front' edge 2" in str(err.value)


@pytest.mark.parametrize("path", V2, ids=[p.stem for p in V2])
def test_garmentcode_files_read_and_write_back(path):
    spec = read_spec(path)
    kinds = {e.kind for p in spec.panels.values() for e in p.edges}
    assert {"quadratic", "cubic", "circle"} <= kinds
    again = read_spec(spec.to_dict(), source="again.json")
    for name, panel in spec.panels.items():
        for k in range(len(panel.edges)):
            np.testing.assert_allclose(again.edge_points(name, k), spec.edge_points(name, k),
                                       atol=1e-9)
    assert spec.to_pattern().frame == "garmentcode"


@pytest.mark.slow
def test_a_garmentcode_hoody_drapes(anny):
    from warpgarment.garment import drape
    from warpgarment.pattern.grading import spec_pattern

    path = SHARED / "v2" / "hoody_mean.json"
    if not path.is_file():
        pytest.skip("no shared/patterns/v2")
    pattern, graded = spec_pattern(read_spec(path), anny)
    garment = drape(pattern, anny, spacing=0.035)
    r = garment.report
    assert r["largest_seam_gap_before_welding"] < 1e-3 and r["largest_penetration"] < 2e-3
    # in GarmentCode's frame mapped onto the body: the hood over the head, the hem at the hips
    from warpgarment.body.measure import measure

    m = measure(anny)
    y = garment.rest_positions[:, 1]
    assert y.max() > m.neck_y + 0.15 and m.hip_y - 0.15 < y.min() < m.waist_y
