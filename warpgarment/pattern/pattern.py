"""Sewing patterns: panels with a seam label on every boundary segment.

The project's own patterns (:func:`make_pattern`) have front and back panels, closed polygons in
pattern space [m] drawn as seen from the front of the body (x to the body's left, y up, the
body's own heights), so that a seam's segments sit at the same place on the front and on the back
panel. Labels in :data:`FREE` are open boundaries; every other label is a seam joining the panels
that carry it. ``Pattern.uv`` maps to the normalised square [-1, 1]^2.

Patterns read from the JSON specification (:meth:`warpgarment.pattern.spec.PatternSpec.to_pattern`)
have any number of panels, each in its own 2D frame with a 3D placement, edges that may be curved
(``Panel.curves``), and explicit stitches (``Pattern.stitches``) between edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from ..body.measure import Measurements
from .designs import LEG_FLARE, OPENING_MIN, draw_design
from .tops import top_half

Category = Literal["shirt", "jacket", "skirt", "trousers", "dress"]
CATEGORIES: tuple[str, ...] = ("shirt", "jacket", "skirt", "trousers", "dress")
WAISTED = ("skirt", "trousers")
"""Categories that hang from a waistband."""
FREE = frozenset({"open", "hem", "hem_l", "hem_r", "waist", "neck", "cuff_l", "cuff_r", "armhole_l",
                  "armhole_r", "opening_l", "opening_r"})
"""Open boundary labels; all others are seams."""
UV_SCALE = 1.0
"""Metres per unit of the normalised UV square."""


@dataclass(frozen=True)
class Panel:
    """One pattern piece."""

    name: str
    outline: np.ndarray
    """Counter-clockwise polygon [m], (P, 2), in the front view."""
    labels: tuple[str, ...]
    """Label of each segment outline[i] -> outline[i + 1] (cyclic), (P,)."""
    side: int
    """+1 for a panel in front of the body, -1 behind it (a specification's panel: +1 when its
    outline runs counter-clockwise in its own frame, -1 clockwise)."""
    curves: tuple[np.ndarray, ...] | None = field(default=None, repr=False, compare=False)
    """A specification's panel: the dense polyline of each edge from its start to its end [m],
    (M_k, 2) (two points for a straight edge); ``outline`` is their concatenation, each without
    its last point, and ``labels`` repeats each edge's label over its segments."""
    rotation: np.ndarray | None = field(default=None, repr=False, compare=False)
    """A specification's panel: its 3D placement in the specification's frame, (3, 3); a 2D
    point (u, v) [m] lands at ``rotation @ (u, v, 0) + translation``."""
    translation: np.ndarray | None = field(default=None, repr=False, compare=False)
    """(3,) [m], with ``rotation``."""

    @property
    def edge_labels(self) -> tuple[str, ...]:
        """One label per edge (a specification's panel) or per outline segment."""
        if self.curves is None:
            return self.labels
        out, k = [], 0
        for c in self.curves:
            out.append(self.labels[k])
            k += len(c) - 1
        return tuple(out)

    @property
    def area(self) -> float:
        x, y = self.outline[:, 0], self.outline[:, 1]
        return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@dataclass(frozen=True)
class Stitch:
    """Edges sewn together: edge ``a`` (panel index, edge index) to the edges ``b`` (one, or
    several laid along ``a`` from its start, in order, ``a`` split among them in proportion to
    their lengths). Stitched edges run against each other: two panels whose outlines both face
    outwards meet along an edge they traverse in opposite directions, so the start of ``a``
    meets the end of ``b[0]`` (every stitch of the shared templates does, by their 3D
    placement). An edge of a panel without ``curves`` is an outline segment."""

    a: tuple[int, int]
    b: tuple[tuple[int, int], ...]
    along: bool = False
    """The edges run the same way, start to start: a front and a back panel of a front-view
    pattern, both drawn as seen from the front (:func:`label_stitches`)."""


