"""A full skirt (flare 1, 60 cm long, seed 0) cut in 2, 4 and 6 panels and a full dress (the same
flare and length, short sleeves) in 2, 4 and 6, draped on the canonical Anny body:
``docs/skirt_panels.png`` (front and side of each), and the spread of each hem's height
around the body (:func:`warpgarment.garment.hem_evenness`) and how far it opens
(:func:`warpgarment.garment.hem_opening`) printed, one JSON line each.

    python docs/skirt_panels.py [--spacing 0.03]"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from warpgarment.body import body_model
from warpgarment.body.measure import measure
from warpgarment.export import BODY_COLOR, GARMENT_COLOR
from warpgarment.garment import drape, hem_evenness, hem_opening
from warpgarment.pattern import make_pattern
from warpgarment.render import PreviewMesh, preview, save_png

DESIGNS = {"skirt": dict(seed=0, flare=1.0, length=0.6),
           "dress": dict(seed=0, flare=1.0, length=0.6, sleeve=0.3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.03)
    args = parser.parse_args()
    torch.set_num_threads(1)
    body = body_model().body()
    m = measure(body)
    rows = []
    for category, design in DESIGNS.items():
        tiles = []
        for n in (2, 4, 6):
            g = drape(make_pattern(category, m, panels=n, **design), body, spacing=args.spacing)
            print(json.dumps({"category": category, "panels": n, "spacing": args.spacing,
                              "hem_spread_cm": round(100 * hem_evenness(g), 2),
                              "hem_opening_m": round(hem_opening(g), 3),
                              "area_ratio": round(g.report["area_ratio"], 4),
                              "vertices": g.vertex_count}), flush=True)
            meshes = [PreviewMesh(body.vertices, body.faces, BODY_COLOR),
                      PreviewMesh(g.rest_positions, g.faces, GARMENT_COLOR)]
            tiles += [preview(meshes, size=300, yaw=yaw, pitch=0.1,
                              title=f"{category}, {n} panels, {view}")
                      for yaw, view in ((0.0, "front"), (1.57, "side"))]
        rows.append(np.concatenate(tiles, axis=1))
    save_png(Path(__file__).with_name("skirt_panels.png"), np.concatenate(rows, axis=0))


if __name__ == "__main__":
    main()
