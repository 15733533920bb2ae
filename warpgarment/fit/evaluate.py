"""``warpgarment eval``: synthesise test samples from a seed with the data factory (garments no
model was trained on), fit each, and report the paper's Table 2 rows: D's raw prediction, stage A
alone (fine-tune only), stage B alone from the raw prediction (vertex only), both stages, and
both then settled. Estimated normals are the renderer's with :func:`corrupt_normals`; the
mask is the true one (as in the paper's synthetic evaluation, whose masks are rendered from the
ground truth) unless ``mask="estimated"``, which erodes or dilates it by a pixel or two as well
(by an estimate, not a measurement, that alone caps the IoU against the true mask near 0.92
for a shirt at 256 px). One JSON line; also ``eval.md`` (a Markdown table), ``samples.jsonl`` (per
sample) and ``best_worst.png`` (the best and the worst fit by CD) in ``--out``."""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROWS = ("raw", "finetune_only", "vertex_only", "both", "settled")


def eval_fit(category: str, count: int, seed: int, out, *, normals: str = "estimated",
             mask: str = "true", weights=None, stage_a_iterations: int | None = None,
             stage_b_iterations: int | None = None, size: int = 256,
             progress: bool = True) -> dict:
    from tqdm import tqdm

    from ..deform import DeformationModel
    from ..deform.data import sample_body, sample_rows
    from ..io import atomic_path, write_json
    from ..render import Camera, save_png
    from ..synth import SynthConfig, synthesize
    from ..synth.corrupt import corrupt_normals
    from ..synth.sample import read_sample
    from .fitter import STAGE_A, STAGE_B, Observation, fit
    from .run import metrics, overlay

    if normals not in ("gt", "estimated"):
        raise ValueError(f"--normals {normals!r}: expected gt or estimated")
    if mask not in ("true", "estimated"):
        raise ValueError(f"--mask {mask!r}: expected true or estimated")
    if count < 1:
        raise ValueError(f"--count {count}: expected at least 1")
    out = Path(out)
    model = DeformationModel.load(category, weights)
    stage_a = STAGE_A if stage_a_iterations is None else replace(STAGE_A,
                                                                 iterations=stage_a_iterations)
    stage_b = STAGE_B if stage_b_iterations is None else replace(STAGE_B,
                                                                 iterations=stage_b_iterations)
    data = out / "data"
    synthesize(SynthConfig(category=category, count=count, seed=seed, samples_per_garment=1,
                           size=size), data, quiet=not progress)
    rows = sample_rows(data, category)
    per_sample, pictures = [], []
    t0 = time.perf_counter()
    for row in tqdm(rows, desc=f"eval {category}", unit="image", disable=not progress):
        s = read_sample(data / row["id"])
        body, camera = sample_body(s), Camera.from_dict(s["camera"])
        n, m = s["normals"], s["mask"]
        if normals == "estimated":
            rng = np.random.default_rng(int(hashlib.sha256(row["id"].encode()).hexdigest()[:8],
                                            16) + 1)
            n, m = corrupt_normals(n, m, rng, boundary=mask == "estimated")
        obs = Observation(n, m, body, camera)
        truth = {"positions": s["positions"], "faces": s["faces"], "mask": s["mask"]}
        ts = time.perf_counter()
        both = fit(obs, model, stage_a=stage_a, stage_b=stage_b, settle_iterations=200,
                   progress=False)
        seconds = time.perf_counter() - ts
        vertex_only = fit(obs, model, stage_a=replace(stage_a, iterations=0), stage_b=stage_b,
                          settle_iterations=0, progress=False)
        faces = both.garment.faces
        positions = {"raw": both.stages["raw"].positions,
                     "finetune_only": both.stages["finetune"].positions,
                     "vertex_only": vertex_only.stages["vertex"].positions,
                     "both": both.stages["vertex"].positions,
                     "settled": both.garment.positions}
        rec = {"id": row["id"], "seconds": round(seconds, 2)}
        for name, x in positions.items():
            mt = metrics(obs, x, faces, truth)
            rec[name] = {"cd_x1e3": round(mt["cd_x1e3"], 4),
                         "iou": round(mt["iou_true_mask"], 4),
                         "max_penetration_m": round(mt["max_penetration_m"], 4)}
        per_sample.append(rec)
        pictures.append((rec["both"]["cd_x1e3"], row["id"],
                         overlay(obs, positions["both"], faces, f"{row['id']} both")))
    result = {"category": category, "count": len(per_sample), "seed": seed, "normals": normals,
              "mask": mask}
    for name in ROWS:
        result[name] = {k: round(float(np.mean([r[name][k] for r in per_sample])), 4)
                        for k in ("cd_x1e3", "iou")}
    result["seconds_per_image"] = round(float(np.mean([r["seconds"] for r in per_sample])), 2)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    with atomic_path(out / "samples.jsonl") as tmp:
        tmp.write_text("".join(json.dumps(r) + "\n" for r in per_sample))
    lines = [f"# eval {category}: {len(per_sample)} samples of seed {seed}, {normals} normals, "
             f"{mask} mask",
             "", "| stage | CD x 10^3 | IoU |", "|---|---|---|"]
    lines += [f"| {name} | {result[name]['cd_x1e3']:.4f} | {result[name]['iou']:.4f} |"
              for name in ROWS]
    with atomic_path(out / "eval.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    pictures.sort(key=lambda p: p[0])
    best, worst = pictures[0], pictures[-1]
    save_png(out / "best_worst.png", np.concatenate([best[2], worst[2]], axis=1))
    write_json(out / "eval.json", result)
    return result
