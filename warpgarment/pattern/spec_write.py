"""Writing any pattern in the JSON specification (:func:`to_spec`), so that
:func:`~warpgarment.pattern.spec.read_spec` gives it back and drapes the same garment."""

from __future__ import annotations

import numpy as np

from .frames import REF_CENTRE_Z, REF_WAIST_Y
from .pattern import FREE, Pattern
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
    panels: dict = {}
    stitches: list = []
    if pattern.stitches is not None:  # a specification's pattern: written back as it is
        shift = np.zeros(3)
        if pattern.frame == "body":  # placed on the body it was made for: into the frame
            m = pattern.measurements or measurements or {}
            if not m:
                raise ValueError(f"pattern {pattern.category}: no body measurements to place "
                                 "its panels by")
            shift = np.array([0.0, m["waist_y"] - REF_WAIST_Y, m["centre_z"] - REF_CENTRE_Z])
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
            rot = euler_of(p.rotation)
            panels[p.name] = {"vertices": (np.asarray(verts) * units).tolist(), "edges": edges,
                              "translation": ((p.translation - shift) * units).tolist(),
                              "rotation": rot}
        for st in pattern.stitches:
            refs = [st.a] + list(st.b)
            stitches.append([{"panel": pattern.panels[k].name, "edge": int(e)}
                             for k, e in refs])
    else:
        m = pattern.measurements or measurements
        if not m:
            raise ValueError(f"pattern {pattern.category}: no body measurements to place its "
                             "panels by")
        dy = m["waist_y"] - REF_WAIST_Y
        dz = m["centre_z"] - REF_CENTRE_Z
        seams: dict = {}
        for k, p in enumerate(pattern.panels):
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
            for i, label in enumerate(p.labels):
                if label not in FREE:
                    edge = i if p.side > 0 else n - 1 - i
                    seams.setdefault(label, {}).setdefault(p.name, []).append(edge)
        for label, by_panel in seams.items():
            if len(by_panel) != 2:
                raise ValueError(f"pattern {pattern.category}: seam {label!r} is on "
                                 f"{len(by_panel)} panels; a seam joins exactly two")
            (pa, ea), (pb, eb) = by_panel.items()
            for a, b in zip(ea, eb):
                stitches.append([{"panel": pa, "edge": a}, {"panel": pb, "edge": b}])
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
