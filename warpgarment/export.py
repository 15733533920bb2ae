"""Garments and bodies as USD stages (via usd_export) and mesh files."""

from __future__ import annotations

import json

import numpy as np

import sim
import usd_export

from .body.types import Body
from .garment import Garment

BODY_COLOR = (0.85, 0.72, 0.62)
GARMENT_COLOR = (0.25, 0.45, 0.8)


def material_attributes(material: sim.Material) -> dict:
    return {"density": material.density, "thickness": material.thickness,
            "youngs_modulus": material.youngs_modulus, "poisson_ratio": material.poisson_ratio,
            "bending_multiplier": material.bending_multiplier, "friction": material.friction}


def garment_skin(garment: Garment, body: Body):
    """The garment skinned to the body's skeleton for UsdSkel: each vertex takes the skinning
    weights of the nearest body vertex (the simplest diffusion of the body's weights into space).

    Returns (skeleton, joint indices (V, K), joint weights (V, K)).
    """
    from scipy.spatial import cKDTree

    nearest = cKDTree(body.vertices).query(garment.rest_positions)[1]
    skeleton = usd_export.Skeleton(tuple(body.joint_names), body.parents, body.joints)
    return skeleton, body.skin_indices[nearest], body.skin_weights[nearest]


def write_garment_stage(path, garment: Garment, body: Body, *, material: sim.Material | None = None,
                        garment_frames=None, body_frames=None, fps: float = 30.0,
                        skinned: bool = True, pose: dict | None = None,
                        offset=None, states: dict | None = None,
                        state: str = "fitted") -> None:
    """A stage with the garment (rest shape, pattern coordinates, panels, seams, material; with
    ``skinned``, bound to the body's skeleton with UsdSkel so that a DCC can pose it) and its
    body (collision; backend and shape recorded so that it can be re-posed from the stage; a
    posed body, as a fitted image's, also records its ``pose`` (joint -> rotation vector) and
    ``offset`` [m] so that a simulation starts from it).

    ``states``: other states of the garment, name -> positions [m] (V, 3) (a fit's ``settled``
    one): the garment prim gets a ``state`` variant set, ``garment.positions`` being the variant
    named ``state`` (selected), each of these another."""
    material = material or sim.Material.snug()
    skin = garment_skin(garment, body) if skinned else (None, None, None)
    extra = {}
    if garment.face_stiffness is not None:
        extra["face_stiffness"] = np.asarray(garment.face_stiffness, float)
    try:  # the pattern itself (2D outlines, stitches, placement), readable with read_spec
        from .body.measure import measure
        from .pattern.spec_write import to_spec

        spec = to_spec(garment.pattern, measurements=None if garment.pattern.measurements else
                       dict(measure(body).__dict__))
        extra["pattern_spec"] = json.dumps(spec)
    except ValueError:  # a pattern without paired seams cannot be written as stitches
        pass
    g_points = garment.positions if garment_frames is None else np.asarray(garment_frames)
    b_points = body.vertices if body_frames is None else np.asarray(body_frames)
    asset = usd_export.MeshAsset(
        name="garment", points=g_points, faces=garment.faces, uv=garment.uv,
        rest_points=garment.rest_positions, pattern=garment.uv, panel_ids=garment.panel_ids,
        panel_names=garment.panel_names, seams=garment.seam_edges, display_color=GARMENT_COLOR,
        material=material_attributes(material),
        attributes={"category": garment.category,
                    "design": json.dumps(garment.pattern.design, sort_keys=True),
                    "seed": -1 if garment.pattern.seed is None else int(garment.pattern.seed),
                    "face_uv": garment.face_uv.reshape(-1), **extra},
        skeleton=skin[0], joint_indices=skin[1], joint_weights=skin[2],
        state=state if states else "",
        states={k: np.asarray(v, float) for k, v in (states or {}).items()})
    body_asset = usd_export.MeshAsset(
        name="body", points=b_points, faces=body.faces, display_color=BODY_COLOR,
        attributes={"backend": body.backend, "shape": json.dumps(body.shape, sort_keys=True),
                    **({} if pose is None else {"pose": json.dumps(
                        {j: [float(v) for v in np.asarray(r, float)] for j, r in pose.items()},
                        sort_keys=True)}),
                    **({} if offset is None else {"offset": json.dumps(
                        [float(v) for v in np.asarray(offset, float)])})})
    usd_export.write_stage(path, [asset], fps=fps, body=body_asset)


def read_garment_stage(path) -> dict:
    """What :func:`write_garment_stage` wrote: garment arrays, body arrays and attributes;
    ``garment_points`` are the selected state's (or the first frame's), ``states`` maps every
    state's name to its positions (empty for a stage without states)."""
    assets = {a.name: a for a in usd_export.read_stage(path)}
    if "garment" not in assets or "body" not in assets:
        raise ValueError(f"{path}: expected a 'garment' and a 'body' mesh in the stage")
    g, b = assets["garment"], assets["body"]
    first = (lambda p: p if p.ndim == 2 else p[0])
    return {
        "garment_points": first(g.points).astype(np.float64), "faces": g.faces,
        "state": g.state,
        "states": {**({g.state: first(g.points).astype(np.float64)} if g.state else {}),
                   **{k: v.astype(np.float64) for k, v in g.states.items()}},
        "uv": g.uv.astype(np.float64),
        "face_uv": np.asarray(g.attributes["face_uv"], float).reshape(-1, 3, 2),
        "rest_points": g.rest_points.astype(np.float64), "panel_ids": g.panel_ids,
        "panel_names": g.panel_names, "category": g.attributes.get("category", ""),
        "material": sim.Material(**{k: float(v) for k, v in g.material.items()}),
        "body_points": first(b.points).astype(np.float64), "body_faces": b.faces,
        "backend": b.attributes.get("backend", "anny"),
        "shape": json.loads(b.attributes.get("shape", "{}")),
        "pose": {j: np.asarray(r, float)
                 for j, r in json.loads(b.attributes.get("pose", "{}")).items()},
        "offset": np.asarray(json.loads(b.attributes.get("offset", "[0, 0, 0]")), float),
        "face_stiffness": (np.asarray(g.attributes["face_stiffness"], float)
                           if "face_stiffness" in g.attributes else None),
        "pattern_spec": (json.loads(g.attributes["pattern_spec"])
                         if "pattern_spec" in g.attributes else None),
    }
