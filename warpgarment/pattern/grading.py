"""Grading a specification's skirt or trousers to a body (the pattern-maker's grading to another
size: waist, hips, rise and calf), and the measures it uses on a specification's panels as
placed: its waist edges, a panel's width at a height, a trousers' crotch height and leg panels.

Dimensions: F faces, M polyline points.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..body.measure import measure
from ..body.types import Body
from ..geometry import polyline_length
from .frames import FRAMES, placed
from .pattern import FREE, WAISTED, Pattern


def waist_edges(pattern: Pattern) -> list:
    """The waist edges, [(panel index, (M, 2) polyline [m])]: the project's ``waist`` label; for
    a specification, the open edges at its top (within 5 cm of its highest point as placed),
    or the top edges of its waistband panels."""
    edges = []
    if pattern.front_view:
        for k, p in enumerate(pattern.panels):
            n = len(p.outline)
            for i, label in enumerate(p.labels):
                if label == "waist":
                    edges.append((k, p.outline[[i, (i + 1) % n]]))
        return edges
    heights = []
    for k, p in enumerate(pattern.panels):
        for e, curve in enumerate(p.curves):
            if p.edge_labels[e] in FREE:
                heights.append((k, e, float(placed(p, curve)[:, 1].min())))
    top = max(y for _, _, y in heights) if heights else 0.0
    return [(k, pattern.panels[k].curves[e]) for k, e, y in heights if y > top - 0.05]


def waist_distance(pattern, face_uv, panel_ids) -> np.ndarray:
    """Distance [m] of each face corner (F * 3,) to its panel's waist edges (inf: none)."""
    corners = face_uv.reshape(-1, 2)
    corner_panel = np.repeat(panel_ids, 3)
    dist = np.full(len(corners), np.inf)
    for k, line in waist_edges(pattern):
        sel = np.flatnonzero(corner_panel == k)
        a, b = line[:-1], line[1:]
        d = b - a
        q = corners[sel]
        t = np.clip(((q[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0, 1)
        near = np.linalg.norm(q[:, None] - (a + t[..., None] * d), axis=-1).min(1)
        dist[sel] = np.minimum(dist[sel], near)
    return dist


GRADE_HIP_EASE = 0.04
"""Least ease [m] round the hips of a graded specification (beyond the contact margin): the
project's own skirts and trousers carry 1-12 cm."""
GRADE_HEM_EASE = 0.01
"""Least ease [m] of a graded trousers' leg below the crotch against the body's calf girth
(beyond the contact margin): a leg narrower than her calf, sewn round her shins in the drape,
cannot hang past it and stays stretched between her hips and her calf."""
GRADE_WAIST_EASE = -0.03
"""Ease [m] of a graded specification's waist edges against the body's waist girth: negative, a
snug band. Anny's body is rigid and the drape's first solve frictionless, so a band that only
meets the girth (the project's own patterns' zero ease) slides down the torso under a heavy
skirt until its stretch lets it hold (2.3-3.2 cm on five of the nine lowest template drapes),
where a real waist's soft tissue gives under the band and friction holds it; 3 cm under the
girth holds all 28 graded template drapes within 2 cm (``bench/waistline.py``, docs/PATTERNS.md)."""


def grade_waist(pattern: Pattern, body: Body, margin: float = 2e-3,
                waist_ease: float = GRADE_WAIST_EASE) -> tuple[Pattern, float]:
    """A specification's skirt or trousers graded to a body's waist, hips and (trousers) rise:
    the garment moved up or down so that its waist edges lie at the body's waist (its designed
    height from then on); a trousers' rise lengthened where it is shorter than the body's (see
    below); and every panel scaled across (its own u axis, heights kept) by a factor that
    varies with height: at and above the waist, the one that makes the waist edges' total
    length the body's waist girth plus ``waist_ease`` (:data:`GRADE_WAIST_EASE`); at and below
    the body's hip line, the larger of that and the one that makes the pattern's girth there
    the body's hip girth plus the contact margin all round and :data:`GRADE_HIP_EASE`; linear in
    between (edges crossing that band are subdivided so they follow it). Each panel is scaled
    about its point nearest the body's vertical axis. Returns (the graded pattern, the waist's
    scale).

    The rise: a trousers' crotch point is the top of each leg panel's innermost stitched edge
    (its inseam, :func:`crotch_height`); where it lies above the body's crotch height
    (:attr:`~warpgarment.body.measure.Measurements.crotch_y`, with its ease) once the waist is at
    the body's, every panel's part between the waist and the crotch is stretched vertically by
    the ratio of the two rises and what lies below it moved down with it (the inseam keeps its
    length), so the crotch seam does not pull the waist down into the body's crotch. A longer
    rise (a dropped crotch) is the design's and kept.

    The legs: below the body's crotch, a trousers' leg (its panels at least 20 cm tall on one
    side of the centre plane) is widened, where the factor above would leave it narrower, to
    the body's calf girth plus the contact margin all round and :data:`GRADE_HEM_EASE` (its
    girth taken no lower than the top of its hem); sewn round the shins, a narrower leg cannot
    hang past the calf and stays stretched between hips and calf. ``design["graded_hem"]``
    records the largest widening, where there is one.

    Templates are drafted for their generator's body, and where their waist sits on it differs
    between templates (their waistbands' tops lie 5 cm above their skirts'); this is the
    pattern-maker's grading to another size: with the waist's factor alone (x0.855 for the
    trousers templates), trousers drafted for a body whose hips are narrower for its waist
    than Anny's were stretched 9-18% across her hips and thighs."""
    if pattern.front_view or pattern.category not in WAISTED:
        raise ValueError(f"pattern {pattern.category}: only a specification's skirt or trousers "
                         "is graded to the waist")
    edges = waist_edges(pattern)
    if not edges:
        raise ValueError(f"pattern {pattern.category}: no waist edge to grade by")
    length = sum(polyline_length(line) for _, line in edges)
    height = float(np.median([placed(pattern.panels[k], line)[:, 1].mean()
                              for k, line in edges]))
    m = measure(body)
    rise = 1.0
    crotch = crotch_height(pattern) if pattern.category == "trousers" else None
    if crotch is not None and height - crotch > 0.05:
        rise = max(1.0, (m.waist_y - m.crotch_y) / (height - crotch))
        if rise > 1.0:
            pattern = _stretched(pattern, crotch, height, rise)
    waist, centre_z = FRAMES.get(pattern.frame, (m.waist_y, m.centre_z))  # in its frame
    hip = waist - (m.waist_y - m.hip_y)
    lift = waist - height
    scale = (m.waist_girth + waist_ease) / length
    around = sum(chord(p, hip - lift) for p in pattern.panels)  # the hip girth as drafted
    hip_scale = scale if around <= 0 else max(
        scale, (m.hip_girth + 2 * np.pi * margin + GRADE_HIP_EASE) / around)

    def factor(y):  # y: heights after the lift
        t = np.clip((waist - y) / max(waist - hip, 1e-6), 0.0, 1.0)
        return scale + t * (hip_scale - scale)

    widen = _LegWidening(pattern, m, waist, lift, factor, margin)
    panels, hem_scale = [], 1.0
    for k, p in enumerate(pattern.panels):
        curves, widened = _graded_curves(p, k, centre_z, (hip - lift, waist - lift), lift,
                                         factor, widen)
        hem_scale = max(hem_scale, widened)
        panels.append(_with_curves(p, curves, translation=p.translation + [0.0, lift, 0.0]))
    design = {**pattern.design, "graded_waist": round(scale, 4),
              "graded_hip": round(float(hip_scale), 4), "graded_rise": round(rise, 4)}
    if widen.legs:
        design["graded_hem"] = round(hem_scale, 4)
    return replace(pattern, panels=tuple(panels), design=design), scale


class _LegWidening:
    """Where :func:`grade_waist` widens a trousers' legs: below the body's crotch (after the
    ``lift``), a leg the waist-to-hip ``factor`` would leave narrower than the body's calf girth
    plus the contact ``margin`` all round and :data:`GRADE_HEM_EASE` gets the factor that makes
    it that wide."""

    def __init__(self, pattern: Pattern, m, waist: float, lift: float, factor, margin: float):
        self.factor = factor
        self.crotch = waist - (m.waist_y - m.crotch_y)
        self.need = m.calf_girth + 2 * np.pi * margin + GRADE_HEM_EASE
        self.legs = {}
        for side, ks in (leg_panels(pattern) if pattern.category == "trousers" else {}).items():
            leg = _Leg(pattern, ks, lift)
            ys = np.arange(self.crotch - 0.01, leg.hem_top, -0.01)
            if len(ys) and np.any(leg.girth(ys) * factor(ys) < self.need):
                self.legs[side] = leg

    def of(self, k: int, y):
        """The scale across of panel ``k`` at heights ``y`` (after the lift)."""
        f = self.factor(y)
        for leg in self.legs.values():
            if k in leg.panels:
                g = leg.girth(y)
                f = np.where((y < self.crotch) & (g > 0),
                             np.maximum(f, self.need / np.maximum(g, 1e-9)), f)
        return f


def _graded_curves(p, k: int, centre_z: float, band: tuple, lift: float, factor,
                   widen: _LegWidening) -> tuple[list, float]:
    """Panel ``k``'s (``p``) edge polylines scaled across by :func:`grade_waist`'s factors, and
    the largest widening of its leg (1: none). Scaled about the panel's point nearest the body's
    vertical axis (a skirt panel's middle, a trouser leg's inner edge), so that no panel grows
    across the body's centre plane into its neighbour's place; edges are subdivided across the
    hip-to-waist ``band`` (before the lift) and a widened leg's, so that they follow them."""
    r, t = np.asarray(p.rotation), np.asarray(p.translation)
    u0 = float(np.clip(r[0, 0] * -t[0] + r[2, 0] * (centre_z - t[2]),
                       p.outline[:, 0].min(), p.outline[:, 0].max()))
    curves, widened = [], 1.0
    for c in p.curves:
        c = _subdivided(p, c, band[0], band[1], step=0.02)
        if any(k in leg.panels for leg in widen.legs.values()):  # follow the widening
            c = _subdivided(p, c, min(leg.hem_top for leg in widen.legs.values()) - lift,
                            widen.crotch - lift, step=0.02)
        y = placed(p, c)[:, 1] + lift
        f = widen.of(k, y)
        widened = max(widened, float(np.max(f / factor(y))))
        curves.append(np.c_[u0 + (c[:, 0] - u0) * f, c[:, 1]])
    return curves, widened


def spec_pattern(spec, body: Body, grade: bool | None = None) -> tuple[Pattern, bool]:
    """A specification's pattern for ``body``: (the pattern, whether it was graded).
    ``grade`` None (the default) grades (:func:`grade_waist`) a skirt or trousers drafted
    elsewhere, for another body (templates sit 6-17 cm below Anny's waist as drafted, and one
    draw of trousers is stretched 7% down its legs), and keeps one this project wrote
    (:attr:`~warpgarment.pattern.spec.PatternSpec.drafted_here`: drafted for Anny); True
    grades it whoever wrote it; False keeps it as drafted."""
    pattern = spec.to_pattern()
    if grade is None:
        grade = pattern.category in WAISTED and not spec.drafted_here
    if grade:
        pattern, _ = grade_waist(pattern, body)
    return pattern, bool(grade)


def leg_panels(pattern: Pattern) -> dict:
    """A trousers' leg panels by side, {+1 / -1: [panel index]}: the panels at least 20 cm
    tall (a waistband is not) on each side of the body's centre plane (their mean x as
    placed)."""
    legs: dict = {}
    for k, p in enumerate(pattern.panels):
        where = placed(p, p.outline)
        if np.ptp(where[:, 1]) >= 0.20:
            legs.setdefault(1 if where[:, 0].mean() > 0 else -1, []).append(k)
    return legs


class _Leg:
    """A trousers' leg (its panels' indices) and its girth as placed, after a ``lift``."""

    def __init__(self, pattern: Pattern, panels: list, lift: float):
        self.pattern, self.panels, self.lift = pattern, panels, lift
        # the top of its hem: per panel, the free edge lowest on average; the highest of their
        # tops. Below it a slanted hem's chords shrink to its lowest corner, not the leg's girth
        tops = []
        for k in panels:
            p = pattern.panels[k]
            free = [placed(p, c)[:, 1] for e, c in enumerate(p.curves)
                    if p.edge_labels[e] in FREE]
            if free:
                tops.append(float(min(free, key=np.mean).max()))
        self.hem_top = (max(tops) if tops else min(
            float(placed(pattern.panels[k], pattern.panels[k].outline)[:, 1].min())
            for k in panels)) + lift

    def girth(self, y) -> np.ndarray:
        """The leg's girth [m] across its panels at heights ``y`` (after the lift; those below
        the top of its hem taken there)."""
        y = np.maximum(np.atleast_1d(np.asarray(y, float)), self.hem_top)
        return np.array([sum(chord(self.pattern.panels[k], yi - self.lift)
                             for k in self.panels) for yi in y])


def _with_curves(panel, curves, **changes):
    """A panel with new edge polylines (one per edge, as ``panel.curves``), its outline and
    per-segment labels rebuilt from them."""
    labels = tuple(label for label, c in zip(panel.edge_labels, curves)
                   for _ in range(len(c) - 1))
    outline = np.concatenate([c[:-1] for c in curves])
    return replace(panel, outline=outline, labels=labels, curves=tuple(curves), **changes)


def crotch_height(pattern: Pattern) -> float | None:
    """A specification's crotch height [m] as placed: the median, over the panels that have
    one, of the top of the panel's inseam. A leg panel is at least 20 cm tall (a waistband is
    not); its inseam starts at its innermost stitched edge at least 5 cm tall (the smallest
    mean distance from the body's centre plane, x = 0) and runs up through the stitched edges
    that follow it within 3 cm of that distance (an inseam drafted in pieces); the crotch
    curve that turns towards the centre seam ends it. None if no panel has such an edge."""
    tops = []
    for p in pattern.panels:
        edges = [placed(p, c) for c in p.curves]
        if np.ptp(np.concatenate(edges)[:, 1]) < 0.20:
            continue
        stitched = [e for e, q in enumerate(edges)
                    if p.edge_labels[e] not in FREE and np.ptp(q[:, 1]) >= 0.05]
        if not stitched:
            continue
        inner = {e: float(np.abs(edges[e][:, 0]).mean()) for e in range(len(edges))}
        e = min(stitched, key=inner.get)
        limit, n, seen = inner[e] + 0.03, len(edges), {e}
        while True:
            q = edges[e]
            # the neighbour at this edge's upper end: the next edge if it ends there, else the
            # previous one
            step = 1 if q[-1, 1] >= q[0, 1] else -1
            f = (e + step) % n
            nxt = edges[f] if step == 1 else edges[f][::-1]
            if (f in seen or p.edge_labels[f] in FREE or inner[f] > limit
                    or nxt[-1, 1] <= nxt[0, 1]):
                break
            e = f
            seen.add(f)
        tops.append(float(edges[e][:, 1].max()))
    return float(np.median(tops)) if tops else None


def _stretched(pattern: Pattern, low: float, high: float, k: float) -> Pattern:
    """A pattern whose panels are stretched vertically (as placed) by ``k`` between the heights
    ``low`` and ``high``, what lies below ``low`` moved down with it and what lies above
    ``high`` kept; panels whose v axis is not vertical as placed are kept."""
    panels = []
    for p in pattern.panels:
        up = float(np.asarray(p.rotation)[1, 1])
        if abs(up) < 0.99:
            panels.append(p)
            continue
        curves = []
        for c in p.curves:
            c = _subdivided(p, c, low, high, step=np.inf)
            y = placed(p, c)[:, 1]
            shift = -(k - 1.0) * (high - np.clip(y, low, high))
            curves.append(np.c_[c[:, 0], c[:, 1] + shift / up])
        panels.append(_with_curves(p, curves))
    return replace(pattern, panels=tuple(panels))


def chord(panel, y: float) -> float:
    """Width [m] of a panel across at height ``y`` as placed (the total length of the
    horizontal line's stretches inside its outline, along its own u axis)."""
    q = panel.outline
    h = placed(panel, q)[:, 1] - y
    h2 = np.roll(h, -1)
    cross = np.flatnonzero((h > 0) != (h2 > 0))
    if len(cross) < 2:
        return 0.0
    a, b = q[cross], np.roll(q, -1, axis=0)[cross]
    t = (h[cross] / (h[cross] - h2[cross]))[:, None]
    u = np.sort((a + t * (b - a))[:, 0])
    return float(np.sum(u[1::2] - u[0::2]))


def _subdivided(panel, curve: np.ndarray, low: float, high: float, step: float) -> np.ndarray:
    """A polyline with a point wherever a segment crosses the heights ``low`` and ``high`` (as
    placed), and each piece between them split into pieces of at most ``step`` [m]."""
    y = placed(panel, curve)[:, 1]
    out = [curve[:1]]
    for i in range(len(curve) - 1):
        a, b, ya, yb = curve[i], curve[i + 1], y[i], y[i + 1]
        cuts = [0.0, 1.0]
        if ya != yb:
            cuts += [t for t in ((low - ya) / (yb - ya), (high - ya) / (yb - ya)) if 0 < t < 1]
        cuts = np.unique(cuts)
        ts = []
        for t0, t1 in zip(cuts[:-1], cuts[1:]):
            mid = ya + 0.5 * (t0 + t1) * (yb - ya)
            n = 1
            if low <= mid <= high:
                n = max(1, int(np.ceil((t1 - t0) * np.linalg.norm(b - a) / step)))
            ts.append(t0 + (t1 - t0) * np.arange(1, n + 1) / n)
        t = np.concatenate(ts)[:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)
