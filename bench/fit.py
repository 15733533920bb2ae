"""The whole fit of one image against the issue's budget (at most 90 s on this machine), with a
profile of where the time goes: D's prediction, and per iteration the visibility pass, the image
terms, the physics energy (Warp), the point MLP, the backward pass and the optimiser.

    python bench/fit.py [--threads 2] [--seed 5] [--category shirt]

The image is an unseen garment made by the factory (``--seed``, not the training data's 0), with
estimated normals (``corrupt_normals``) on the true mask, fitted with the shipped weights. Also
the image terms alone at one point per face (the published centre) against this project's
default of nine, in the same run, as a ratio; and where the category's stage B does not start
from stage A's result alone (jackets: from both starts), the fit with the published start, in the
same run, as a ratio; and where the category's stage B weighs extra terms (skirts: the barrier
against crushed triangles), the fit without them, in the same run, as a ratio.
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import pstats
import tempfile
import time
from pathlib import Path

import common  # noqa: F401  (kernel cache)
import numpy as np
import torch

PARTS = {
    "D's prediction": ("predict.py", "predict"),
    "visibility (renderer)": ("render.py", "visible_faces"),
    "image terms": ("losses.py", "image_losses"),
    "physics energy (Warp)": ("energy.py", "physics_energy"),
    "point MLP forward": ("model.py", "forward"),
    "backward": ("_tensor.py", "backward"),
    "Adam step": ("adam.py", "step"),
}


def _cumulative(stats: pstats.Stats, file_end: str, name: str) -> float:
    total = 0.0
    for (path, _, func), (_, _, _, ct, _) in stats.stats.items():
        if func == name and path.endswith(file_end):
            total = max(total, ct)
    return total


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--category", default="shirt")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from common import median_time

    from warpgarment.deform import DeformationModel
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.fit import CATEGORY_OVERRIDES, FitSettings, Observation, fit
    from warpgarment.fit.losses import ImageTarget, image_losses
    from warpgarment.render import Camera, visible_faces
    from warpgarment.synth import SynthConfig, synthesize
    from warpgarment.synth.corrupt import corrupt_normals
    from warpgarment.synth.sample import read_sample

    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp)
        synthesize(SynthConfig(category=args.category, count=1, seed=args.seed,
                               samples_per_garment=1), data, quiet=True)
        row = sample_rows(data, args.category)[0]
        s = read_sample(data / row["id"])
    rng = np.random.default_rng(int(hashlib.sha256(row["id"].encode()).hexdigest()[:8], 16))
    n, m = corrupt_normals(s["normals"], s["mask"], rng, boundary=False)
    obs = Observation(n, m, sample_body(s), Camera.from_dict(s["camera"]))
    t0 = time.perf_counter()
    model = DeformationModel.load(args.category)
    load = time.perf_counter() - t0
    # warm-up: kernel compilation, the ISP code cache, the skinning binding
    quick = {"stage_a.iterations": 2, "stage_b.iterations": 2}
    fit(obs, model, FitSettings.for_category(args.category, quick), progress=False)
    t0 = time.perf_counter()
    r = fit(obs, model, progress=False)
    total = time.perf_counter() - t0
    start = FitSettings.for_category(args.category).stage_b.start
    if start != "finetune":  # what the category's stage-B start costs, against the published
        t0 = time.perf_counter()
        fit(obs, model, FitSettings.for_category(args.category, {"stage_b.start": "finetune"}),
            progress=False)
        published = time.perf_counter() - t0
    prefix = "stage_b.weights."
    extra = {k[len(prefix):]: v for k, v in CATEGORY_OVERRIDES.get(args.category, {}).items()
             if k.startswith(prefix)}
    if extra:  # what the category's extra stage-B terms cost, against the fit without them
        t0 = time.perf_counter()
        fit(obs, model, FitSettings.for_category(args.category,
                                                 {prefix + k: 0.0 for k in extra}),
            progress=False)
        plain = time.perf_counter() - t0
    prof = cProfile.Profile()              # a second fit under the profiler, for the shares
    t0 = time.perf_counter()
    prof.enable()
    fit(obs, model, progress=False)
    prof.disable()
    profiled = time.perf_counter() - t0
    stats = pstats.Stats(prof)
    iters = {k: len(v.losses) for k, v in r.stages.items()}
    print(f"# fit of one {args.category} image ({row['id']}, {r.garment.vertex_count} vertices), "
          f"{args.threads} torch threads")
    print(f"model load {load:.2f} s (once per process); fit {total:.1f} s (budget 90 s); "
          f"iterations: stage A {iters['finetune']}, stage B {iters['vertex']}")
    print("stages [s]:", {k: v for k, v in r.seconds.items()})
    if start != "finetune":
        print(f"stage B from {start!r} (the {args.category}'s default): fit {total:.1f} s against "
              f"{published:.1f} s from stage A's result alone (ratio {total / published:.2f})")
    if extra:
        print(f"stage B with {extra} (the {args.category}'s default): fit {total:.1f} s against "
              f"{plain:.1f} s without (ratio {total / plain:.2f})")
    print(f"\nprofiled fit {profiled:.1f} s (the profiler's own overhead included)")
    print("| part | seconds (profiled) | share |\n|---|---|---|")
    for label, (file_end, name) in PARTS.items():
        sec = _cumulative(stats, file_end, name)
        print(f"| {label} | {sec:.1f} | {100 * sec / profiled:.0f}% |")

    x = torch.from_numpy(r.garment.positions)
    faces = torch.from_numpy(np.asarray(r.garment.faces, np.int64))
    target = ImageTarget.from_maps(obs.normal_map, obs.mask)
    vis = visible_faces((r.garment.positions, r.garment.faces),
                        (np.asarray(obs.body.vertices), np.asarray(obs.body.faces)), obs.camera)

    def terms(sub):
        def run():
            xr = x.clone().requires_grad_(True)
            out = image_losses(xr, faces, vis, obs.camera, target, subdivision=sub)
            (out["cd"] + out["normal"]).backward()
        return run

    one, nine = median_time(terms(1), repeats=20), median_time(terms(3), repeats=20)
    print(f"\nimage terms with backward, {int(vis.sum())} visible faces: 1 point per face "
          f"{one * 1e3:.1f} ms, 9 points {nine * 1e3:.1f} ms (ratio {nine / one:.2f})")


if __name__ == "__main__":
    main()
