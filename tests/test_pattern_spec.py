"""The JSON sewing-pattern specification of the public datasets: reading, checks, parameters,
export. Small specifications written here; the shared templates where the folder exists."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from warpgarment.pattern.spec import STITCH_MAX_RATIO, SpecError, euler_xyz, read_spec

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
