"""Grading a pattern drafted elsewhere to the body (``pattern/grading.py``): a wide skirt's top
to her waist, a short rise lengthened, a leg narrower than her calf widened; each graded pattern
drapes and passes the factory's checks."""

import numpy as np
import pytest
from test_pattern_spec import assert_drape_checks, drape_quick, tube_skirt

from warpgarment.pattern.spec import read_spec


def test_grading_a_wide_skirt_to_the_waist_holds_it_there(anny_rest_body):
    """A skirt drafted 88 cm round the top (Anny's hips are 85, her waist 67) falls down her
    legs; graded to her waist it rests there, and its hips are graded to hers, not shrunk with
    the waist (which would stretch them by a third)."""
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape, waist_drop
    from warpgarment.pattern.frames import REF_WAIST_Y
    from warpgarment.pattern.grading import GRADE_HIP_EASE, GRADE_WAIST_EASE, chord, grade_waist

    wide = tube_skirt()
    for panel in wide["pattern"]["panels"].values():
        panel["vertices"][2], panel["vertices"][3] = [22, 0], [-22, 0]
    pattern = read_spec(wide, source="wide_skirt.json").to_pattern()
    graded, scale = grade_waist(pattern, anny_rest_body)
    assert 0.7 < scale < 0.8
    m = measure(anny_rest_body)
    hip_y = REF_WAIST_Y - (m.waist_y - m.hip_y)
    hips = sum(chord(p, hip_y) for p in graded.panels)
    assert hips == pytest.approx(m.hip_girth + 2 * np.pi * 2e-3 + GRADE_HIP_EASE, rel=1e-3)
    waist = sum(chord(p, REF_WAIST_Y - 1e-4) for p in graded.panels)
    assert waist == pytest.approx(m.waist_girth + GRADE_WAIST_EASE, rel=0.01)
    assert graded.design["graded_rise"] == 1.0  # a skirt has no rise
    loose = waist_drop(drape(pattern, anny_rest_body, spacing=0.06), anny_rest_body)
    draped = drape(graded, anny_rest_body, spacing=0.06)
    assert loose > 0.06 and abs(waist_drop(draped, anny_rest_body)) < 0.025
    assert draped.report["area_ratio"] < 1.05
    with pytest.raises(ValueError, match="only a specification"):
        grade_waist(read_spec(wide, source="wide_top.json").to_pattern(), anny_rest_body)


def short_trousers(rise=20.0, hem=None):
    """Four straight leg panels (left and right, front and back) in the templates' frame, the
    waist at its waist line, a 40 cm inseam and a crotch seam ``rise`` cm tall from the
    inseam's top to the waist; every outline counter-clockwise seen from outside. ``hem``:
    (front, back) x [cm] of the hem's outer corners (tapered legs), else straight."""
    names = ("top_in", "top_out", "hem_out", "hem_in", "crotch")
    kinds = {frozenset(("top_in", "top_out")): "waist", frozenset(("top_out", "hem_out")): "side",
             frozenset(("hem_out", "hem_in")): "hem", frozenset(("hem_in", "crotch")): "inseam",
             frozenset(("crotch", "top_in")): "crotch"}
    panels, edge = {}, {}
    for name, x, back in (("Lfront", 1, False), ("Rfront", -1, False), ("Lback", 1, True),
                          ("Rback", -1, True)):
        outer = 34 if back else 26
        hem_x = outer if hem is None else hem[int(back)]
        world = {"top_in": [10, -5], "top_out": [outer, -5], "hem_out": [hem_x, -45 - rise],
                 "hem_in": [1, -45 - rise], "crotch": [1, -5 - rise]}
        mirror = x * (-1 if back else 1)  # seen from behind, a back panel's x is mirrored
        order = list(names)
        local = np.array([[mirror * world[n][0], world[n][1]] for n in order], float)
        lx, ly = local[:, 0], local[:, 1]
        if np.sum(lx * np.roll(ly, -1) - np.roll(lx, -1) * ly) < 0:  # clockwise
            order, local = order[::-1], local[::-1]
        panels[name] = {"vertices": local.tolist(),
                        "edges": [{"endpoints": [i, (i + 1) % 5]} for i in range(5)],
                        "translation": [0, 0, -13 if back else 17],
                        "rotation": [0, 180 if back else 0, 0]}
        for i in range(5):
            edge[name, kinds[frozenset((order[i], order[(i + 1) % 5]))]] = i

    def stitch(a, b, kind):
        return [{"panel": a, "edge": edge[a, kind]}, {"panel": b, "edge": edge[b, kind]}]

    stitches = [stitch("Lfront", "Lback", "side"), stitch("Lfront", "Lback", "inseam"),
                stitch("Rfront", "Rback", "side"), stitch("Rfront", "Rback", "inseam"),
                stitch("Lfront", "Rfront", "crotch"), stitch("Lback", "Rback", "crotch")]
    return {"pattern": {"panels": panels, "stitches": stitches},
            "properties": {"units_in_meter": 100}}


