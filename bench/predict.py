"""D's whole inference on one image (``DeformationModel.predict``, the shipped weights) per stage,
on unseen samples, and the latent fit's cost with the code alone differentiated against a full
backward pass through the prior's parameters (the earlier implementation), interleaved in one
run.

    python bench/predict.py --data data/synth_seed1 [--category dress] [--count 6]

``--data``: a folder made by ``warpgarment synth --category C --count 30 --seed 1
--samples-per-garment 1`` (garments the models never saw). Two torch threads.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch


def _latent_ratio(prior, occ, repeats: int = 4) -> dict:
    """Median seconds of fit_latent (50 iterations, 1,024 cells) as shipped and with the label
    branch and the parameters' gradients put back; whether both give the same code."""
    fast = prior.signed_distance

    def full(side, uv, z):
        return prior.sdf(side, uv, z)[0]

    times: dict[str, list[float]] = {"code_only": [], "full_backward": []}
    codes = {}
    for _ in range(repeats):
        for mode in times:
            prior.net.requires_grad_(mode == "full_backward")
            prior.signed_distance = full if mode == "full_backward" else fast
            t0 = time.perf_counter()
            codes[mode] = prior.fit_latent(occ[0], occ[1], iterations=50, points=1024)
            times[mode].append(time.perf_counter() - t0)
    prior.net.requires_grad_(False)
    prior.signed_distance = fast
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"fit_latent_s": {k: round(v, 3) for k, v in med.items()},
            "ratio": round(med["code_only"] / med["full_backward"], 3),
            "same_code": bool(np.array_equal(codes["code_only"], codes["full_backward"]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--category", action="append")
    ap.add_argument("--count", type=int, default=6)
    args = ap.parse_args()
    torch.set_num_threads(2)
    from warpgarment.deform import DeformationModel
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.deform.predict import WEIGHTS_DIR
    from warpgarment.render import Camera
    from warpgarment.synth.sample import read_sample

    data = Path(args.data)
    cats = args.category or sorted(p.stem for p in WEIGHTS_DIR.glob("*.safetensors"))
    for cat in cats:
        rows = sample_rows(data, cat)[: args.count + 1]
        if len(rows) < 2:
            print(json.dumps({"category": cat, "skipped": f"fewer than 2 samples in {data}"}))
            continue
        model = DeformationModel.load(cat)
        samples = [read_sample(data / r["id"]) for r in rows]
        inputs = [(s["normals"], s["mask"], sample_body(s), Camera.from_dict(s["camera"]))
                  for s in samples]
        first = model.predict(*inputs[0])     # warm-up: bindings, the codes' panels, kernels
        parts: dict[str, list[float]] = {}
        vertices = []
        for a in inputs[1:]:
            p = model.predict(*a)
            vertices.append(p.garment.vertex_count)
            for k, v in p.seconds.items():
                parts.setdefault(k, []).append(v)
        out = {"category": cat, "images": len(inputs) - 1,
               "mean_vertices": round(float(np.mean(vertices))),
               "median_s": {k: round(float(np.median(v)), 3) for k, v in parts.items()},
               "mean_total_s": round(float(np.mean(parts["total"])), 3)}
        out.update(_latent_ratio(model.prior, first.occupancy))
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
