"""Every shared sewing-pattern template sewn and draped on the canonical Anny body, at its own
values and at seeds 0, 1 and 2 (parameters drawn within its ranges): ``docs/spec_drapes.png``
(front and side at its own values, front at each seed) and ``docs/spec_drapes.json`` (the
checks of ``warpgarment garment --pattern-spec`` per drape).

    python docs/spec_drapes.py [--patterns ../shared/patterns] [--spacing 0.04] [--graded none]

Skirts and trousers are graded to her as ``warpgarment garment --pattern-spec`` grades them
(``pattern.grading.spec_pattern``); ``--graded none`` drapes every template as drafted.

The templates are Maria Korosteleva's (Garment-Pattern-Generator, MIT licence)."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from warpgarment.body import body_model
from warpgarment.export import BODY_COLOR, GARMENT_COLOR
from warpgarment.garment import drape, waist_drop
from warpgarment.pattern.grading import spec_pattern
from warpgarment.pattern.mesh import triangle_angles
from warpgarment.pattern.spec import read_spec
from warpgarment.render import PreviewMesh, preview, save_png


def checks(g, body) -> dict:
    r = g.report
    g.cloth()  # raises when not manifold
    return {"vertices": g.vertex_count,
            "seam_gap_mm": round(1e3 * r["largest_seam_gap_before_welding"], 3),
            "penetration_mm": round(1e3 * r["largest_penetration"], 3),
            "area_ratio": round(r["area_ratio"], 4),
            "largest_angle_deg": round(float(triangle_angles(
                g.face_uv.reshape(-1, 2), np.arange(3 * len(g.faces)).reshape(-1, 3)).max()), 1),
            "still_mm": round(1e3 * r["settle_motion_last_10_frames_m"], 3),
            "waist_drop_cm": None if waist_drop(g, body) is None else
            round(100 * waist_drop(g, body), 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = Path(__file__).resolve().parents[1]
    parser.add_argument("--patterns", default=str(root.parent / "shared" / "patterns"))
    parser.add_argument("--spacing", type=float, default=0.04)
    parser.add_argument("--graded", choices=("default", "none"), default="default",
                        help="default: as `garment --pattern-spec` does (its skirts and "
                             "trousers graded to her); none: every template as drafted")
    parser.add_argument("--out", default=None,
                        help="folder for the picture and the record (default docs/)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    body = body_model().body()
    files = sorted(Path(args.patterns).glob("*.json"))
    rows, record = [], {}
    for f in files:
        spec = read_spec(f)
        tiles = []
        for seed in (None, 0, 1, 2):
            t0 = time.perf_counter()
            pattern, graded = spec_pattern(spec if seed is None else spec.varied(seed), body,
                                           None if args.graded == "default" else False)
            g = drape(pattern, body, spacing=args.spacing)
            entry = {"graded": graded, **checks(g, body)}
            entry["seconds"] = round(time.perf_counter() - t0, 1)
            record[f"{f.stem} {'own' if seed is None else f'seed {seed}'}"] = entry
            print(f.stem, seed, entry, flush=True)
            meshes = [PreviewMesh(body.vertices, body.faces, BODY_COLOR),
                      PreviewMesh(g.rest_positions, g.faces, GARMENT_COLOR)]
            label = "own values" if seed is None else f"seed {seed}"
            tiles.append(preview(meshes, size=220, yaw=0.0, pitch=0.1,
                                 title=f"{f.stem} {label}" if seed is None else label))
            if seed is None:
                tiles.append(preview(meshes, size=220, yaw=1.2, pitch=0.1, title="side"))
        rows.append(np.concatenate(tiles, axis=1))
    half = math.ceil(len(rows) / 2)
    left, right = rows[:half], rows[half:]
    right += [np.full_like(rows[0], 255)] * (len(left) - len(right))
    picture = np.concatenate([np.concatenate(left, 0), np.concatenate(right, 0)], axis=1)
    picture = cv2.resize(picture, (picture.shape[1] // 2 * 1, picture.shape[0] // 2 * 1))
    out = Path(args.out) if args.out else root / "docs"
    out.mkdir(parents=True, exist_ok=True)
    save_png(out / "spec_drapes.png", picture)
    command = "python docs/spec_drapes.py" + ("" if args.graded == "default" else
                                              f" --graded {args.graded}")
    (out / "spec_drapes.json").write_text(json.dumps(
        {"spacing": args.spacing, "command": command, "graded": args.graded,
         "drapes": record},
        indent=1))


if __name__ == "__main__":
    main()
