"""``warpgarment eval``: synthesise test samples from a seed with the data factory (garments no
model was trained on), fit each, and report the paper's Table 2 rows: D's raw prediction, stage A
alone (fine-tune only), stage B alone from the raw prediction (vertex only), both stages, and
both then settled; and ``truth_settled``: the true garment (its own pattern, from its own
deformed state) settled as the fit is, which is what settling costs a perfect recovery (the
factory's samples are frames of a motion, not at rest). Estimated normals are the renderer's
with :func:`corrupt_normals`; the mask is the true one (as in the paper's synthetic evaluation,
whose masks are rendered from the ground truth) unless ``mask="estimated"``, which erodes or
dilates it by a pixel or two as well (by an estimate, not a measurement, that alone caps the IoU
against the true mask near 0.92 for a shirt at 256 px). One JSON line; also ``eval.md`` (a
Markdown table), ``samples.jsonl`` (per sample) and ``best_worst.png`` (the best and the worst
fit by CD) in ``--out``. With ``settle_frames=0`` nothing is settled and the rows are the
paper's four (``--settle-frames 0``: its Table 2 in about two thirds of the time)."""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..deform.predict import CLEARANCE

ROWS = ("raw", "finetune_only", "vertex_only", "both", "settled", "truth_settled")


def true_garment(sample: dict):
    """The garment of a factory sample as the factory made it: its pattern (made again from
    its design and ``garment_seed``), the sample's mesh and pattern coordinates, rest and deformed positions,
    and the waistband it was draped with (:func:`warpgarment.garment.waistband_faces`)."""
    from ..body import body_model
    from ..body.measure import measure
    from ..garment import WAISTBAND_STIFFNESS, Garment, waistband_faces
    from ..pattern import make_pattern

    category = str(sample["category"])
    if "canon_face_uv" in sample:
        raise ValueError("sample: a garment drawn from a template (or cut into canonical "
                         "panels); evaluating the fit of such samples is not supported yet")
    design = sample["design"]
    design = json.loads(str(design)) if isinstance(design, (str, np.ndarray)) else dict(design)
    pattern = make_pattern(category, measure(body_model("anny").body()),
                           seed=int(sample["garment_seed"]), **design)
    band = waistband_faces(pattern, sample["face_uv"], sample["panel_ids"])
    return Garment(category=category, faces=sample["faces"], uv=sample["uv"],
                   face_uv=sample["face_uv"], panel_ids=sample["panel_ids"],
                   panel_names=tuple(str(n) for n in sample["panel_names"]),
                   seam_edges=sample["seam_edges"],
                   rest_positions=sample["rest_positions"].astype(np.float64),
                   positions=sample["positions"].astype(np.float64), pattern=pattern,
                   report={}, face_stiffness=(np.where(band, WAISTBAND_STIFFNESS, 1.0)
                                              if band.any() else None))


