"""Where D's raw IoU goes, and what moving the prediction out of the body gives back: per sample
(``corrupt_normals`` input, seeded as ``eval-deform`` seeds it), the IoU between the true mask
and the predicted garment's rendered mask, with the body in front where it is (as
``eval-deform`` renders it) and without the body, for each occupancy bias (added to D's logits
before the latent fit) and clearance (``DeformationModel.predict``'s; 0: as D puts it), with
the missed (``fn``) and the extra (``fp``) pixels as fractions of the true mask.

    python bench/clearance.py --category skirt --data DIR [--split val] [--every 2]
        [--clearances 0,0.001,0.002,0.003,0.005] [--biases 0] [--threads 2]

``DIR``: a training folder (``--split val``: its validation samples, so that what is chosen
here is not chosen on the test images) or a folder made with a new ``--seed``. One JSON line
per sample, then one with the means.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--category", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--split", default=None, help="only this split's samples (default: all)")
    p.add_argument("--every", type=int, default=1, help="every Nth sample")
    p.add_argument("--clearances", default="0,0.001,0.002,0.003,0.005")
    p.add_argument("--biases", default="0")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    import common  # noqa: F401  (kernel cache)

    from warpgarment.deform import DeformationModel
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.deform.predict import camera_to_world, vertex_positions
    from warpgarment.isp.data import SIDES
    from warpgarment.isp.prior import push_out
    from warpgarment.render import GARMENT_DEPTH_OFFSET, Camera, render
    from warpgarment.synth.corrupt import corrupt_normals
    from warpgarment.synth.sample import read_sample

    model = DeformationModel.load(args.category)
    data = Path(args.data)
    rows = sample_rows(data, args.category, None if args.split is None else [args.split])
    rows = rows[::args.every]
    if not rows:
        p.error(f"--data {data}: no {args.category} samples"
                + ("" if args.split is None else f" in split {args.split!r}"))
    clearances, biases = _floats(args.clearances), _floats(args.biases)

    def predict(normals, mask, body, camera, bias):
        """``predict`` with ``bias`` added to the occupancy logits, unmoved."""
        pyramids = model.encode(normals, mask, body, camera)
        lattice = model.lattice_points(body, camera)
        with torch.no_grad():
            logit, _ = model.evaluate(model.features(pyramids, lattice), lattice)
        r = int(round(np.sqrt(logit.numel() // len(SIDES))))
        occ = torch.sigmoid(logit + bias).numpy().reshape(len(SIDES), r, r)
        z = model.prior.fit_latent(occ[0], occ[1], iterations=50, points=1024)
        g, _ = model.prior.mesh_toward(z, model.prior.best_training_code(occ[0], occ[1]))
        pts = model.garment_points(g, body, camera)
        with torch.no_grad():
            _, pos = model.evaluate(model.features(pyramids, pts), pts)
        return replace(g, positions=vertex_positions(pts, camera_to_world(camera, pos.numpy()),
                                                     g.vertex_count))

    def score(m, t):
        return {"iou": float((m & t).sum() / max((m | t).sum(), 1)),
                "fn": float((t & ~m).sum() / t.sum()), "fp": float((m & ~t).sum() / t.sum())}

    records = []
    for row in rows:
        s = read_sample(data / row["id"])
        body, camera = sample_body(s), Camera.from_dict(s["camera"])
        seed = int(hashlib.sha256(row["id"].encode()).hexdigest()[:8], 16) + 1
        normals, mask = corrupt_normals(s["normals"], s["mask"], np.random.default_rng(seed))
        truth = np.asarray(s["mask"], bool)
        rec = {"id": row["id"]}
        for bias in biases:
            g = predict(normals, mask, body, camera, bias)
            if bias == biases[0]:
                rec["without_body"] = score(render([(g.positions, g.faces)], camera).mask(0),
                                            truth)
            for c in clearances:
                x = push_out(g.positions, body, c)[0] if c > 0 else g.positions
                r = render([(x, g.faces), body], camera,
                           depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
                rec[f"bias{bias:g}_clear{c * 1e3:g}mm"] = score(r.mask(0), truth)
        records.append(rec)
        print(json.dumps(rec), flush=True)
    keys = [k for k in records[0] if k != "id"]
    print(json.dumps({"category": args.category, "count": len(records), "mean": {
        k: {q: round(float(np.mean([r[k][q] for r in records])), 4) for q in ("iou", "fn", "fp")}
        for k in keys}}))


if __name__ == "__main__":
    main()