def label_stitches(category: str, panels) -> tuple[Stitch, ...]:
    """The stitches a front-view pattern's seam labels make: the k-th segment of a label on one
    panel is sewn to its k-th on the other (a front and a back panel run along the seam together),
    or to its k-th from the end where both panels lie on one side (a closed jacket's front
    halves, both counter-clockwise, traverse the edge they share in opposite directions).
    ``a`` is the segment of the label's first panel."""
    segments: dict[str, dict[int, list]] = {}
    for k, p in enumerate(panels):
        for i, label in enumerate(p.labels):
            if label not in FREE:
                segments.setdefault(label, {}).setdefault(k, []).append(i)
    stitches = []
    for label, by_panel in segments.items():
        if len(by_panel) != 2:  # a design error, not a meshing accident
            raise ValueError(f"pattern {category}: seam {label!r} is on {len(by_panel)} "
                             "panels; a seam joins exactly two")
        (ka, sa), (kb, sb) = by_panel.items()
        if len(sa) != len(sb):
            raise ValueError(f"pattern {category}: the two sides of seam {label!r} differ")
        along = panels[ka].side != panels[kb].side
        stitches += [Stitch((ka, i), ((kb, j),), along)
                     for i, j in zip(sa, sb if along else sb[::-1])]
    return tuple(stitches)


@dataclass(frozen=True)
class Pattern:
    """A garment's sewing pattern."""

    category: str
    design: dict
    panels: tuple[Panel, ...]
    seed: int | None = None
    measurements: dict = field(default_factory=dict, repr=False)
    stitches: tuple[Stitch, ...] | None = field(default=None, repr=False)
    """The stitches of a pattern whose panels carry their own placement (a specification's, a
    gored one's); None for a front-view pattern, whose seam labels are its stitches
    (:meth:`seams`)."""
    frame: str = "body"
    """Where the panels' placement is given: "body" (the project's own patterns, placed by
    their front-view coordinates), "spec" (the older specification's generator frame) or
    "garmentcode" (GarmentCode's frame): a specification's is mapped onto the body when draped,
    see :func:`warpgarment.sewing.place` and
    :data:`warpgarment.pattern.frames.FRAMES`."""

    @property
    def front_view(self) -> bool:
        """Whether the panels are drawn in the body's front view (the project's two-panel
        patterns, ISP's): no 3D placement of their own, seams paired by label."""
        return all(p.rotation is None for p in self.panels)

    def seams(self) -> tuple[Stitch, ...]:
        """Every seam as stitches: the pattern's own, or those its labels make
        (:func:`label_stitches`)."""
        if self.stitches is not None:
            return self.stitches
        return label_stitches(self.category, self.panels)

    @property
    def area(self) -> float:
        """Total panel area [m^2]."""
        return sum(abs(p.area) for p in self.panels)

    def uv(self, points: np.ndarray) -> np.ndarray:
        """Pattern coordinates [m] -> the normalised square, (P, 2)."""
        return np.asarray(points) / UV_SCALE


def _mirror(half: list, labels: list) -> tuple[np.ndarray, tuple[str, ...]]:
    """Full CCW outline from its +x half: points from the bottom centre (x = 0) up to the top
    centre (x = 0), labels of the segments between them ("_l" names become "_r" when mirrored)."""
    half = np.asarray(half, float)
    left = half[::-1][1:-1] * [-1.0, 1.0]
    swap = [lab[:-2] + "_r" if lab.endswith("_l") else lab for lab in labels[::-1]]
    return np.concatenate([half, left]), tuple(labels) + tuple(swap)


def _panels_top(m, d, category):
    hem_y = m.waist_y - d["length"]
    hem_half = max(m.hip_girth, m.chest_girth) / 4 + d["ease"] / 4
    waist = None
    if category == "dress":
        waist_half = m.waist_girth / 4 + d["ease"] / 4
        hip_half = m.hip_girth / 4 + d["ease"] / 4
        hem_half = hip_half * (1.0 + 1.2 * d["flare"]) + 0.02
        waist = ([hip_half, m.hip_y - 0.04], [waist_half, m.waist_y])
    panels = []
    for name, side, depth in (("front", 1, d["neckline"]), ("back", -1, 0.025)):
        half, labels = top_half(m, d, depth, hem_half, hem_y, waist)
        if category == "jacket" and side == 1:
            # the front in two half panels, each with a centre edge that is free (the opening)
            # or, from the hem up, sewn to the other half's (centre_front)
            outline, labs = _front_half(np.asarray(half, float), tuple(labels),
                                        d.get("closed", 0.0))
            panels.append(Panel("front_l", outline, labs, 1))
            mirrored = outline[::-1] * [-1.0, 1.0]
            swap = tuple(lab[:-2] + "_r" if lab.endswith("_l") else lab for lab in labs)
            panels.append(Panel("front_r", mirrored, swap[:-1][::-1] + swap[-1:], 1))
            continue
        outline, labs = _mirror(half, labels)
        panels.append(Panel(name, outline, labs, side))
    return panels


