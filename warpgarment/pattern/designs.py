"""The design space of the project's own patterns (:func:`~warpgarment.pattern.make_pattern`):
each category's parameter ranges, the widened ranges, and the occasional features of widened
draws."""

from __future__ import annotations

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
              "neckline": (0.02, 0.2), "neck_width": (0.0, 0.07), "vee": (0.0, 1.0)},
    "jacket": {"sleeve": (0.55, 1.0), "length": (0.05, 0.5), "ease": (0.12, 0.3),
               "neckline": (0.06, 0.22), "neck_width": (0.0, 0.05), "closed": (0.0, 1.0)},
    "skirt": {"length": (0.15, 0.92), "flare": (0.0, 2.0), "ease": (0.01, 0.08),
              "waistline": (0.0, 0.035), "hilo": (0.0, 0.25), "slant": (-0.2, 0.2),
              "hanky": (0.0, 0.2)},
    "trousers": {"leg": (0.1, 1.0), "width": (0.0, 0.3), "ease": (0.01, 0.08),
                 "waistline": (0.0, 0.035), "flare": (0.0, 1.0)},
    "dress": {"sleeve": (0.0, 0.8), "length": (0.15, 0.92), "flare": (0.0, 2.0),
              "ease": (0.06, 0.2), "neckline": (0.04, 0.18), "neck_width": (0.0, 0.07),
              "vee": (0.0, 1.0)},
}
"""The widened design space (``make_pattern(..., wide=True)``; every design is checked against
it): skirts and dresses from mini to maxi and from straight to very full, with high-low
(``hilo``: the back's hem longer than the front's at the centre [m]) and asymmetric hems
(``slant``: the hem's +x end higher than its -x end [m]) and handkerchief hems (``hanky``: how
far the hem rises between its points [m]; a two-panel skirt's points hang at the centre front,
the centre back and the sides, a gored one's at each gore's middle); tops from crop (a hem above
the waist) to tunic length, with wider necklines (``neck_width`` [m] added to the neck's half
width) and round to V necklines (``vee``: 0 a quarter ellipse, 1 straight to its depth);
trousers from shorts to full length, skinny to wide, and flared (``flare``: 0 a straight taper to
1 a hem :data:`LEG_FLARE` wider on each side than the straight leg's, the leg taken straight to
the knee); jackets down to mid-thigh, open or closed (``closed``: the share of the front
opening sewn shut from the hem up, as by a zip: 0 open, 1 closed to the neckline; a sewn or an
open piece shorter than :data:`OPENING_MIN` is taken whole). Parameters that
:data:`DESIGN_RANGES` does not draw take :data:`NEUTRAL` there (a trouser leg's ``flare``: 0),
and the features of :data:`WIDE_SHARES` take it in most widened draws."""
NEUTRAL: dict[str, float] = {"hilo": 0.0, "slant": 0.0, "neck_width": 0.0, "hanky": 0.0,
                             "vee": 0.0, "closed": 0.0}
"""The value of a widened design's extra parameter that gives the :data:`DESIGN_RANGES` shape."""
WIDE_SHARES: dict[str, dict[str, float]] = {"skirt": {"hanky": 0.3}, "trousers": {"flare": 0.35},
                                           "shirt": {"vee": 0.4}, "dress": {"vee": 0.4},
                                           "jacket": {"closed": 0.4}}
"""Features a widened draw has only sometimes: the share of seeded draws that keep the drawn
value; the others take the neutral value (0: a straight hem, a straight trouser leg, a round
neckline, an open jacket). Decided after every range is drawn, so that adding one leaves the
others' draws unchanged."""
OPENING_MIN = 0.06
"""The shortest sewn or open piece of a closed jacket's front opening [m]."""
LEG_FLARE = 0.08
"""How far a fully flared trouser leg's hem reaches out beyond the straight leg's on each side
(front view) [m]: the hem's front width grows by twice this, its girth by four times."""