def test_grading_lengthens_a_short_rise_to_the_body(anny_rest_body):
    """Trousers whose crotch seam is 6 cm shorter than Anny's rise: graded, the crotch point
    (the inseam's top) lies at her crotch height, the inseam keeps its length, and the drape
    passes the checks; a long rise is kept."""
    from warpgarment.body.measure import measure
    from warpgarment.pattern.frames import REF_WAIST_Y
    from warpgarment.pattern.grading import crotch_height, grade_waist

    m = measure(anny_rest_body)
    body_rise = m.waist_y - m.crotch_y
    short = read_spec(short_trousers(rise=100 * body_rise - 6), source="trousers.json")
    pattern = short.to_pattern()
    assert pattern.category == "trousers"
    assert crotch_height(pattern) == pytest.approx(-0.05 - body_rise + 0.06, abs=1e-9)
    graded, _ = grade_waist(pattern, anny_rest_body)
    assert graded.design["graded_rise"] == pytest.approx(body_rise / (body_rise - 0.06), abs=1e-4)
    assert crotch_height(graded) == pytest.approx(REF_WAIST_Y - body_rise, abs=1e-6)
    for before, after in zip(pattern.panels, graded.panels):
        inseam = [e for e, label in enumerate(before.edge_labels) if label != "open"
                  and np.abs(before.curves[e][:, 0]).max() < 0.02
                  and np.ptp(before.curves[e][:, 1]) > 0.3]
        assert len(inseam) == 1
        length = [np.linalg.norm(np.diff(p.curves[inseam[0]], axis=0), axis=1).sum()
                  for p in (before, after)]
        assert length[1] == pytest.approx(length[0], abs=1e-9)
    assert_drape_checks(drape_quick(graded, anny_rest_body), anny_rest_body, drop_cm=2)
    long = read_spec(short_trousers(rise=100 * body_rise + 5), source="trousers.json")
    assert grade_waist(long.to_pattern(), anny_rest_body)[0].design["graded_rise"] == 1.0


def test_grading_widens_a_leg_narrower_than_the_calf(anny_rest_body):
    """Tapered trousers whose hem (20 cm round per leg) is narrower than Anny's calf: graded,
    every leg is at least her calf girth round (with the margin and GRADE_HEM_EASE) everywhere
    below her crotch, the waist is graded as before, and trousers wide enough are not
    widened."""
    from warpgarment.body.measure import measure
    from warpgarment.pattern.frames import REF_WAIST_Y, placed
    from warpgarment.pattern.grading import GRADE_HEM_EASE, chord, grade_waist

    m = measure(anny_rest_body)
    rise = 100 * (m.waist_y - m.crotch_y)
    assert 0.25 < m.calf_girth < m.thigh_girth  # her calf: 35 cm; her thigh: 48
    need = m.calf_girth + 2 * np.pi * 2e-3 + GRADE_HEM_EASE
    narrow = read_spec(short_trousers(rise=rise, hem=(9, 13)), source="trousers.json")
    graded, _ = grade_waist(narrow.to_pattern(), anny_rest_body)
    assert graded.design["graded_hem"] > 1.2
    crotch = REF_WAIST_Y - (m.waist_y - m.crotch_y)
    left = [p for p in graded.panels if placed(p, p.outline)[:, 0].mean() > 0]
    low = max(placed(p, p.outline)[:, 1].min() for p in left)
    ys = np.linspace(crotch - 0.01, low + 1e-3, 30)
    girth = np.array([sum(chord(p, y) for p in left) for y in ys])
    assert girth.min() >= need - 2e-3
    # above the crotch nothing changed: the waist edges keep their graded length
    waist = sum(chord(p, REF_WAIST_Y - 1e-4) for p in graded.panels)
    assert waist == pytest.approx(m.waist_girth - 0.03, rel=0.01)
    wide = read_spec(short_trousers(rise=rise), source="trousers.json")
    graded_wide, _ = grade_waist(wide.to_pattern(), anny_rest_body)
    assert "graded_hem" not in graded_wide.design
    leg = [p for p in graded_wide.panels if placed(p, p.outline)[:, 0].mean() > 0]
    assert sum(chord(p, low + 0.01) for p in leg) > need