def _front_half(outline: np.ndarray, labels: tuple, closed: float):
    """A jacket's +x front half: its outline ends at the neckline's centre, and the closing
    edge down the centre to the hem's first point is the opening, sewn shut from the hem up by
    the share ``closed`` of its length (:data:`OPENING_MIN` at the least, either part)."""
    top, bottom = outline[-1, 1], outline[0, 1]
    sewn = closed * (top - bottom)
    if sewn <= 0.0:
        return outline, labels + ("opening_l",)
    sewn = max(sewn, OPENING_MIN)
    if top - bottom - sewn < OPENING_MIN:
        return outline, labels + ("centre_front",)
    split = np.array([[0.0, bottom + sewn]])
    return np.concatenate([outline, split]), labels + ("opening_l", "centre_front")


WAISTBAND_EASE = 0.0
"""Girth a waistband has over the body's at its waistline [m]. None: the contact margin (2 mm
off the body) already makes it 1.3 cm longer than the girth, and near the narrowest girth
every centimetre of slack lets a band slide centimetres down."""


def _waistband_half(m, d) -> float:
    """Half the front width of a snug waistband at the design's waistline (:data:`WAISTBAND_EASE`:
    a waistband holds the garment up), from the body's girth interpolated between waist and
    hips."""
    t = min(1.0, d["waistline"] / max(m.waist_y - m.hip_y, 1e-3))
    return ((1 - t) * m.waist_girth + t * m.hip_girth + WAISTBAND_EASE) / 4


def _skirt_widths(m, d, count: int | None = None):
    """(top, waist half, cut, cut half, hip half, hem height, hem half) [m] of a skirt's front
    or back panel, or of one of ``count`` gores: the waist edge's height and the band's half
    width there; the height and half width of the skirt's top edge (a gathered skirt's, 1 +
    gather times the band's, a band's width lower; else the waist edge); the hips' and the hem's
    half widths (at least the top's and the hips')."""
    top = m.waist_y - d["waistline"]
    waist_half = _waistband_half(m, d)
    hip_half = m.hip_girth / 4 + d["ease"] / 4 + 0.01
    if count is not None:
        waist_half, hip_half = waist_half * 2 / count, hip_half * 2 / count
    hem_y = top - d["length"]
    hem_half = hip_half * (1.0 + 1.5 * d["flare"])
    gather = d.get("gather", 0.0)
    cut, cut_half = (top - WAISTBAND_WIDTH, waist_half * (1 + gather)) if gather else (top,
                                                                                    waist_half)
    hip_half = max(hip_half, cut_half)
    return top, waist_half, cut, cut_half, hip_half, hem_y, max(hem_half, hip_half)


