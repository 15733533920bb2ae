"""A full skirt (flare 1, 60 cm long, seed 0) cut in 2, 4 and 6 panels, draped on the canonical
Anny body: ``docs/skirt_panels.png`` (front and side of each).

    python docs/skirt_panels.py [--spacing 0.03]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from warpgarment.body import body_model
from warpgarment.body.measure import measure
from warpgarment.export import BODY_COLOR, GARMENT_COLOR
from warpgarment.garment import drape
from warpgarment.pattern import make_pattern
from warpgarment.render import PreviewMesh, preview, save_png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.03)
    args = parser.parse_args()
    torch.set_num_threads(2)
    body = body_model().body()
    m = measure(body)
    tiles = []
    for n in (2, 4, 6):
        g = drape(make_pattern("skirt", m, seed=0, flare=1.0, length=0.6, panels=n), body,
                  spacing=args.spacing)
        meshes = [PreviewMesh(body.vertices, body.faces, BODY_COLOR),
                  PreviewMesh(g.rest_positions, g.faces, GARMENT_COLOR)]
        tiles += [preview(meshes, size=300, yaw=yaw, pitch=0.1, title=f"{n} panels, {view}")
                  for yaw, view in ((0.0, "front"), (1.57, "side"))]
    save_png(Path(__file__).with_name("skirt_panels.png"), np.concatenate(tiles, axis=1))


if __name__ == "__main__":
    main()
