"""Which faces the fitter's image terms see, measured on true garments (docs/FIT.md).

For each sample, at the true deformed garment: how many faces each visibility rule takes (the
published ``two_layers``: the front two surfaces of garment and body; ``front``: the garment's
front surface, winning depth ties with the body as the mask was rendered), how many of those
have their centre off the true mask, and the ``cd`` term at the truth under each rule; then
``--steps`` Adam steps (the fitter's stage-B learning rate) on ``cd`` alone from the truth, the
visibility recomputed each step as the fitter does: under a rule whose truth is a minimum of
the term, ``cd`` falls a little and the garment hardly moves.

    python bench/visibility.py --data DIR ID [ID ...] [--steps 40] [--threads 1]

``DIR`` holds the factory's samples (``warpgarment eval`` writes its own into ``OUT/data``). One
JSON line per sample and rule.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import common  # noqa: F401  (kernel cache)
import numpy as np
import torch


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("ids", nargs="+")
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    from warpgarment.deform.data import sample_body
    from warpgarment.fit import STAGE_B
    from warpgarment.fit.losses import ImageTarget, image_losses
    from warpgarment.render import GARMENT_DEPTH_OFFSET, Camera, visible_faces
    from warpgarment.synth.sample import read_sample

    for sid in args.ids:
        s = read_sample(Path(args.data) / sid)
        body = sample_body(s)
        cam = Camera.from_dict(s["camera"])
        faces = torch.from_numpy(np.asarray(s["faces"], np.int64))
        target = ImageTarget.from_maps(s["normals"], s["mask"])
        mask = np.asarray(s["mask"], bool)
        x0 = np.asarray(s["positions"], np.float64)
        arrays = (np.asarray(body.vertices), np.asarray(body.faces))
        centres = torch.from_numpy(x0[s["faces"]].mean(1))
        pix = cam.project(centres).numpy()
        col = np.clip(pix[:, 0].astype(int), 0, mask.shape[1] - 1)
        row = np.clip(pix[:, 1].astype(int), 0, mask.shape[0] - 1)
        on_mask = mask[row, col]
        for rule in ("two_layers", "front"):
            front = rule == "front"

            def visible(x):
                return visible_faces((x, s["faces"]), arrays, cam, front=front,
                                     garment_offset=GARMENT_DEPTH_OFFSET if front else 0.0)

            t0 = time.perf_counter()
            vis = visible(x0)
            x = torch.tensor(x0, requires_grad=True)
            opt = torch.optim.Adam([x], lr=STAGE_B.lr)
            trace = []
            for _ in range(args.steps):
                out = image_losses(x, faces, visible(x.detach().numpy()), cam, target)
                opt.zero_grad()
                out["cd"].backward()
                opt.step()
                trace.append(float(out["cd"]))
            last = image_losses(x.detach(), faces, visible(x.detach().numpy()), cam, target)
            move = np.linalg.norm(x.detach().numpy() - x0, axis=1)
            print(json.dumps({
                "id": sid, "rule": rule, "faces": int(len(vis)), "visible": int(vis.sum()),
                "visible_off_mask": int((vis & ~on_mask).sum()),
                "cd_at_truth": round(trace[0], 4),
                "cd_after_steps": round(float(last["cd"]), 4), "steps": args.steps,
                "mean_move_mm": round(float(move.mean()) * 1e3, 2),
                "seconds": round(time.perf_counter() - t0, 1)}), flush=True)


if __name__ == "__main__":
    main()