def _panels_skirt(m, d):
    top, waist_half, cut, cut_half, hip_half, hem_y, hem_half = _skirt_widths(m, d)
    gather = d.get("gather", 0.0)
    hilo, slant, hanky = d.get("hilo", 0.0), d.get("slant", 0.0), d.get("hanky", 0.0)
    if hilo == 0.0 and slant == 0.0 and hanky == 0.0:
        half = [[0.0, hem_y], [hem_half, hem_y], [hip_half, m.hip_y - 0.04], [cut_half, cut],
                [0.0, cut]]
        outline, labs = _mirror(half, ["hem", "side_l", "side_l", "waist"])
        panels = [Panel("front", outline, labs, 1), Panel("back", outline.copy(), labs, -1)]
        return _gathered(panels, waist_half, top) if gather else panels
    # a shaped hem: both panels meet at the side seams' ends; the front's centre is hilo / 2
    # higher, the back's as much lower; the +x end slant higher than the -x end; a handkerchief
    # hem's points at the centre and the sides, hanky lower than the hem halfway between. A
    # short skirt's shaping is scaled down so that its hem stays 5 cm below the hips.
    room = max(0.0, m.hip_y - 0.09 - hem_y)
    rise = hilo / 2 + abs(slant) / 2 + hanky
    if rise > room:
        hilo, slant, hanky = (v * room / rise for v in (hilo, slant, hanky))
    xs = np.linspace(-hem_half, hem_half, 9)
    points = np.abs(1.0 - 2.0 * np.abs(xs) / hem_half)  # 1 at the points, 0 between
    panels = []
    for name, side in (("front", 1), ("back", -1)):
        hem = [[x, hem_y + slant * x / (2 * hem_half) + side * hilo / 2 * (1 - (x / hem_half) ** 2)
                + hanky * (1.0 - p)] for x, p in zip(xs, points)]
        pts = hem + [[hip_half, m.hip_y - 0.04], [cut_half, cut], [0.0, cut],
                     [-cut_half, cut], [-hip_half, m.hip_y - 0.04]]
        labs = ("hem",) * 8 + ("side_l", "side_l", "waist", "waist", "side_r", "side_r")
        panels.append(Panel(name, np.asarray(pts, float), labs, side))
    return _gathered(panels, waist_half, top) if gather else panels


WAISTBAND_WIDTH = 0.03
"""Width [m] of a skirt's or trousers' waistband: a gathered skirt's band panel, or the strip
along a waist edge that is the band."""


def _gathered(panels: list, half: float, top: float) -> list:
    """A two-panel skirt's front and back sewn along their top edges (their "waist" segments,
    relabelled) to the two halves of a band ``2 half`` wide [m] whose top at ``top`` is the
    waist edge: a gathered waist."""
    out = [replace(p, labels=tuple(f"band_{p.name}" if lab == "waist" else lab
                                   for lab in p.labels)) for p in panels]
    bottom = top - WAISTBAND_WIDTH
    band = np.array([[-half, bottom], [0.0, bottom], [half, bottom], [half, top], [0.0, top],
                     [-half, top]])
    for p in panels:
        labels = (f"band_{p.name}",) * 2 + ("band_l", "waist", "waist", "band_r")
        out.append(Panel(f"wb_{p.name}", band.copy(), labels, p.side))
    return out


def _panels_trousers(m, d):
    top = m.waist_y - d["waistline"]
    waist_half = _waistband_half(m, d)
    hip_half = m.hip_girth / 4 + d["ease"] / 4 + 0.01
    leg_len = d["leg"] * (m.crotch_y - m.ankle_y) + 0.02
    direction = np.asarray(m.leg_direction)
    thigh_half = m.thigh_girth / 4 + d["width"] / 4 + 0.01
    hem_y = m.crotch_y - leg_len
    centre_x = 0.02 + thigh_half + direction[0] / max(-direction[1], 1e-3) * leg_len * 0.6
    hem_half = thigh_half * (1.0 - 0.35 * d["leg"]) + d["width"] / 4
    hem_half = min(hem_half, centre_x - 0.03)  # short wide legs must not meet at the centre
    crotch = [0.0, m.crotch_y]
    inner, outer = [centre_x - hem_half, hem_y], [centre_x + hem_half, hem_y]
    hip = [hip_half, m.hip_y - 0.04]
    flare = d.get("flare", 0.0) * LEG_FLARE
    if flare > 0.0 and hem_y < m.knee_y - 0.05:
        # flared below the knee: the straight leg's seams to the knee, then out to a wider hem
        # (its inner corner kept 2 cm off the centre, where the two legs would meet)
        t_in = (m.crotch_y - m.knee_y) / (m.crotch_y - hem_y)
        t_out = (hip[1] - m.knee_y) / (hip[1] - hem_y)
        knee_in = [crotch[0] + t_in * (inner[0] - crotch[0]), m.knee_y]
        knee_out = [hip[0] + t_out * (outer[0] - hip[0]), m.knee_y]
        inner = [max(inner[0] - flare, 0.02), hem_y]
        outer = [outer[0] + flare, hem_y]
        half = [crotch, knee_in, inner, outer, knee_out, hip, [waist_half, top], [0.0, top]]
        labels = ["inseam_l", "inseam_l", "hem_l", "outseam_l", "outseam_l", "outseam_l",
                  "waist"]
    else:
        half = [crotch, inner, outer, hip, [waist_half, top], [0.0, top]]
        labels = ["inseam_l", "hem_l", "outseam_l", "outseam_l", "waist"]
    outline, labs = _mirror(half, labels)
    return [Panel("front", outline, labs, 1), Panel("back", outline.copy(), labs, -1)]


