"""Which of D's predictions mesh at the fitted code itself, and which need the blend toward a
training code (``ShapePrior.mesh_toward``: panels that do not sew, or whose seams are missing or
shorter than half the training code's), with the normals ``eval`` gives (estimated, seeded per
sample as ``eval`` seeds them).

    python bench/seams.py --category shirt --data data/synth_shirt_own30 [--weights D --isp P]

Prints one JSON line per sample (its ``latent_blend``, 1 where the fitted code meshed, and any
``short_seams``) and a summary. A sample meshed at its own code is meshed as it was before the
seams were checked (the fitted code was the first step then too). Two torch threads.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import common  # noqa: F401  (kernel cache)
import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--category", required=True)
    ap.add_argument("--weights", default=None)
    ap.add_argument("--isp", default=None)
    args = ap.parse_args()
    torch.set_num_threads(2)

    from warpgarment.deform import DeformationModel
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.isp import ShapePrior
    from warpgarment.render import Camera
    from warpgarment.synth.corrupt import estimated_normals
    from warpgarment.synth.sample import read_sample

    data = Path(args.data)
    prior = ShapePrior.load(args.category, args.isp) if args.isp else None
    model = DeformationModel.load(args.category, args.weights, prior=prior)
    blends, missing = [], 0
    for row in sample_rows(data, args.category):
        s = read_sample(data / row["id"])
        rng = np.random.default_rng(int(hashlib.sha256(row["id"].encode()).hexdigest()[:8], 16)
                                    + 1)
        n, m = estimated_normals(s["normals"], s["mask"], rng, errors="estimator",
                                 boundary=False)
        p = model.predict(n, m, sample_body(s), Camera.from_dict(s["camera"]))
        t = p.garment.report.get("latent_blend", 1.0)
        lost = p.garment.report.get("short_seams", [])
        blends.append(t)
        missing += bool(lost)
        print(json.dumps({"id": row["id"], "latent_blend": t, "short_seams": lost}),
              flush=True)
    print(json.dumps({"category": args.category, "data": str(data), "weights": args.weights,
                      "isp": args.isp, "samples": len(blends),
                      "at_own_code": int(sum(t == 1.0 for t in blends)),
                      "blended": int(sum(t < 1.0 for t in blends)),
                      "short_seams": missing}), flush=True)


if __name__ == "__main__":
    main()
