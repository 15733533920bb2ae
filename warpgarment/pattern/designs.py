"""The design space of the project's own patterns (:func:`~warpgarment.pattern.make_pattern`):
each category's parameter ranges, the widened ranges, and the occasional features of widened
draws."""

from __future__ import annotations

import numpy as np

# design parameter ranges per category: name -> (low, high), drawn uniformly by seed
DESIGN_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "shirt": {"sleeve": (0.0, 1.0), "length": (0.05, 0.35), "ease": (0.06, 0.24),
              "neckline": (0.03, 0.14)},
    "jacket": {"sleeve": (0.55, 1.0), "length": (0.05, 0.35), "ease": (0.12, 0.3),
               "neckline": (0.06, 0.2)},
    "skirt": {"length": (0.28, 0.85), "flare": (0.0, 1.0), "ease": (0.01, 0.08),
              "waistline": (0.0, 0.035)},
    "trousers": {"leg": (0.15, 1.0), "width": (0.04, 0.2), "ease": (0.01, 0.08),
                 "waistline": (0.0, 0.035)},
    "dress": {"sleeve": (0.0, 0.8), "length": (0.3, 0.85), "flare": (0.0, 1.0),
              "ease": (0.06, 0.2), "neckline": (0.04, 0.15)},
}
"""Documented ranges of the design parameters (lengths in metres, fractions in [0, 1]):
sleeve: fraction of the arm covered (0 = sleeveless); length: hem below the waist; ease: extra
girth (for skirts and trousers at the hips; their waistband is snug); neckline: front neckline
depth; flare: 0 pencil to 1 very full; waistline: how far below the natural waist the waistband
sits (at most 3.5 cm: a snug band lower down, near the hips' widest girth, has nothing below it
to hold it, and slides down the legs when draped); leg: fraction of the leg covered (shorts to
long); width: extra leg girth."""


WIDE_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "shirt": {"sleeve": (0.0, 1.0), "length": (-0.08, 0.55), "ease": (0.04, 0.3),
              "neckline": (0.02, 0.2), "neck_width": (0.0, 0.07), "vee": (0.0, 1.0),
              "sleeve_room": (-0.02, 0.07), "bell": (0.0, 0.3)},
    "jacket": {"sleeve": (0.55, 1.0), "length": (0.05, 0.5), "ease": (0.12, 0.3),
               "neckline": (0.06, 0.22), "neck_width": (0.0, 0.05), "closed": (0.0, 1.0)},
    "skirt": {"length": (0.15, 0.92), "flare": (0.0, 2.0), "ease": (0.01, 0.08),
              "waistline": (0.0, 0.035), "hilo": (0.0, 0.25), "slant": (-0.2, 0.2),
              "hanky": (0.0, 0.2), "gather": (0.0, 1.0)},
    "trousers": {"leg": (0.1, 1.0), "width": (0.0, 0.3), "ease": (0.01, 0.08),
                 "waistline": (0.0, 0.035), "flare": (0.0, 1.0)},
    "dress": {"sleeve": (0.0, 0.8), "length": (0.15, 0.92), "flare": (0.0, 2.0),
              "ease": (0.06, 0.2), "neckline": (0.04, 0.18), "neck_width": (0.0, 0.07),
              "vee": (0.0, 1.0), "gather": (0.0, 1.0)},
}
"""The widened design space (``make_pattern(..., wide=True)``; every design is checked against
it): skirts and dresses from mini to maxi and from straight to very full, with high-low
(``hilo``: the back's hem longer than the front's at the centre [m]) and asymmetric hems
(``slant``: the hem's +x end higher than its -x end [m]) and handkerchief hems (``hanky``: how
far the hem rises between its points [m]; a two-panel skirt's points hang at the centre front,
the centre back and the sides, a gored one's at each gore's middle) and gathered waists
(``gather``: how much longer the skirt's top edge is than its waistband, a share of the band's
length: 0 a plain skirt with the band as its top strip, 1 twice the band's length gathered into
a band panel of its own, :data:`~warpgarment.pattern.pattern.WAISTBAND_WIDTH` tall; a dress's
gores (two, in a dress drawn in two panels) gathered into its bodice at the waist); tops from
crop (a hem above the waist) to tunic length, with wider necklines (``neck_width`` [m] added to
the neck's half width) and round to V necklines (``vee``: 0 a quarter ellipse, 1 straight to
its depth), sleeves close to the arm or loose with a lower armhole (``sleeve_room`` [m]: how much
farther the underarm line lies from the arm) and belled (``bell``: the underarm line's downward
slope towards the cuff, a tangent); trousers from shorts to full length, skinny to wide, and
flared (``flare``: 0 a straight taper to 1 a hem :data:`LEG_FLARE` wider on each side than the
straight leg's, the leg taken straight to the knee); jackets down to mid-thigh, open or closed
(``closed``: the share of the front opening sewn shut from the hem up, as by a zip: 0 open, 1
closed to the neckline; a sewn or an open piece shorter than :data:`OPENING_MIN` is taken
whole). Parameters that :data:`DESIGN_RANGES` does not draw take :data:`NEUTRAL` there (a
trouser leg's ``flare``: 0), and the features of :data:`WIDE_SHARES` and :data:`LATE_SHARES`
take it in most widened draws."""
NEUTRAL: dict[str, float] = {"hilo": 0.0, "slant": 0.0, "neck_width": 0.0, "hanky": 0.0,
                             "vee": 0.0, "closed": 0.0, "gather": 0.0, "sleeve_room": 0.0,
                             "bell": 0.0}