GORES = (2, 4, 6, 8)
"""Panel counts a skirt can be cut in (:func:`make_pattern`'s ``panels``)."""


def _panels_gored(m, d, count: int) -> list:
    """A skirt of ``count`` equal gores around the body, each flaring from the waist and hips to
    its share of the hem, placed around the torso's vertical axis (gore 0 in front), joined to
    its neighbours along its sides: the flare falls in folds at every seam instead of in two
    side "wings". Each gore's outline is counter-clockwise in its own frame (u across, v the
    body's heights), facing outwards. A gathered one (``gather`` > 0) has a band piece above
    each gore, placed with it, the gore's top (1 + gather) times the band's."""
    top, waist_half, cut, cut_half, hip_half, hem_y, hem_half = _skirt_widths(m, d, count)
    gather = d.get("gather", 0.0)
    hip_y = m.hip_y - 0.04
    # a handkerchief hem: a point at each gore's middle, the hem hanky higher at the seams (at
    # most the gore's half width: the point no sharper than a right angle; 5 cm below the hips)
    hanky = min(d.get("hanky", 0.0), hem_half, max(0.0, m.hip_y - 0.09 - hem_y))
    outline = _gore_outline(hem_half, hem_y, hip_half, hip_y, cut_half, cut, point=hanky)
    band = np.array([[-waist_half, cut], [waist_half, cut], [waist_half, top], [-waist_half, top]])
    o = 1 if hanky > 0.0 else 0  # the hem's extra segment
    panels, bands = [], []
    for k in range(count):
        rotation, translation = _gore_placement(m, count, k)
        labels = ("hem",) * (1 + o) + (f"seam_{k}", f"seam_{k}",
                                       f"band_{k}" if gather else "waist",
                                       f"seam_{(k - 1) % count}", f"seam_{(k - 1) % count}")
        panels.append(Panel(f"gore_{k}", outline.copy(), labels, 1, _edges(outline), rotation,
                            translation))
        if gather:
            labels = (f"band_{k}", f"wb_seam_{k}", "waist", f"wb_seam_{(k - 1) % count}")
            bands.append(Panel(f"wb_{k}", band.copy(), labels, 1, _edges(band), rotation,
                               translation))
    # gore k's right side (edges 1, 2: hem -> hip -> waist; one more with a pointed hem) runs
    # against gore k+1's left side (edges 4, 5: waist -> hip -> hem), hip corner to hip corner;
    # a band's right side (edge 1) against the next band's left (edge 3), its bottom (edge 0)
    # against its gore's top (edge 3)
    stitches = []
    for k in range(count):
        j = (k + 1) % count
        stitches += [Stitch((k, 1 + o), ((j, 5 + o),)), Stitch((k, 2 + o), ((j, 4 + o),))]
        if gather:
            stitches += [Stitch((k, 3 + o), ((count + k, 0),)),
                         Stitch((count + k, 1), ((count + j, 3),))]
    return panels + bands, tuple(stitches)


def _gore_outline(hem_half, hem_y, hip_half, hip_y, waist_half, top, top_cuts=(), point=0.0):
    """A gore's outline (counter-clockwise, u across): hem (with ``point`` > 0, through its
    middle at ``hem_y``, its ends ``point`` higher), right side (hem -> hips -> top), the top
    from +u to -u through the points ``top_cuts`` (u values, descending), left side."""
    end = hem_y + point
    hem = [[-hem_half, end], [0.0, hem_y]] if point > 0.0 else [[-hem_half, end]]
    return np.array(hem + [[hem_half, end], [hip_half, hip_y], [waist_half, top]]
                    + [[u, top] for u in top_cuts] + [[-waist_half, top], [-hip_half, hip_y]])