def _eval_sample(folder: str, category: str, weights, normals: str, mask: str,
                 stage_a, stage_b, clearance=CLEARANCE, settle_frames: int | None = None
                 ) -> tuple[dict, np.ndarray, np.ndarray | None]:
    """Fit one sample both ways; its row of metrics and the overlays of its fit (both stages)
    and of its settled result. ``settle_frames``: the most frames settling the fit and the
    truth take (None: the fitter's default; 0: nothing settled, no settled rows, no overlay)."""
    from ..deform.data import sample_body
    from ..render import Camera
    from ..synth.corrupt import corrupt_normals
    from ..synth.sample import read_sample
    from .fitter import SETTLE_FRAMES, Observation, fit, settle
    from .run import _model, metrics, overlay

    frames = SETTLE_FRAMES if settle_frames is None else settle_frames
    model = _model(category, None if weights is None else str(weights))
    sid = Path(folder).name
    s = read_sample(folder)
    body, camera = sample_body(s), Camera.from_dict(s["camera"])
    n, m = s["normals"], s["mask"]
    if normals == "estimated":
        rng = np.random.default_rng(int(hashlib.sha256(sid.encode()).hexdigest()[:8], 16) + 1)
        n, m = corrupt_normals(n, m, rng, boundary=mask == "estimated")
    obs = Observation(n, m, body, camera)
    truth = {"positions": s["positions"], "faces": s["faces"], "mask": s["mask"]}
    ts = time.perf_counter()
    both = fit(obs, model, stage_a=stage_a, stage_b=stage_b, clearance=clearance,
               settle_frames=frames, progress=False)
    seconds = time.perf_counter() - ts
    if "vertex_from_raw" in both.stages:  # stage B from both starts: one of them is the row
        from_raw = both.stages["vertex_from_raw"]
    else:
        from_raw = fit(obs, model, stage_a=replace(stage_a, iterations=0), stage_b=stage_b,
                       settle_frames=0, clearance=clearance, progress=False).stages["vertex"]
    faces = both.garment.faces
    positions = {"raw": both.stages["raw"].positions,
                 "finetune_only": both.stages["finetune"].positions,
                 "vertex_only": from_raw.positions,
                 "both": both.stages["vertex"].positions}
    if frames > 0:
        positions["settled"] = both.settled.positions
        positions["truth_settled"] = settle(true_garment(s), s["positions"], body,
                                            frames=frames)[0]
    rec = {"id": sid, "seconds": round(seconds, 2)}
    for name, x in positions.items():
        mt = metrics(obs, x, s["faces"] if name == "truth_settled" else faces, truth)
        rec[name] = {"cd_x1e3": round(mt["cd_x1e3"], 4), "iou": round(mt["iou_true_mask"], 4),
                     "max_penetration_m": round(mt["max_penetration_m"], 4)}
    b = both.stages["vertex"].settings
    if "start_loss" in b:
        rec["stage_b"] = {k: b[k] for k in ("start", "start_loss", "end_loss") if k in b}
        if "vertex_from_finetune" in both.stages:  # what the published start gives
            mt = metrics(obs, both.stages["vertex_from_finetune"].positions, faces, truth)
            rec["stage_b"]["from_finetune"] = {"cd_x1e3": round(mt["cd_x1e3"], 4),
                                               "iou": round(mt["iou_true_mask"], 4)}
    if "settle" in both.stages:
        st = both.stages["settle"].losses[0]
        rec["settle"] = {"frames": st["frames"],
                         "last_frame_move_m": round(st["last_frame_move_m"], 6),
                         "corrections": st.get("corrections", 0),
                         "check_move_m": st.get("check_move_m"),
                         "kept_faces": st.get("kept_faces", 0)}
    return (rec, overlay(obs, positions["both"], faces, f"{sid} both"),
            overlay(obs, positions["settled"], faces, f"{sid} settled") if frames > 0 else None)


def parse_weights(items, option: str = "--stage-b-weight") -> dict:
    """``["term=w", ...]`` (``option``, named in the error) -> {term: w}: a known loss term, a
    finite weight >= 0."""
    from .fitter import WEIGHT_TERMS

    out = {}
    for item in items or ():
        term, eq, value = str(item).partition("=")
        try:
            w = float(value)
        except ValueError:
            w = float("nan")
        if not eq or term not in WEIGHT_TERMS or not (math.isfinite(w) and w >= 0):
            raise ValueError(f"{option} {item!r}: expected TERM=W with TERM one of "
                             f"{', '.join(WEIGHT_TERMS)} and W a number >= 0")
        out[term] = w
    return out


