"""Where skirts and trousers rest: the waist edge's drop below its designed height.

The project's own skirts and trousers (seeds 0-4) and the shared templates of those kinds, draped
on the canonical Anny body with and without the waistband (``drape(waistband=...)``). The
templates' designed height is their placement moved onto the body (their generator's waist onto
Anny's); graded to her waist (``garment.grade_waist``), it is her waist.

Graded templates are also draped at ``--template-seeds`` seeds (their parameters drawn within
their ranges), and each graded drape's area against its pattern's is reported: grading by the
waist alone shrank some templates' hips below Anny's.

Run: ``python bench/waistline.py [--spacing 0.04] [--seeds 5] [--template-seeds 3]
[--out FILE.json]``; prints a table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from warpgarment.body import body_model
from warpgarment.body.measure import measure
from warpgarment.garment import WAISTBAND_STIFFNESS, drape, waist_drop
from warpgarment.pattern import make_pattern
from warpgarment.pattern.grading import grade_waist
from warpgarment.pattern.spec import read_spec

TEMPLATES = ("skirt_2_panels", "skirt_4_panels", "skirt_8_panels", "skirt_waistband",
             "pants_straight_sides", "pants_flare", "wb_pants_straight")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.04)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--template-seeds", type=int, default=3)
    parser.add_argument("--out", default=None, help="also write the table as this JSON file")
    parser.add_argument("--patterns", default=str(Path(__file__).parents[1].parent / "shared" /
                                                  "patterns"))
    args = parser.parse_args()
    torch.set_num_threads(2)
    body = body_model().body()
    m = measure(body)
    cases = [(f"{c} seed {s}", make_pattern(c, m, seed=s)) for c in ("skirt", "trousers")
             for s in range(args.seeds)]
    folder = Path(args.patterns)
    varied = {}
    if folder.is_dir():
        for name in TEMPLATES:
            spec = read_spec(folder / f"{name}.json")
            cases.append((name, spec.to_pattern()))
            varied[name] = [spec.varied(s).to_pattern() for s in range(args.template_seeds)]
    rows = []
    for name, pattern in cases:
        row = {"pattern": name}
        for key, band in (("plain", None), ("waistband", WAISTBAND_STIFFNESS)):
            t0 = time.perf_counter()
            g = drape(pattern, body, spacing=args.spacing, waistband=band)
            row[f"{key}_drop_cm"] = round(100 * waist_drop(g, body), 1)
            row[f"{key}_seconds"] = round(time.perf_counter() - t0, 1)
        if not pattern.front_view and pattern.frame == "spec":
            graded, scale = grade_waist(pattern, body)
            g = drape(graded, body, spacing=args.spacing)
            row["graded_drop_cm"], row["graded_scale"] = round(100 * waist_drop(g, body), 1), \
                round(scale, 3)
            row["graded_hip_scale"] = graded.design["graded_hip"]
            row["graded_area_ratio"] = round(g.report["area_ratio"], 3)
            print(f"{name:24s} graded x{scale:.3f} (hips x{row['graded_hip_scale']:.3f}): drop "
                  f"{row['graded_drop_cm']:5.1f} cm, area x{row['graded_area_ratio']:.3f}",
                  flush=True)
            row["graded_seeds"] = []
            for s, other in enumerate(varied.get(name, [])):
                graded, scale = grade_waist(other, body)
                g = drape(graded, body, spacing=args.spacing)
                row["graded_seeds"].append({
                    "seed": s, "drop_cm": round(100 * waist_drop(g, body), 1),
                    "scale": round(scale, 3), "hip_scale": graded.design["graded_hip"],
                    "area_ratio": round(g.report["area_ratio"], 3)})
                print(f"{name:24s} seed {s} graded: {row['graded_seeds'][-1]}", flush=True)
        rows.append(row)
        print(f"{name:24s} drop without waistband {row['plain_drop_cm']:5.1f} cm, with "
              f"{row['waistband_drop_cm']:5.1f} cm", flush=True)
    own = [r for r in rows if "seed" in r["pattern"]]
    summary = {k: {"median_cm": float(np.median([r[f"{k}_drop_cm"] for r in own])),
                   "within_2cm": sum(abs(r[f"{k}_drop_cm"]) <= 2.0 for r in own)}
               for k in ("plain", "waistband")}
    print(f"own patterns ({len(own)}): {summary}")
    out = {"spacing": args.spacing, "waistband_stiffness": WAISTBAND_STIFFNESS, "rows": rows,
           "own_summary": summary}
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
