"""Sewing patterns in the JSON specification of the public sewing-pattern datasets.

The NeurIPS 2021 "Dataset of 3D Garments with Sewing Patterns" (Korosteleva and Lee), its
generator's templates and GarmentCode's data write one format: ``pattern.panels`` (per panel 2D
``vertices``, a closed loop of directed ``edges`` that are straight or quadratic Bezier curves with
a ``curvature`` control point (GarmentCode's newer files: a curvature object, quadratic, cubic or a
circular arc, :data:`~warpgarment.pattern.spec_edges.CURVES`), and a 3D placement: ``translation``
and XYZ Euler ``rotation`` in degrees), ``pattern.stitches`` (pairs, or one-to-many groups, of
``{"panel", "edge"}`` references), ``properties`` (``units_in_meter``, ``curvature_coords``:
``relative`` or ``absolute``) and, for templates, ``parameters`` / ``parameter_order`` (``length``,
``additive_length`` and ``curve`` parameters with ranges) and ``constraints`` /
``constraint_order`` (``length_equality``).

:func:`read_spec` reads and checks one (a file, or a parsed dict); :class:`PatternSpec` gives
edges and outlines in metres, sampled to a spacing, each panel's placement, the template's
parameters applied (:meth:`PatternSpec.with_values`, :meth:`PatternSpec.varied` by a seed within
the template's own ranges) and the specification back as a dict (:meth:`PatternSpec.to_dict`).
:meth:`PatternSpec.to_pattern` gives the pattern the pipeline meshes, sews and drapes
(:func:`warpgarment.garment.drape`, placed on the body by
:func:`warpgarment.sewing.place`); :func:`~warpgarment.pattern.spec_write.to_spec`
writes any pattern back. The edge curves and rotations are :mod:`.spec_edges`'.

Conventions read from the format's documentation (``docs/template_spec_with_comments.json`` of
the generator's repository): a relative control point ``(a, b)`` sits at
``start + a (end - start) + b perp(end - start)``, ``perp`` the edge turned 90 degrees
counter-clockwise; a ``length`` parameter scales its (meta-)edges along their own direction or
``along``, moving the ``end``, the ``start`` or ``both`` ends; an ``additive_length`` one adds its
value [spec units] to that length; a ``curve`` parameter scales the control points' relative
coordinates (a scalar value: the perpendicular one only); ``length_equality`` sets every listed
(meta-)edge to their mean length.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import polygon_area, self_intersection
from ..io import read_json_file
from .pattern import Panel, Pattern, Stitch
from .spec_edges import (CURVES, Edge, absolute_control, bezier, circular_arc, cubic, euler_xyz,
                         relative_control)

STITCH_MAX_RATIO = 4.0
"""Largest ratio of the lengths of two stitched sides (longest / shortest); a larger one is
refused. A longer side is gathered into the shorter: the shared waistband templates gather a
skirt into its waistband x2.22 at their own values and up to x3.97 over 50 seeds within their
ranges; the other templates' stitched sides match to 0.6%."""

BEZIER_SAMPLES = 65
"""Points per curved edge (odd: the middle one is the curve at t = 1/2)."""


class SpecError(ValueError):
    """A specification that cannot be read: the message names the panel, edge or key."""


@dataclass(frozen=True)
class SpecPanel:
    name: str
    vertices: np.ndarray
    """(N, 2) float [spec units]."""
    edges: tuple[Edge, ...]
    translation: np.ndarray
    """(3,) [spec units]."""
    rotation: np.ndarray
    """(3,) XYZ Euler angles [deg]."""


