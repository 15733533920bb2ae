"""D's whole inference on one image (``DeformationModel.predict``, the shipped weights) per stage,
on unseen samples; and, interleaved in one run against the earlier implementations, the latent
fit's cost with the code alone differentiated (against a full backward pass through the prior's
parameters), the skinning kernel's for a garment's points (one matrix product and in-place
work, against a (P, A, 3) difference), and a new process's work on the training codes' panels
(the latent fit's start), read back from the prior cache against made with an empty one.

    python bench/predict.py --data data/synth_seed1 [--category dress] [--count 6]
        [--weights D --isp P]

``--weights`` / ``--isp``: a D and the prior it was trained with instead of the shipped pair
(one ``--category``).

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


def _kernel_ratio(points: np.ndarray, repeats: int = 4) -> dict:
    """Median seconds of the skinning kernel over a garment's points, as shipped and as it was
    (squared distances from a broadcast (P, A, 3) difference); the largest weight difference."""
    from warpgarment.deform.data import canonical_field

    field = canonical_field()
    x = torch.from_numpy(np.asarray(points, np.float64))

    def broadcast(x):
        d2 = ((x[:, None, :] - field.anchor_positions[None]) ** 2).sum(-1)
        d2min = d2.min(1, keepdim=True).values
        s = torch.clamp(field.growth * torch.sqrt(d2min + 1e-18), min=field.sigma_min)
        return torch.softmax(-(d2 - d2min) / (2 * s * s), dim=1)

    times: dict[str, list[float]] = {"shipped": [], "broadcast": []}
    with torch.no_grad():
        for _ in range(repeats):
            for mode, fn in (("shipped", field._kernel), ("broadcast", broadcast)):
                t0 = time.perf_counter()
                fn(x)
                times[mode].append(time.perf_counter() - t0)
        diff = float((field._kernel(x) - broadcast(x)).abs().max())
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"kernel_points": len(x), "kernel_s": {k: round(v, 4) for k, v in med.items()},
            "kernel_ratio": round(med["shipped"] / med["broadcast"], 3),
            "kernel_max_weight_diff": diff}


def _cache_ratio(category: str, isp, repeats: int = 3) -> dict:
    """Median seconds a newly loaded prior spends on its training codes' panels
    (``ShapePrior.training_occupancy``) with an empty cache folder (made) and with the folder
    that run wrote (read back); whether both give the same panels."""
    import os
    import tempfile

    from warpgarment.isp import ShapePrior
    from warpgarment.isp.prior import PRIOR_CACHE_ENV

    before = os.environ.get(PRIOR_CACHE_ENV)
    times: dict[str, list[float]] = {"made": [], "read": []}
    same = True
    try:
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as folder:
                os.environ[PRIOR_CACHE_ENV] = folder
                tables = {}
                for mode in times:
                    prior = ShapePrior.load(category, isp)
                    t0 = time.perf_counter()
                    tables[mode] = prior.training_occupancy()
                    times[mode].append(time.perf_counter() - t0)
                same = same and bool(np.array_equal(tables["made"], tables["read"]))
    finally:
        if before is None:
            os.environ.pop(PRIOR_CACHE_ENV, None)
        else:
            os.environ[PRIOR_CACHE_ENV] = before
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"codes": len(tables["made"]), "code_panels_s": {k: round(v, 4) for k, v in med.items()},
            "code_panels_ratio": round(med["read"] / med["made"], 4), "code_panels_same": same}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--category", action="append")
    ap.add_argument("--count", type=int, default=6)
    ap.add_argument("--weights", default=None, help="D weights (one --category)")
    ap.add_argument("--isp", default=None, help="the prior D was trained with")
    args = ap.parse_args()
    torch.set_num_threads(2)
    from warpgarment.deform import DeformationModel
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.deform.predict import WEIGHTS_DIR
    from warpgarment.isp import ShapePrior
    from warpgarment.render import Camera
    from warpgarment.synth.sample import read_sample

    data = Path(args.data)
    cats = args.category or sorted(p.stem for p in WEIGHTS_DIR.glob("*.safetensors"))
    if (args.weights or args.isp) and len(cats) != 1:
        ap.error("--weights and --isp need one --category")
    for cat in cats:
        rows = sample_rows(data, cat)[: args.count + 1]
        if len(rows) < 2:
            print(json.dumps({"category": cat, "skipped": f"fewer than 2 samples in {data}"}))
            continue
        prior = ShapePrior.load(cat, args.isp) if args.isp else None
        model = DeformationModel.load(cat, args.weights, prior=prior)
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
        out = {"category": cat, "weights": args.weights, "isp": args.isp,
               "width": model.prior.net.config.width, "images": len(inputs) - 1,
               "mean_vertices": round(float(np.mean(vertices))),
               "median_s": {k: round(float(np.median(v)), 3) for k, v in parts.items()},
               "mean_total_s": round(float(np.mean(parts["total"])), 3)}
        out.update(_latent_ratio(model.prior, first.occupancy))
        out.update(_kernel_ratio(first.garment.rest_positions))
        out.update(_cache_ratio(cat, args.isp))
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
