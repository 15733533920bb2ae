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
fit by CD) in ``--out``. With ``settle.frames=0`` nothing is settled and the rows are the
paper's four (``--set settle.frames=0``: its Table 2 in about two thirds of the time)."""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .settings import FitSettings

ROWS = ("raw", "finetune_only", "vertex_only", "both", "settled", "truth_settled")
NORMALS = ("gt", "estimated")
"""The normal maps ``eval`` fits: the renderer's, or those with :func:`corrupt_normals`."""
MASKS = ("true", "estimated")
"""The masks ``eval`` fits: the rendered one, or that eroded or dilated by a pixel or two."""


def true_garment(sample: dict, row: dict | None = None, templates=()):
    """The garment of a factory sample as the factory made it: its pattern (made again from
    its design and ``garment_seed``, by the design source its manifest ``row`` names: the
    standard generator, the widened one, or the template of that name among ``templates``
    (files; default the shared ones)), the sample's mesh and pattern coordinates (a cut
    garment's: the mesh the factory simulated), rest and deformed positions, and the waistband
    it was draped with (:func:`warpgarment.garment.waistband_faces`)."""
    from ..body import body_model
    from ..body.measure import measure
    from ..garment import WAISTBAND_STIFFNESS, Garment, waistband_faces
    from ..pattern import make_pattern
    from ..synth.factory import garment_pattern, shared_templates

    category = str(sample["category"])
    canonical = body_model("anny").body()
    source = (row or {}).get("design_source", "own")
    seed = int(sample["garment_seed"])
    if source == "own":
        design = sample["design"]
        design = (json.loads(str(design)) if isinstance(design, (str, np.ndarray))
                  else dict(design))
        pattern = make_pattern(category, measure(canonical), seed=seed, **design)
    elif source == "wide":
        pattern = garment_pattern(category, "wide", canonical, seed)
    else:
        name = row.get("template")
        found = [Path(t) for t in (tuple(templates) or shared_templates())
                 if Path(t).stem == name]
        if not found:
            raise ValueError(f"sample {row.get('id')}: drawn from the template {name!r}, which "
                             "is not among the templates given (--template FILE.json)")
        pattern = garment_pattern(category, "template", canonical, seed, found[0])
    if "face_stiffness" in sample:  # a cut garment's, as the factory simulated it
        stiffness = np.asarray(sample["face_stiffness"], np.float64)
    else:
        band = waistband_faces(pattern, sample["face_uv"], sample["panel_ids"])
        stiffness = np.where(band, WAISTBAND_STIFFNESS, 1.0) if band.any() else None
    return Garment(category=category, faces=sample["faces"], uv=sample["uv"],
                   face_uv=sample["face_uv"], panel_ids=sample["panel_ids"],
                   panel_names=tuple(str(n) for n in sample["panel_names"]),
                   seam_edges=sample["seam_edges"],
                   rest_positions=sample["rest_positions"].astype(np.float64),
                   positions=sample["positions"].astype(np.float64), pattern=pattern,
                   report={}, face_stiffness=stiffness)


def _eval_sample(folder: str, category: str, weights, normals: str, mask: str,
                 settings: FitSettings, row: dict | None = None, templates=(),
                 errors: str = "estimator",
                 isp=None) -> tuple[dict, np.ndarray, np.ndarray | None]:
    """Fit one sample both ways; its row of metrics and the overlays of its fit (both stages)
    and of its settled result. ``settings.settle.frames``: the most frames settling the fit and
    the truth take (0: nothing settled, no settled rows, no overlay)."""
    from ..deform.data import sample_body
    from ..render import Camera
    from ..synth.corrupt import estimated_normals
    from ..synth.sample import read_sample
    from .fitter import fit
    from .observation import Observation
    from .run import load_model, metrics, overlay
    from .settle import settle

    frames = settings.settle.frames
    model = load_model(category, weights, isp)
    sid = Path(folder).name
    s = read_sample(folder)
    body, camera = sample_body(s), Camera.from_dict(s["camera"])
    n, m = s["normals"], s["mask"]
    if normals == "estimated":
        rng = np.random.default_rng(int(hashlib.sha256(sid.encode()).hexdigest()[:8], 16) + 1)
        n, m = estimated_normals(n, m, rng, errors=errors, boundary=mask == "estimated")
    obs = Observation(n, m, body, camera)
    truth = {"positions": s["positions"], "faces": s["faces"], "mask": s["mask"]}
    ts = time.perf_counter()
    both = fit(obs, model, settings, progress=False)
    seconds = time.perf_counter() - ts
    if "vertex_from_raw" in both.stages:  # stage B from both starts: one of them is the row
        from_raw = both.stages["vertex_from_raw"]
    else:
        alone = replace(settings, stage_a=replace(settings.stage_a, iterations=0),
                        settle=replace(settings.settle, frames=0))
        from_raw = fit(obs, model, alone, progress=False).stages["vertex"]
    faces = both.garment.faces
    positions = {"raw": both.stages["raw"].positions,
                 "finetune_only": both.stages["finetune"].positions,
                 "vertex_only": from_raw.positions,
                 "both": both.stages["vertex"].positions}
    if frames > 0:
        positions["settled"] = both.settled.positions
        positions["truth_settled"] = settle(true_garment(s, row, templates), s["positions"],
                                            body, frames=frames)[0]
    rec = {"id": sid, "seconds": round(seconds, 2),
           "design": design_label(row)}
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


def _means(records: list, row: str) -> dict:
    return {k: round(float(np.mean([r[row][k] for r in records])), 4) for k in ("cd_x1e3", "iou")}


def design_label(row: dict | None) -> str:
    """What a sample's garment was drawn from: ``own``, ``wide`` or ``template:NAME``."""
    source = (row or {}).get("design_source") or "own"
    return f"template:{row.get('template')}" if source == "template" else source