def eval_fit(category: str, count: int, seed: int, out, *, normals: str = "estimated",
             mask: str = "true", weights=None, stage_a_iterations: int | None = None,
             stage_b_iterations: int | None = None, size: int = 256, workers: int = 1,
             executor: str = "local", ray_address: str | None = None,
             visibility: str | None = None, stage_a_lr: float | None = None,
             stage_b_lr: float | None = None, clearance: float = CLEARANCE,
             stage_b_start: str | None = None, stage_b_weights: dict | None = None,
             settle_frames: int | None = None, progress: bool = True) -> dict:
    from tqdm import tqdm

    from ..deform.data import sample_rows
    from ..io import atomic_path, write_json
    from ..parallel import check_executor, run_tasks
    from ..render import save_png
    from ..synth import SynthConfig, synthesize
    from .fitter import (STAGE_A, STAGE_B, STAGE_B_STARTS, VISIBILITY, resolve_category,
                         with_lr, with_weights)
    from .run import _model

    if normals not in ("gt", "estimated"):
        raise ValueError(f"--normals {normals!r}: expected gt or estimated")
    if mask not in ("true", "estimated"):
        raise ValueError(f"--mask {mask!r}: expected true or estimated")
    if count < 1:
        raise ValueError(f"--count {count}: expected at least 1")
    check_executor(workers, executor)
    if settle_frames is not None and settle_frames < 0:
        raise ValueError(f"--settle-frames {settle_frames}: expected 0 (no settling) or more")
    rows_kept = ROWS if settle_frames != 0 else ROWS[:4]
    if not (math.isfinite(clearance) and 0 <= clearance <= 0.05):
        raise ValueError(f"--clearance {clearance!r}: expected 0 to 0.05 m")
    out = Path(out)
    _model(category, None if weights is None else str(weights))  # a missing model fails here
    stage_a = STAGE_A if stage_a_iterations is None else replace(STAGE_A,
                                                                 iterations=stage_a_iterations)
    stage_b = STAGE_B if stage_b_iterations is None else replace(STAGE_B,
                                                                 iterations=stage_b_iterations)
    for name, lr in (("--stage-a-lr", stage_a_lr), ("--stage-b-lr", stage_b_lr)):
        if lr is not None and not (math.isfinite(lr) and lr > 0):
            raise ValueError(f"{name} {lr!r}: expected a learning rate > 0")
    if stage_a_lr is not None:
        stage_a = with_lr(stage_a, stage_a_lr)
    if stage_b_lr is not None:
        stage_b = with_lr(stage_b, stage_b_lr)
    if stage_b_weights:
        stage_b = with_weights(stage_b, stage_b_weights)
    if stage_b_start is not None:
        if stage_b_start not in STAGE_B_STARTS:
            raise ValueError(f"--stage-b-start {stage_b_start!r}: expected one of "
                             f"{', '.join(STAGE_B_STARTS)}")
        stage_b = replace(stage_b, start=stage_b_start)
    if visibility is not None:
        if visibility not in VISIBILITY:
            raise ValueError(f"--visibility {visibility!r}: expected one of "
                             f"{', '.join(VISIBILITY)}")
        stage_a = replace(stage_a, visibility=visibility)
        stage_b = replace(stage_b, visibility=visibility)
    data = out / "data"
    synthesize(SynthConfig(category=category, count=count, seed=seed, samples_per_garment=1,
                           size=size), data, workers=workers, executor=executor,
               ray_address=ray_address, quiet=not progress)
    rows = sample_rows(data, category)
    calls = [(str(data / row["id"]), category, weights, normals, mask, stage_a, stage_b,
              clearance if clearance > 0 else None, settle_frames) for row in rows]
    per_sample, pictures = [], []
    t0 = time.perf_counter()
    bar = tqdm(total=len(calls), desc=f"eval {category}", unit="image", disable=not progress)
    for rec, both_png, settled_png in run_tasks(_eval_sample, calls, workers=workers,
                                                executor=executor, ray_address=ray_address):
        per_sample.append(rec)
        pictures.append((rec["both"]["cd_x1e3"], rec["id"], both_png, settled_png))
        bar.update(1)
    bar.close()
    per_sample.sort(key=lambda r: r["id"])
    result = {"category": category, "count": len(per_sample), "seed": seed, "normals": normals,
              "mask": mask, "visibility": resolve_category(stage_a, category).visibility,
              "stage_a_lr": resolve_category(stage_a, category).lr,
              "stage_b_lr": resolve_category(stage_b, category).lr,
              "stage_b_start": resolve_category(stage_b, category).start,
              "stage_b_weights": resolve_category(stage_b, category).weights,
              "clearance": clearance}
    for name in rows_kept:
        result[name] = {k: round(float(np.mean([r[name][k] for r in per_sample])), 4)
                        for k in ("cd_x1e3", "iou")}
    result["seconds_per_image"] = round(float(np.mean([r["seconds"] for r in per_sample])), 2)
    settled = [r["settle"] for r in per_sample if "settle" in r]
    if settled:
        result["settle_frames"] = round(float(np.mean([r["frames"] for r in settled])), 1)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    with atomic_path(out / "samples.jsonl") as tmp:
        tmp.write_text("".join(json.dumps(r) + "\n" for r in per_sample))
    lines = [f"# eval {category}: {len(per_sample)} samples of seed {seed}, {normals} normals, "
             f"{mask} mask",
             "", "| stage | CD x 10^3 | IoU |", "|---|---|---|"]
    lines += [f"| {name} | {result[name]['cd_x1e3']:.4f} | {result[name]['iou']:.4f} |"
              for name in rows_kept]
    with atomic_path(out / "eval.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    pictures.sort(key=lambda p: p[0])
    best, worst = pictures[0], pictures[-1]
    save_png(out / "best_worst.png", np.concatenate(
        [np.concatenate([q for q in p[2:] if q is not None], axis=0) for p in (best, worst)],
        axis=1))
    write_json(out / "eval.json", result)
    return result
