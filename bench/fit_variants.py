"""Variants of the fitter's stages, measured on unseen samples (docs/FIT.md): the collision
stiffness per stage (``published``, ``B_simulator``, ``AB_simulator``: the default), what the
image terms see (``front``: the garment's front surface instead of the published front two
layers; ``front3cm``: seen up to 3 cm inside the body, not 1; ``two_layers``: the published
rule for every category) and the schedule (``A600``: stage A for 600
iterations; ``A_lr2e-4``: stage A at twice the learning rate; ``B_lr3e-5``: stage B at 0.3 times
it, ``B_lr2e-4`` twice it, ``B_lr1e-4`` at 1e-4 for every category (the jackets' default is 2e-4,
``fit.settings.CATEGORY_OVERRIDES``); ``B800``: stage B for 800 iterations; ``B_physics3``: stage
B's strain, bending and gravity weights tripled). Each variant is set over the category's
settings (:meth:`warpgarment.fit.FitSettings.for_category`). For each variant, CD x 10^3 /
IoU / deepest vertex inside the body after D's prediction, stage A, stage B and settling, how
far settling moved the garment, and how far 10 frames of the simulator with the body held still
then move it (``--settle-frames 0``: no settling, the stages only).

    python bench/fit_variants.py --data DIR ID [ID ...] [--threads 2] [--settle-damping D]
        [--settle-frames N] [--variants published,B_simulator,AB_simulator] [--category C]

``DIR`` holds the factory's samples (``warpgarment eval`` writes its own into ``OUT/data``;
``warpgarment synth --category shirt --count 10 --seed 1 --samples-per-garment 1 --out DIR``
makes the same ones). Estimated normals on the true mask, as ``warpgarment eval`` uses them. One
JSON line per sample and variant.
"""

from __future__ import annotations

import json
import time

import common  # the kernel cache too
import numpy as np
import torch


def main() -> None:
    p = common.samples_parser(__doc__)
    p.add_argument("--settle-damping", type=float, default=None,
                   help="settling's damping [1/s] (default: the fitter's)")
    p.add_argument("--settle-frames", type=int, default=None,
                   help="settling's most frames (default: the fitter's)")
    p.add_argument("--variants", default="published,B_simulator,AB_simulator")
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    import sim
    from warpgarment.deform import DeformationModel
    from warpgarment.fit import STAGE_B, FitSettings, fit
    from warpgarment.fit.run import metrics

    settle = {k: v for k, v in (("settle.damping", args.settle_damping),
                                ("settle.frames", args.settle_frames)) if v is not None}
    model = DeformationModel.load(args.category)
    published = 2500.0
    front = {"stage_a.visibility": "front", "stage_b.visibility": "front"}
    variants = {
        "published": {"stage_a.collision_stiffness": published,
                      "stage_b.collision_stiffness": published},
        "B_simulator": {"stage_a.collision_stiffness": published},
        "AB_simulator": {},
        "A600": {"stage_a.iterations": 600},
        "A_lr2e-4": {"stage_a.lr": 2e-4},
        "B_lr3e-5": {"stage_b.lr": 3e-5},
        "B_lr1e-4": {"stage_b.lr": 1e-4},
        "B_lr2e-4": {"stage_b.lr": 2e-4},
        "B800": {"stage_b.iterations": 800},
        "B_physics3": {f"stage_b.weights.{k}": 3 * STAGE_B.weights[k]
                       for k in ("strain", "bend", "gravity")},
        "front": front,
        "front3cm": {**front, "stage_a.visibility_tolerance": 0.03,
                     "stage_b.visibility_tolerance": 0.03},
        "two_layers": {"stage_a.visibility": "two_layers", "stage_b.visibility": "two_layers"},
    }
    unknown = set(args.variants.split(",")) - set(variants)
    if unknown:
        p.error(f"--variants: unknown {sorted(unknown)}; expected some of {sorted(variants)}")
    variants = {k: variants[k] for k in args.variants.split(",")}
    for sid in args.ids:
        s, obs, truth = common.observed_sample(args.data, sid)
        for name, overrides in variants.items():
            t = time.perf_counter()
            r = fit(obs, model, FitSettings.for_category(args.category, {**overrides, **settle}),
                    progress=False)
            row = {"id": sid, "variant": name, "seconds": round(time.perf_counter() - t, 1)}
            for st in ("raw", "finetune", "vertex", "settle"):
                if st not in r.stages:
                    continue
                mt = metrics(obs, r.stages[st].positions, r.garment.faces, truth)
                row[st] = [round(mt["cd_x1e3"], 3), round(mt["iou_true_mask"], 3),
                           round(mt["max_penetration_m"] * 1e3, 1)]
            row["stage_iterations"] = {st: [r.stages[st].best_iteration, len(r.stages[st].losses),
                                            round(r.stages[st].seconds, 1)]
                                       for st in ("finetune", "vertex")}
            if "settle" in r.stages:
                st = r.stages["settle"].losses[0]
                row["settle_frames"] = st["frames"]
                row["settle_largest_move_mm"] = round(st["largest_move_m"] * 1e3, 1)
                x = r.settled.positions
                still = sim.Simulator(r.settled.cloth(), x,
                                      obs.body.collider(query_radius=0.05), dt=1.0 / 30.0)
                for _ in range(10):
                    still.step()
                row["still10_move_mm"] = round(
                    float(np.linalg.norm(still.x.numpy() - x, axis=1).max()) * 1e3, 2)
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