def _gore_placement(m, count: int, k: int, offset: float = 0.0):
    """Rotation and translation of gore k of ``count`` around the torso's vertical axis (its
    centre at the angle 2 pi (k + offset) / count from the front towards +x)."""
    angle = 2 * np.pi * (k + offset) / count
    c, s_ = np.cos(angle), np.sin(angle)
    radius = m.hip_girth / (2 * np.pi) + 0.03
    return (np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]]),
            np.array([radius * s_, 0.0, m.centre_z + radius * c]))


def _edges(outline: np.ndarray) -> tuple:
    """Each segment of a closed outline as a straight two-point edge."""
    return tuple(np.stack([outline[i], outline[(i + 1) % len(outline)]])
                 for i in range(len(outline)))


def _panels_gored_dress(m, d, count: int) -> tuple[list, tuple]:
    """A dress of a bodice (front and back cut at the waist, with the two-panel dress's
    sleeves and neckline) and a skirt of ``count`` gores around the body (each flaring from
    its share of the waist and hips to its share of the two-panel dress's hem), sewn to the
    bodice along the waist (a gathered one, ``gather`` > 0: each gore's top 1 + gather times
    as long as the bodice's share it is sewn to).

    The waist is measured by s in [0, 1) around the body, from the centre front towards +x:
    the bodice front spans s in [-1/4, 1/4] and its back [1/4, 3/4] (side seams at 1/4 and
    3/4), gore k [k / count, (k + 1) / count]. Every waist edge is cut where a seam of the other
    side meets it, so that each piece of the waist seam joins one bodice piece to one gore
    piece of the same share of the girth; both run with s, the bodice forwards and the gore
    backwards, as stitched edges do."""
    waist_half = m.waist_girth / 4 + d["ease"] / 4
    hip_half = m.hip_girth / 4 + d["ease"] / 4
    hem_y = m.waist_y - d["length"]
    hem_half = hip_half * (1.0 + 1.2 * d["flare"]) + 0.02
    seams = [k / count for k in range(count)]
    sides = [0.0, 0.25, 0.5, 0.75]
    panels, stitches = [], []
    waist_pieces = {}  # (s0, s1) -> (panel, edge) of the bodice
    mirror_pairs = []
    for index, (name, depth, centre) in enumerate((("front", d["neckline"], 0.0),
                                                   ("back", 0.025, 0.5))):
        half, labels = top_half(m, d, depth, waist_half, m.waist_y)
        outline, labs = _mirror(half, labels)
        n = len(half) - 1  # segments per half; segment i's mirror is 2n - 1 - i
        inner = sorted(((s_ - centre + 0.5) % 1.0 - 0.5) for s_ in seams
                       if 1e-9 < abs((s_ - centre + 0.5) % 1.0 - 0.5) < 0.25 - 1e-9)
        right = [4 * waist_half * t for t in inner if t > 0]
        left = [4 * waist_half * t for t in inner if t < 0]
        pts = ([outline[0]] + [np.array([u, m.waist_y]) for u in right] + list(outline[1:])
               + [np.array([u, m.waist_y]) for u in left])
        r, ell = len(right), len(left)
        edge_labels = (["waist_seam"] * (r + 1) + list(labs[1:2 * n - 1])
                       + ["waist_seam"] * (ell + 1))
        # the waist pieces in the order of s: the left ones (from the -u side corner), then
        # the right ones
        us = [-waist_half] + left + [0.0] + right + [waist_half]
        edges = list(range(2 * n - 1 + r, 2 * n + r + ell)) + list(range(r + 1))
        for (u0, u1), e in zip(zip(us[:-1], us[1:]), edges):
            key = tuple(round((centre + u / (4 * waist_half)) % 1.0, 9) for u in (u0, u1))
            waist_pieces[key] = (index, e)
        mirror_pairs.append([(r + i, r + 2 * n - 1 - i) for i in range(1, n)
                             if labs[i] not in FREE])
        rotation = np.eye(3) if centre == 0.0 else np.diag([-1.0, 1.0, -1.0])
        outline = np.asarray(pts, float)
        panels.append(Panel(name, outline, tuple(edge_labels), 1, _edges(outline), rotation,
                            np.array([0.0, 0.0, m.centre_z])))
    # side and shoulder seams: a segment on the front's +u half meets its mirror on the back's
    # -u half (the back is turned to face backwards), and the other way round
    for (fa, fb), (ba, bb) in zip(*mirror_pairs):
        stitches += [Stitch((0, fa), ((1, bb),)), Stitch((0, fb), ((1, ba),))]
    scale = 2 / count
    top_scale = scale * (1 + d.get("gather", 0.0))  # a gathered waist: the gores' tops longer
    hip = max(hip_half * scale, waist_half * top_scale)
    top_pieces = []
    for k in range(count):
        s0, s1 = k / count, (k + 1) / count
        cuts = sorted((s_ for s_ in sides if s0 + 1e-9 < s_ < s1 - 1e-9), reverse=True)
        top_cuts = [waist_half * top_scale * (2 * (s_ - s0) * count - 1) for s_ in cuts]
        outline = _gore_outline(max(hem_half * scale, hip), hem_y, hip, m.hip_y - 0.04,
                                waist_half * top_scale, m.waist_y, top_cuts)
        t = len(top_cuts)
        labels = (("hem", f"seam_{k}", f"seam_{k}") + ("waist_seam",) * (t + 1)
                  + (f"seam_{(k - 1) % count}",) * 2)
        rotation, translation = _gore_placement(m, count, k, offset=0.5)
        panels.append(Panel(f"gore_{k}", outline, labels, 1, _edges(outline), rotation,
                            translation))
        bounds = [s1] + cuts + [s0]  # the top runs from s1 down to s0
        top_pieces.append([((round(b % 1.0, 9), round(a % 1.0, 9)), 3 + i)
                           for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))])
    for k in range(count):  # gore k's right side against gore k + 1's left side
        j = (k + 1) % count
        t = len(panels[2 + j].outline) - 6
        stitches += [Stitch((2 + k, 1), ((2 + j, 5 + t),)), Stitch((2 + k, 2), ((2 + j, 4 + t),))]
        for key, e in top_pieces[k]:
            if key not in waist_pieces:
                raise AssertionError(f"gore {k}: no bodice piece for the waist piece {key}")
            stitches.append(Stitch(waist_pieces.pop(key), ((2 + k, e),)))
    if waist_pieces:
        raise AssertionError(f"bodice waist pieces without a gore: {sorted(waist_pieces)}")
    return panels, tuple(stitches)