"""The value of a widened design's extra parameter that gives the :data:`DESIGN_RANGES` shape."""
WIDE_SHARES: dict[str, dict[str, float]] = {"skirt": {"hanky": 0.3}, "trousers": {"flare": 0.35},
                                           "shirt": {"vee": 0.4}, "dress": {"vee": 0.4},
                                           "jacket": {"closed": 0.4}}
"""Features a widened draw has only sometimes: the share of seeded draws that keep the drawn
value; the others take the neutral value (0: a straight hem, a straight trouser leg, a round
neckline, an open jacket). Decided after every range is drawn, so that adding one leaves the
others' draws unchanged."""
LATE_SHARES: dict[str, dict[str, float]] = {"skirt": {"gather": 0.25}, "dress": {"gather": 0.25},
                                           "shirt": {"sleeve_room": 0.6, "bell": 0.4}}
"""Occasional features added after the others: each value, and whether a draw keeps it (the
share of seeded widened draws that do), is drawn after every value and share above, so that
adding them left every earlier draw of a seed as it was."""
OPENING_MIN = 0.06
"""The shortest sewn or open piece of a closed jacket's front opening [m]."""
LEG_FLARE = 0.08
"""How far a fully flared trouser leg's hem reaches out beyond the straight leg's on each side
(front view) [m]: the hem's front width grows by twice this, its girth by four times."""


def draw_design(category: str, seed: int | None, wide: bool, design: dict) -> dict:
    """The design parameters of a pattern: each one not in ``design`` drawn by ``seed`` from its
    range (:data:`WIDE_RANGES` when ``wide``, else :data:`DESIGN_RANGES`; the range's middle
    when seed is None), the occasional features (:data:`WIDE_SHARES`, :data:`LATE_SHARES`) kept
    in their share of seeded widened draws. Every value is checked against
    :data:`WIDE_RANGES`."""
    if category not in DESIGN_RANGES:
        raise ValueError(f"category {category!r}: expected one of {list(DESIGN_RANGES)}")
    allowed = WIDE_RANGES[category]
    ranges = allowed if wide else DESIGN_RANGES[category]
    unknown = sorted(set(design) - set(allowed))
    if unknown:
        raise ValueError(f"design: unknown parameter(s) {unknown} for {category}; expected "
                         f"{sorted(allowed)}")
    rng = np.random.default_rng(seed)
    late = LATE_SHARES.get(category, {}) if wide else {}

    def value(name):  # drawn whether or not given: the same stream
        lo, hi = ranges[name]
        drawn = float(rng.uniform(lo, hi)) if seed is not None else (lo + hi) / 2
        return float(design.get(name, drawn))

    values = {name: value(name) for name in ranges if name not in late}  # in a fixed order
    shares = WIDE_SHARES.get(category, {}) if wide else {}
    for name, share in list(shares.items()) + list(late.items()):
        if name in late:
            values[name] = value(name)
        if seed is not None:
            keep = rng.uniform() < share  # drawn whether or not given: the same stream
            if not keep and name not in design:
                values[name] = 0.0
    for name in allowed:  # the extra parameters given to a design of the standard ranges
        if name not in values and name in design:
            values[name] = float(design[name])
    for name, v in values.items():
        lo, hi = allowed[name]
        if not lo <= v <= hi:
            raise ValueError(f"design: {name}={v} is outside its range [{lo}, {hi}]")
    return values