@dataclass(frozen=True)
class PatternSpec:
    """A checked specification; lengths in its own units unless a method says metres."""

    panels: dict
    """name -> :class:`SpecPanel`, in the file's order."""
    stitches: tuple
    """Each a tuple of (panel name, edge index): two for a pair, more for one-to-many."""
    units_in_meter: float
    parameters: dict
    parameter_order: tuple
    constraints: dict
    constraint_order: tuple
    properties: dict
    source: str = "spec"
    drafted_here: bool = False
    """Written by this project (:func:`to_spec`, its ``warpgarment`` block): drafted for the
    Anny body (or written as it was draped), so not graded to it by default."""
    category: str | None = None
    """The category that block records (else :meth:`to_pattern` reads one from the name)."""
    curvature_objects: bool = False
    """The file wrote curvatures as GarmentCode's objects (:data:`CURVES`); :meth:`to_dict`
    writes them back the same way."""

    # --- geometry -------------------------------------------------------------------------
    def edge_points(self, panel: str, edge: int, samples: int = BEZIER_SAMPLES) -> np.ndarray:
        """Points along an edge from its start to its end [spec units], (samples, 2) for a
        curve, (2, 2) for a straight edge."""
        p = self.panels[panel]
        e = p.edges[edge]
        p0, p1 = p.vertices[e.start], p.vertices[e.end]
        t = np.linspace(0.0, 1.0, samples)
        if e.arc is not None:
            out = circular_arc(p0, p1, *e.arc, t)
            out[0], out[-1] = p0, p1
            return out
        if e.control is None:
            return np.stack([p0, p1])
        c = absolute_control(p0, p1, e.control)
        if e.control2 is not None:
            return cubic(p0, c, absolute_control(p0, p1, e.control2), p1, t)
        return bezier(p0, c, p1, t)

    def edge_length(self, panel: str, edge: int) -> float:
        """Length of an edge [m]."""
        pts = self.edge_points(panel, edge)
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) / self.units_in_meter

    def outline(self, panel: str, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """The panel's closed outline [m] sampled so that no step is longer than ``spacing``
        [m] (corners kept), and the edge of each point's following segment: (P, 2), (P,)."""
        if not spacing > 0:
            raise ValueError(f"spacing {spacing!r}: expected a positive length [m]")
        p = self.panels[panel]
        points, owner = [], []
        for k in range(len(p.edges)):
            dense = self.edge_points(panel, k, max(BEZIER_SAMPLES, 2)) / self.units_in_meter
            seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
            arc = np.concatenate([[0.0], np.cumsum(seg)])
            n = max(1, int(math.ceil(arc[-1] / spacing)))
            at = np.linspace(0.0, arc[-1], n + 1)[:-1]
            pts = np.stack([np.interp(at, arc, dense[:, j]) for j in range(2)], axis=1)
            points.append(pts)
            owner.append(np.full(len(pts), k))
        return np.concatenate(points), np.concatenate(owner)

    def placement(self, panel: str) -> tuple[np.ndarray, np.ndarray]:
        """The panel's 3D placement: rotation (3, 3) and translation [m] (3,); a 2D point (u, v)
        of the panel [m] lands at ``R @ (u, v, 0) + t``."""
        p = self.panels[panel]
        return euler_xyz(p.rotation), p.translation / self.units_in_meter

    @property
    def area(self) -> float:
        """Total panel area [m^2] (outlines sampled at 5 mm)."""
        total = 0.0
        for name in self.panels:
            q, _ = self.outline(name, 0.005)
            total += abs(polygon_area(q))
        return total

    # --- parameters -----------------------------------------------------------------------
    def with_values(self, values: dict) -> PatternSpec:
        """The pattern with some parameters set to new values (name -> value; a ``curve``
        parameter takes a pair or a scalar), applied in ``parameter_order`` from the current
        values, then the constraints in ``constraint_order``."""
        unknown = sorted(set(values) - set(self.parameters))
        if unknown:
            raise SpecError(f"{self.source}: no parameter {unknown[0]!r} (it has "
                            f"{', '.join(self.parameters) or 'none'})")
        verts = {n: p.vertices.copy() for n, p in self.panels.items()}
        edges = {n: list(p.edges) for n, p in self.panels.items()}
        params = copy.deepcopy(self.parameters)
        order = list(self.parameter_order) + [n for n in self.parameters
                                              if n not in self.parameter_order]
        for name in order:
            if name not in values:
                continue
            par = params[name]
            kind, old, new = par["type"], par["value"], values[name]
            for inf in par["influence"]:
                panel = inf["panel"]
                for item in inf["edge_list"]:
                    if kind == "curve":
                        _scale_curve(edges[panel], item, old, new)
                    elif kind == "length":
                        _extend(verts[panel], edges[panel], item, ratio=float(new) / float(old))
                    else:  # additive_length
                        _extend(verts[panel], edges[panel], item,
                                add=float(new) - float(old))
            par["value"] = new
        corder = list(self.constraint_order) + [n for n in self.constraints
                                                if n not in self.constraint_order]
        for name in corder:
            _equalise(verts, edges, self.constraints[name])
        panels = {n: SpecPanel(n, verts[n], tuple(edges[n]), p.translation, p.rotation)
                  for n, p in self.panels.items()}
        out = PatternSpec(panels, self.stitches, self.units_in_meter, params,
                          self.parameter_order, self.constraints, self.constraint_order,
                          self.properties, self.source, self.drafted_here, self.category,
                          self.curvature_objects)
        out.check()
        return out

    def varied(self, seed: int) -> PatternSpec:
        """The template with every parameter drawn uniformly within its own range (seeded)."""
        rng = np.random.default_rng(seed)
        values = {}
        for name, par in self.parameters.items():
            rng_ = np.asarray(par["range"], float)
            if par["type"] == "curve" and rng_.ndim == 2:
                values[name] = [float(rng.uniform(lo, hi)) for lo, hi in rng_]
            else:
                values[name] = float(rng.uniform(rng_[0], rng_[1]))
        return self.with_values(values)

    # --- to the pattern pipeline -----------------------------------------------------------
    def to_pattern(self, category: str | None = None) -> Pattern:
        """The pattern to mesh, sew and drape: one :class:`~warpgarment.pattern.Panel` per
        panel in its own frame [m] with its edges' polylines (``curves``: curved edges at
        :data:`BEZIER_SAMPLES` points), its placement in the generator's frame, and one
        :class:`~warpgarment.pattern.pattern.Stitch` per stitch. Stitched edges are labelled
        ``stitch_<i>``, the others ``open``. ``category`` defaults to the one the file
        records (:attr:`category`), else one read from the source's name (skirt, trousers,
        dress, jumpsuit, jacket, shirt) or "garment"."""
        names = list(self.panels)
        label = {}
        for i, refs in enumerate(self.stitches):
            for ref in refs:
                label[ref] = f"stitch_{i}"
        panels = []
        normalize = bool(self.properties.get("normalize_panel_translation", False))
        for name in names:
            p = self.panels[name]
            curves = [self.edge_points(name, k) / self.units_in_meter
                      for k in range(len(p.edges))]
            rotation, translation = self.placement(name)
            if normalize:  # the format's option: the panel's origin at its vertices' centre
                centre = (p.vertices.max(0) + p.vertices.min(0)) / 2 / self.units_in_meter
                curves = [c - centre for c in curves]
                translation = translation + np.array([centre[0], centre[1], 0.0])
            outline = np.concatenate([c[:-1] for c in curves])
            labels = tuple(label.get((name, k), "open") for k, c in enumerate(curves)
                           for _ in range(len(c) - 1))
            side = 1 if polygon_area(outline) > 0 else -1
            panels.append(Panel(name, outline, labels, side, tuple(curves), rotation,
                                 translation))
        stitches = tuple(Stitch((names.index(refs[0][0]), refs[0][1]),
                                tuple((names.index(q), e) for q, e in refs[1:]))
                         for refs in self.stitches)
        design = {n: par["value"] for n, par in self.parameters.items()}
        newer = self.curvature_objects  # GarmentCode's own files: its frame
        return Pattern(category or self.category or category_of(self.source), design,
                       tuple(panels), None, {},
                       stitches=stitches, frame="garmentcode" if newer else "spec")

    # --- checks and export ----------------------------------------------------------------
    def check(self) -> None:
        """Raise :class:`SpecError` naming the panel/edge for: a zero-length edge, an edge
        loop that is not closed, a self-intersecting outline, stitched sides whose lengths are
        more than :data:`STITCH_MAX_RATIO` apart."""
        for name, p in self.panels.items():
            for k, e in enumerate(p.edges):
                nxt = p.edges[(k + 1) % len(p.edges)]
                if e.end != nxt.start:
                    raise SpecError(f"{self.source}: panel {name!r} edge {k}: ends at vertex "
                                    f"{e.end}, the next edge starts at {nxt.start} (the edges "
                                    "must form one closed loop)")
                if self.edge_length(name, k) < 1e-6:
                    raise SpecError(f"{self.source}: panel {name!r} edge {k}: zero length")
            pts, owner = self.outline(name, 0.01)
            hit = self_intersection(pts)
            if hit is not None:
                raise SpecError(f"{self.source}: panel {name!r}: its outline crosses itself "
                                f"(edges {owner[hit[0]]} and {owner[hit[1]]})")
        seen: dict = {}
        for s, refs in enumerate(self.stitches):
            for ref in refs:
                if ref in seen:
                    raise SpecError(f"{self.source}: panel {ref[0]!r} edge {ref[1]}: in stitches "
                                    f"{seen[ref]} and {s} (an edge is sewn once)")
                seen[ref] = s
        for refs in self.stitches:
            lengths = [self.edge_length(p, e) for p, e in refs]
            a, b = lengths[0], float(sum(lengths[1:]))  # one edge to one, or to many
            if max(a, b) / min(a, b) > STITCH_MAX_RATIO:
                desc = " and ".join(f"panel {p!r} edge {e}" for p, e in refs)
                raise SpecError(f"{self.source}: stitch of {desc}: lengths {a * 100:.1f} and "
                                f"{b * 100:.1f} cm, more than x{STITCH_MAX_RATIO:g} apart")

    def to_dict(self) -> dict:
        """The specification as the format writes it (relative control points)."""
        panels = {}
        for n, p in self.panels.items():
            edges = []
            for e in p.edges:
                d = {"endpoints": [int(e.start), int(e.end)]}
                if e.arc is not None:
                    d["curvature"] = {"type": "circle", "params": [
                        float(e.arc[0]), int(bool(e.arc[1])), int(bool(e.arc[2]))]}
                elif e.control2 is not None:
                    d["curvature"] = {"type": "cubic", "params": [list(map(float, e.control)),
                                                                  list(map(float, e.control2))]}
                elif e.control is not None:
                    pair = [float(e.control[0]), float(e.control[1])]
                    d["curvature"] = ({"type": "quadratic", "params": [pair]}
                                      if self.curvature_objects else pair)
                edges.append(d)
            panels[n] = {"vertices": p.vertices.tolist(), "edges": edges,
                         "translation": p.translation.tolist(),
                         "rotation": p.rotation.tolist()}
        stitches = [[{"panel": p, "edge": int(e)} for p, e in refs] for refs in self.stitches]
        props = {**self.properties, "curvature_coords": "relative",
                 "units_in_meter": self.units_in_meter}
        out = {"pattern": {"panels": panels, "stitches": stitches}, "properties": props}
        if self.parameters:
            out["parameters"] = copy.deepcopy(self.parameters)
            out["parameter_order"] = list(self.parameter_order)
        if self.constraints:
            out["constraints"] = copy.deepcopy(self.constraints)
            out["constraint_order"] = list(self.constraint_order)
        return out


def category_of(source: str) -> str:
    """The category a specification file's name says (skirt, pants/trousers, dress, jumpsuit,
    jacket, tee/shirt/top), else "garment"."""
    name = Path(str(source)).stem.lower()
    for key, category in (("jumpsuit", "jumpsuit"), ("dress", "dress"), ("skirt", "skirt"),
                          ("pant", "trousers"), ("trouser", "trousers"), ("jacket", "jacket"),
                          ("tee", "shirt"), ("shirt", "shirt"), ("top", "shirt")):
        if key in name:
            return category
    return "garment"


# --- parameter application ---------------------------------------------------------------
def _meta_vertices(edges, ident) -> list[int]:
    """Vertex ids along a (meta-)edge: an edge id, or a list of consecutive edge ids."""
    ids = ident if isinstance(ident, list) else [ident]
    out = [edges[ids[0]].start]
    for k in ids:
        out.append(edges[k].end)
    return out


def _extend(verts, edges, item, *, ratio: float | None = None, add: float | None = None):
    """Scale (``ratio``) or lengthen (``add`` [spec units]) a (meta-)edge along its direction or
    ``along``, moving its ``end``, ``start`` or ``both`` ends; inner vertices move in
    proportion."""
    ids = _meta_vertices(edges, item["id"])
    pts = verts[ids]
    direction = item.get("direction", "both")
    if "along" in item:
        axis = np.asarray(item["along"], float)
    else:
        axis = pts[-1] - pts[0]
    norm = np.linalg.norm(axis)
    if norm == 0:
        return
    axis = axis / norm
    if direction == "end":
        pivot = pts[0]
    elif direction == "start":
        pivot = pts[-1]
    else:
        pivot = 0.5 * (pts[0] + pts[-1])
    proj = (pts - pivot) @ axis
    if add is not None:
        span = abs(float((pts[-1] - pts[0]) @ axis))
        if span == 0:
            return
        ratio = (span + add) / span
    moved = pts + np.outer((ratio - 1.0) * proj, axis)
    # a vertex shared by two listed (meta-)edges moves once per listing, as the format does
    verts[ids] = moved


def _scale_curve(edges, k, old, new):
    e = edges[k]
    if e.control is None:
        return
    old2 = np.broadcast_to(np.asarray(old, float), (2,)) if np.ndim(old) else np.array([1.0, old])
    new2 = np.broadcast_to(np.asarray(new, float), (2,)) if np.ndim(new) else np.array([1.0, new])
    scale = np.divide(new2, old2, out=np.ones(2), where=old2 != 0)
    second = None if e.control2 is None else (e.control2[0] * scale[0], e.control2[1] * scale[1])
    edges[k] = Edge(e.start, e.end, (e.control[0] * scale[0], e.control[1] * scale[1]), second)


def _equalise(verts, edges, constraint):
    if constraint.get("type") != "length_equality":
        raise SpecError(f"constraint type {constraint.get('type')!r}: only length_equality is "
                        "supported")
    items = [(inf["panel"], item) for inf in constraint["influence"]
             for item in inf["edge_list"]]

    def length(panel, item):
        ids = _meta_vertices(edges[panel], item["id"])
        pts = verts[panel][ids]
        if "along" in item:
            a = np.asarray(item["along"], float)
            return abs(float((pts[-1] - pts[0]) @ (a / np.linalg.norm(a))))
        return float(np.linalg.norm(pts[-1] - pts[0]))

    lengths = [length(p, it) for p, it in items]
    mean = float(np.mean(lengths))
    for (p, it), n in zip(items, lengths):
        if n > 0:
            _extend(verts[p], edges[p], it, ratio=mean / n)


# --- reading -----------------------------------------------------------------------------
def _need(d, key, where):
    if not isinstance(d, dict) or key not in d:
        raise SpecError(f"{where}: missing key {key!r}")
    return d[key]


def _finite(values, where, shape=None) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(f"{where}: expected numbers, got {values!r}") from None
    if shape is not None and (a.ndim != len(shape) or any(
            s is not None and a.shape[k] != s for k, s in enumerate(shape))):
        raise SpecError(f"{where}: expected shape {tuple('N' if s is None else s for s in shape)}"
                        f", got {a.shape}")
    if not np.isfinite(a).all():
        raise SpecError(f"{where}: not finite (NaN or inf)")
    return a


def _curvature(raw, ends, p0, p1, absolute: bool, where: str) -> Edge:
    """An edge's curvature, as the older format writes it (a control point) or as a
    GarmentCode object (:data:`CURVES`)."""
    def point(c, what):
        c = _finite(c, f"{where} {what}", (2,))
        return relative_control(p0, p1, c) if absolute else (float(c[0]), float(c[1]))

    if not isinstance(raw, dict):
        return Edge(ends[0], ends[1], point(raw, "curvature"))
    kind = raw.get("type")
    params = raw.get("params")
    if kind not in CURVES:
        raise SpecError(f"{where}: curvature type {kind!r}: expected one of {list(CURVES)}")
    if not isinstance(params, list):
        raise SpecError(f"{where}: curvature params {params!r}: expected a list")
    if kind == "quadratic":
        if len(params) != 1:
            raise SpecError(f"{where}: a quadratic curvature has one control point, got "
                            f"{len(params)}")
        return Edge(ends[0], ends[1], point(params[0], "curvature control"))
    if kind == "cubic":
        if len(params) != 2:
            raise SpecError(f"{where}: a cubic curvature has two control points, got "
                            f"{len(params)}")
        return Edge(ends[0], ends[1], point(params[0], "curvature control"),
                    point(params[1], "curvature control"))
    if len(params) != 3:
        raise SpecError(f"{where}: a circle curvature is [radius, large-arc, sweep], got "
                        f"{params!r}")
    radius = _finite(params[0], f"{where} circle radius")
    if not radius > 0:
        raise SpecError(f"{where}: circle radius {float(radius)!r}: expected > 0")
    if float(radius) < 0.5 * float(np.linalg.norm(p1 - p0)) * (1 - 1e-6):
        raise SpecError(f"{where}: circle radius {float(radius):g} is shorter than half the "
                        f"edge ({float(np.linalg.norm(p1 - p0)) / 2:g})")
    return Edge(ends[0], ends[1], arc=(float(radius), bool(params[1]), bool(params[2])))


def read_spec(spec, *, source: str | None = None) -> PatternSpec:
    """Read and check a specification: a path to its JSON file, or the parsed dict."""
    if isinstance(spec, (str, Path)):
        path = Path(spec)
        source = source or str(path)
        spec = read_json_file(path, source, SpecError)
    source = source or "spec"
    pattern = _need(spec, "pattern", source)
    raw_panels = _need(pattern, "panels", f"{source}: pattern")
    if not isinstance(raw_panels, dict) or not raw_panels:
        raise SpecError(f"{source}: pattern.panels: expected a non-empty object of panels")
    props = dict(spec.get("properties", {}))
    units = float(props.get("units_in_meter", 100.0))
    if not (math.isfinite(units) and units > 0):
        raise SpecError(f"{source}: properties.units_in_meter {units!r}: expected > 0")
    absolute = props.get("curvature_coords", "relative") == "absolute"
    panels = {}
    objects = False
    for name, raw in raw_panels.items():
        where = f"{source}: panel {name!r}"
        verts = _finite(_need(raw, "vertices", where), f"{where} vertices", (None, 2))
        if len(verts) < 3:
            raise SpecError(f"{where}: {len(verts)} vertices, a panel needs at least 3")
        raw_edges = _need(raw, "edges", where)
        if not isinstance(raw_edges, list) or len(raw_edges) < 2:
            raise SpecError(f"{where}: edges: expected a list of at least 2 edges")
        edges = []
        for k, e in enumerate(raw_edges):
            ew = f"{where} edge {k}"
            ends = _need(e, "endpoints", ew)
            if (not isinstance(ends, list) or len(ends) != 2
                    or not all(isinstance(v, int) for v in ends)):
                raise SpecError(f"{ew}: endpoints {ends!r}: expected two vertex ids")
            if not all(0 <= v < len(verts) for v in ends):
                raise SpecError(f"{ew}: endpoints {ends}: the panel has {len(verts)} vertices")
            if ends[0] == ends[1]:
                raise SpecError(f"{ew}: zero length (starts and ends at vertex {ends[0]})")
            edge = Edge(ends[0], ends[1])
            if "curvature" in e:
                p0, p1 = verts[ends[0]], verts[ends[1]]
                edge = _curvature(e["curvature"], ends, p0, p1, absolute, ew)
                objects = objects or isinstance(e["curvature"], dict)
            edges.append(edge)
        t = _finite(raw.get("translation", [0.0, 0.0, 0.0]), f"{where} translation", (3,))
        r = _finite(raw.get("rotation", [0.0, 0.0, 0.0]), f"{where} rotation", (3,))
        panels[name] = SpecPanel(name, verts, tuple(edges), t, r)
    stitches = []
    for s, raw in enumerate(_need(pattern, "stitches", f"{source}: pattern")):
        sw = f"{source}: stitch {s}"
        if not isinstance(raw, list) or len(raw) < 2:
            raise SpecError(f"{sw}: expected a list of at least two edge references")
        refs = []
        for ref in raw:
            panel = _need(ref, "panel", sw)
            edge = _need(ref, "edge", sw)
            if panel not in panels:
                raise SpecError(f"{sw}: no panel {panel!r}")
            if not isinstance(edge, int) or not 0 <= edge < len(panels[panel].edges):
                raise SpecError(f"{sw}: panel {panel!r} has no edge {edge!r} (it has "
                                f"{len(panels[panel].edges)})")
            refs.append((panel, edge))
        stitches.append(tuple(refs))
    parameters = dict(spec.get("parameters", {}))
    for name, par in parameters.items():
        pw = f"{source}: parameter {name!r}"
        kind = _need(par, "type", pw)
        if kind not in ("length", "additive_length", "curve"):
            raise SpecError(f"{pw}: type {kind!r}: expected length, additive_length or curve")
        _need(par, "value", pw)
        _need(par, "range", pw)
        for inf in _need(par, "influence", pw):
            panel = _need(inf, "panel", pw)
            if panel not in panels:
                raise SpecError(f"{pw}: no panel {panel!r}")
            for item in _need(inf, "edge_list", pw):
                ident = item if kind == "curve" else _need(item, "id", pw)
                for k in (ident if isinstance(ident, list) else [ident]):
                    if not isinstance(k, int) or not 0 <= k < len(panels[panel].edges):
                        raise SpecError(f"{pw}: panel {panel!r} has no edge {k!r}")
    constraints = dict(spec.get("constraints", {}))
    block = spec.get("warpgarment")
    here = isinstance(block, dict)
    category = block.get("category") if here else None
    if category is not None and not isinstance(category, str):
        raise SpecError(f"{source}: warpgarment.category {category!r}: expected a name")
    out = PatternSpec(panels, tuple(stitches), units, parameters,
                      tuple(spec.get("parameter_order", ())), constraints,
                      tuple(spec.get("constraint_order", ())), props, source, here,
                      category, objects)
    out.check()
    return out