def make_pattern(category: str, measurements: Measurements, seed: int | None = None,
                 panels: int = 2, wide: bool = False, **design) -> Pattern:
    """A sewing pattern for a body.

    Args:
        category: one of :data:`CATEGORIES`.
        measurements: of the rest-pose body the garment is for (:func:`warpgarment.body.measure`).
        seed: draws every design parameter not given from its range
            (:func:`~warpgarment.pattern.designs.draw_design`: the standard ranges, the widened
            ones when ``wide``; the range's middle when seed is None).
        panels: a skirt's or a dress's panel count (:data:`GORES`): 2 (front and back, what
            the priors are trained on) or 4, 6, 8 gores around the body, placed by their own 3D
            rotation and sewn by stitches (:func:`_panels_gored`; a dress's gores are sewn to a
            bodice at the waist, :func:`_panels_gored_dress`).
        wide: draw from the widened design space
            (:data:`~warpgarment.pattern.designs.WIDE_RANGES`).
        **design: design parameters by name, each within the widened ranges.
    """
    if panels != 2 and (category not in ("skirt", "dress") or panels not in GORES):
        raise ValueError(f"panels={panels!r}: only a skirt or a dress is cut in more than two "
                         f"panels (one of {list(GORES)})")
    values = draw_design(category, seed, wide, design)
    if panels != 2 or (category == "dress" and values.get("gather", 0.0)):
        # a dress gathered at the waist is a bodice and a skirt, the skirt in two gores
        gored = _panels_gored_dress if category == "dress" else _panels_gored
        gores, stitches = gored(measurements, values, panels)
        counted = {"panels": panels} if panels != 2 else {}
        return Pattern(category, {**values, **counted}, tuple(gores), seed,
                       dict(measurements.__dict__), stitches=stitches, frame="body")
    if category in ("shirt", "jacket", "dress"):
        panels = _panels_top(measurements, values, category)
    elif category == "skirt":
        panels = _panels_skirt(measurements, values)
    else:
        panels = _panels_trousers(measurements, values)
    return Pattern(category, values, tuple(panels), seed, dict(measurements.__dict__))
