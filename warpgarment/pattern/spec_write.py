"""Writing any pattern in the JSON specification (:func:`to_spec`), so that
:func:`~warpgarment.pattern.spec.read_spec` gives it back and drapes the same garment."""

from __future__ import annotations

import numpy as np

from .frames import REF_CENTRE_Z, REF_WAIST_Y
from .pattern import Pattern
from .spec_edges import euler_of, relative_control


def to_spec(pattern: Pattern, *, name: str | None = None,
            measurements: dict | None = None) -> dict:
    """A pattern in the JSON specification (units: cm; straight edges between its outline's
    points, Bezier edges where it has curves), with its stitches and a 3D placement in the
    templates' frame (:data:`~warpgarment.pattern.frames.REF_WAIST_Y`,
    :data:`~warpgarment.pattern.frames.REF_CENTRE_Z`), so that
    :func:`read_spec` ... ``to_pattern()`` gives it back and drapes the same garment.

    The project's own patterns (panels in the front view, seams paired by label) are written
    with each front panel counter-clockwise and each back panel clockwise (its front faces
    backwards) in the front view, no rotation, and one stitch per pair of seam segments; their
    placement uses the body measurements they were made for (``measurements`` where the
    pattern has none, as a recovered one).
    """
    units = 1.0
    if pattern.front_view:
        panels, edge_of = _front_view_panels(pattern, pattern.measurements or measurements,
                                             units)
    else:
        panels, edge_of = _placed_panels(pattern, pattern.measurements or measurements, units)
    names = [p.name for p in pattern.panels]
    stitches = []
    for st in pattern.seams():
        if st.along and not pattern.front_view:
            raise ValueError(f"pattern {pattern.category}: a stitch whose edges run along each "
                             "other has no specification form between placed panels")
        stitches.append([{"panel": names[k], "edge": int(edge_of(k, e))}
                         for k, e in [st.a, *st.b]])
    out = {"pattern": {"panels": panels, "stitches": stitches},
           "properties": {"curvature_coords": "relative", "normalize_panel_translation": False,
                          "units_in_meter": units},
           "parameters": {}, "parameter_order": []}
    # the mark of a pattern this project wrote: read back as it was written, not graded again
    out["warpgarment"] = {"category": pattern.category, "design": dict(pattern.design or {}),
                          "seed": pattern.seed}
    if name:
        out["name"] = name
    return out


def _placed_panels(pattern: Pattern, m: dict | None, units: float):
    """The panels of a pattern placed by its own 3D placement (a specification's, a gored
    one's), as written: (panels, edge index -> written edge index)."""
    shift = np.zeros(3)
    if pattern.frame == "body":  # placed on the body it was made for: into the frame
        if not m:
            raise ValueError(f"pattern {pattern.category}: no body measurements to place "
                             "its panels by")
        shift = np.array([0.0, m["waist_y"] - REF_WAIST_Y, m["centre_z"] - REF_CENTRE_Z])
    panels: dict = {}
    for p in pattern.panels:
        verts, edges = [], []
        for c in p.curves:
            start = len(verts)
            verts.append(c[0])
            edge = {"endpoints": [start, start + 1]}
            if len(c) > 2:  # a sampled quadratic Bezier: its control point back
                edge["curvature"] = list(relative_control(
                    c[0], c[-1], 2 * c[len(c) // 2] - (c[0] + c[-1]) / 2))
            edges.append(edge)
        edges[-1]["endpoints"][1] = 0
        panels[p.name] = {"vertices": (np.asarray(verts) * units).tolist(), "edges": edges,
                          "translation": ((p.translation - shift) * units).tolist(),
                          "rotation": euler_of(p.rotation)}
    return panels, lambda k, e: e


def _front_view_panels(pattern: Pattern, m: dict | None, units: float):
    """A front-view pattern's panels, as written: each front panel counter-clockwise and each
    back panel clockwise (its front faces backwards), unrotated, in front of or behind the
    torso of the body ``m`` measures; (panels, segment index -> written edge index)."""
    if not m:
        raise ValueError(f"pattern {pattern.category}: no body measurements to place its "
                         "panels by")
    dy = m["waist_y"] - REF_WAIST_Y
    dz = m["centre_z"] - REF_CENTRE_Z
    panels: dict = {}
    for p in pattern.panels:
        n = len(p.outline)
        if p.side > 0:
            order = [(i, (i + 1) % n) for i in range(n)]
        else:  # clockwise: edge j runs from point n - j to point n - j - 1
            order = [((n - j) % n, n - j - 1) for j in range(n)]
        edges = [{"endpoints": [int(a), int(b)]} for a, b in order]
        z = m["centre_z"] + p.side * (m["torso_depth"] / 2 + 0.03) - dz
        panels[p.name] = {"vertices": (p.outline * units).tolist(), "edges": edges,
                          "translation": [0.0, -dy * units, z * units],
                          "rotation": [0.0, 0.0, 0.0]}
    sides = [p.side for p in pattern.panels]
    lengths = [len(p.outline) for p in pattern.panels]
    return panels, lambda k, i: i if sides[k] > 0 else lengths[k] - 1 - i