def eval_fit(category: str, count: int | None, seed: int | None, out, *,
             normals: str = "estimated", mask: str = "true", weights=None, isp=None,
             overrides: dict | None = None, size: int = 256, designs: str = "own",
             templates=(), holdout=(), data=None, split: str = "all", workers: int = 1,
             executor: str = "local", ray_address: str | None = None,
             errors: str = "estimator", progress: bool = True) -> dict:
    """``warpgarment eval``: the rows of the module's docstring for ``count`` samples of the
    factory's ``seed`` (drawn from ``designs``: own, wide, templates or all, with ``templates``
    and ``holdout`` as ``synth`` takes them), or for the samples of a folder ``synth`` made
    (``data``: its ``split``, or all; the first ``count`` if given), fitted by the category's
    settings with ``overrides`` (dotted path -> value,
    :func:`~warpgarment.fit.settings.parse_overrides`) over them. With more than one design
    source among the samples, ``by_design`` has the rows per source. Estimated normals carry
    the errors of the family ``errors`` (:data:`~warpgarment.synth.corrupt.ERRORS`)."""
    from tqdm import tqdm

    from ..deform.data import sample_rows
    from ..io import write_json
    from ..parallel import check_executor, run_tasks
    from ..synth import SynthConfig, synthesize
    from ..synth.corrupt import ERRORS
    from .run import load_model

    if errors not in ERRORS:
        raise ValueError(f"--errors {errors!r}: expected one of {', '.join(ERRORS)}")
    if normals not in NORMALS:
        raise ValueError(f"--normals {normals!r}: expected one of {', '.join(NORMALS)}")
    if mask not in MASKS:
        raise ValueError(f"--mask {mask!r}: expected one of {', '.join(MASKS)}")
    if data is None and (count is None or seed is None):
        raise ValueError("eval: give --count and --seed (samples made here) or --data DIR")
    if count is not None and count < 1:
        raise ValueError(f"--count {count}: expected at least 1")
    if split not in ("test", "val", "train", "all"):
        raise ValueError(f"--split {split!r}: expected test, val, train or all")
    check_executor(workers, executor)
    settings = FitSettings.for_category(category, overrides)
    rows_kept = ROWS if settings.settle.frames != 0 else ROWS[:4]
    out = Path(out)
    load_model(category, weights, isp)  # a missing model fails here
    templates = tuple(str(t) for t in templates)
    if data is None:
        data = out / "data"
        synthesize(SynthConfig(category=category, count=count, seed=seed, samples_per_garment=1,
                               size=size, designs=designs, templates=templates,
                               holdout=tuple(holdout)), data, workers=workers,
                   executor=executor, ray_address=ray_address, quiet=not progress)
    elif not Path(data).is_dir():
        raise ValueError(f"--data {data}: not a folder")
    data = Path(data)
    out.mkdir(parents=True, exist_ok=True)
    rows = sample_rows(data, category, None if split == "all" else (split,))[:count]
    if not rows:
        raise ValueError(f"--data {data}: no {category} samples"
                         + ("" if split == "all" else f" in the {split} split"))
    calls = [(str(data / row["id"]), category, weights, normals, mask, settings, row, templates,
              errors, isp) for row in rows]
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
              "mask": mask, **settings.summary()}
    if normals == "estimated" and errors != "estimator":
        result["errors"] = errors
    for name in rows_kept:
        result[name] = _means(per_sample, name)
    labels = sorted({r["design"] for r in per_sample})
    if len(labels) > 1:
        result["by_design"] = {label: {"count": sum(r["design"] == label for r in per_sample),
                                       **{name: _means([r for r in per_sample
                                                        if r["design"] == label], name)
                                          for name in rows_kept}} for label in labels}
    result["seconds_per_image"] = round(float(np.mean([r["seconds"] for r in per_sample])), 2)
    settled = [r["settle"] for r in per_sample if "settle" in r]
    if settled:
        result["settle_frames"] = round(float(np.mean([r["frames"] for r in settled])), 1)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    _write_reports(out, result, per_sample, pictures, rows_kept,
                   source=f"seed {seed}" if seed is not None else str(data))
    write_json(out / "eval.json", result)
    return result


def _write_reports(out: Path, result: dict, per_sample: list, pictures: list, rows_kept,
                   source: str) -> None:
    """``eval``'s per-sample rows (samples.jsonl), its table (eval.md) and the best and the
    worst fit (best_worst.png)."""
    from ..io import atomic_path
    from ..render import save_png

    errors = result.get("errors")
    with atomic_path(out / "samples.jsonl") as tmp:
        tmp.write_text("".join(json.dumps(r) + "\n" for r in per_sample))
    lines = [f"# eval {result['category']}: {len(per_sample)} samples of "
             f"{source}, "
             f"{result['normals']}{f' ({errors})' if errors else ''} normals, "
             f"{result['mask']} mask",
             "", "| stage | CD x 10^3 | IoU |", "|---|---|---|"]
    lines += [f"| {name} | {result[name]['cd_x1e3']:.4f} | {result[name]['iou']:.4f} |"
              for name in rows_kept]
    for label, got in result.get("by_design", {}).items():
        lines += ["", f"{label} ({got['count']}): " + ", ".join(
            f"{name} {got[name]['cd_x1e3']:.4f} / {got[name]['iou']:.4f}" for name in rows_kept)]
    with atomic_path(out / "eval.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    pictures.sort(key=lambda p: p[0])
    best, worst = pictures[0], pictures[-1]
    save_png(out / "best_worst.png", np.concatenate(
        [np.concatenate([q for q in p[2:] if q is not None], axis=0) for p in (best, worst)],
        axis=1))

