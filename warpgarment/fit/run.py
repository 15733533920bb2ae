"""``warpgarment fit``: one image's files in, the fitted garment's files out (written into a
temporary folder beside ``--out`` and moved into place, so a failed fit leaves nothing partial)."""

from __future__ import annotations

import functools
import json
import sys
import time
from pathlib import Path

import numpy as np

from .fitter import FitResult, fit
from .observation import Observation
from .settings import FitSettings


def overlay(obs: Observation, positions: np.ndarray, faces: np.ndarray, title: str) -> np.ndarray:
    """The input normal map with the fitted garment's rendered outline (red) and the input mask's
    outline (green), RGB uint8."""
    import cv2

    from ..render import GARMENT_DEPTH_OFFSET, encode_normals, render

    img = encode_normals(obs.normal_map, obs.mask).copy()
    img[~obs.mask] = 40
    r = render([(positions, faces), obs.body], obs.camera,
               depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
    scale = max(1, 512 // img.shape[0])
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    for m, color in ((obs.mask, (60, 220, 60)), (r.mask(0), (230, 40, 40))):
        up = cv2.resize(m.astype(np.uint8), None, fx=scale, fy=scale,
                        interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(up, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, contours, -1, color, 1)
    cv2.putText(img, title, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                cv2.LINE_AA)
    return img


def photo_overlay(photo: np.ndarray, body, camera, faces: np.ndarray,
                  states: dict) -> np.ndarray:
    """The photo beside each state of the garment rendered shaded over it (the photo in the
    camera's frame, any size of the camera's aspect; ``states``: title -> positions (V, 3)),
    side by side, RGB uint8."""
    import cv2

    from ..render import GARMENT_DEPTH_OFFSET, render

    h, w = photo.shape[:2]
    cam = camera.resized(w, h)
    light = np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])
    color = np.array([70.0, 130.0, 235.0])
    panels = [photo.copy()]
    for title, x in states.items():
        r = render([(x, faces), body], cam, depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
        m = r.mask(0)
        shade = np.clip(np.abs(r.normals @ light), 0.0, 1.0)[..., None] * 0.75 + 0.25
        img = photo.astype(np.float32)
        img[m] = 0.35 * img[m] + 0.65 * (shade[m] * color)
        img = np.clip(img, 0, 255).astype(np.uint8)
        contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, contours, -1, (255, 255, 255), 1)
        panels.append(img)
    for img, title in zip(panels, ("photo", *states)):
        cv2.putText(img, title, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3,
                    cv2.LINE_AA)
        cv2.putText(img, title, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return np.concatenate(panels, axis=1)


def read_photo(path, camera) -> np.ndarray:
    """A photo in the camera's frame, RGB uint8 (H, W, 3): any size of the camera's aspect."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"--photo {path}: no such file")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"--photo {path}: not an image OpenCV can read")
    h, w = img.shape[:2]
    if abs(w * camera.height - h * camera.width) > max(camera.width, camera.height):
        raise ValueError(f"--photo {path}: {w} x {h} px, not the camera's aspect "
                         f"({camera.width} x {camera.height}): expected the photo in the "
                         "camera's frame")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def plot_losses(result: FitResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_path

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5), dpi=100)
    for ax, name in zip(axes, ("finetune", "vertex")):
        st = result.stages[name]
        for term in ("total", "cd", "normal", "strain", "bend", "collision"):
            values = [max(row.get(term, np.nan), 1e-8) for row in st.losses]
            if values:
                ax.semilogy(values, label=term)
        ax.axvline(st.best_iteration, color="k", lw=0.5, ls="--")
        ax.set_title(f"stage {'A (fine-tune D)' if name == 'finetune' else 'B (vertices)'}")
        ax.set_xlabel("iteration")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def metrics(obs: Observation, positions, faces, truth: dict | None) -> dict:
    """Penetration; with the true sample, CD x 10^3 and mask IoU."""
    from ..isp.train import chamfer_x1e3
    from ..render import GARMENT_DEPTH_OFFSET, render

    depth = -np.asarray(obs.body.collider(query_radius=0.05).signed_distance(positions))
    out = {"max_penetration_m": float(max(depth.max(), 0.0)),
           "fraction_inside": float((depth > 0).mean())}
    r = render([(positions, faces), obs.body], obs.camera,
               depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
    m = r.mask(0)
    out["iou"] = float((m & obs.mask).sum() / max((m | obs.mask).sum(), 1))
    if truth is not None:
        out["cd_x1e3"] = chamfer_x1e3(positions, faces, truth["positions"].astype(np.float64),
                                      truth["faces"])
        t = np.asarray(truth["mask"], bool)
        out["iou_true_mask"] = float((m & t).sum() / max((m | t).sum(), 1))
    return out


def load_model(category: str, weights=None, isp=None):
    """D (the weights at ``weights``, default the shipped ones) with its shape prior (``isp``,
    default the shipped one), loaded once per process (a batch fits many images with it; the
    fit tunes a copy)."""
    return _load_model(category, None if weights is None else str(weights),
                       None if isp is None else str(isp))


@functools.lru_cache(maxsize=2)
def _load_model(category: str, weights: str | None, isp: str | None):
    from ..deform import DeformationModel
    from ..isp import ShapePrior

    prior = None if isp is None else ShapePrior.load(category, isp)
    return DeformationModel.load(category, weights, prior=prior)


def fit_command(normal, mask, body_json, category: str, out, *, truth=None, weights=None,
                isp=None,
                quiet: bool = False, settings: FitSettings | None = None, inputs=None,
                extra: dict | None = None, photo=None) -> dict:
    """Fit one image and write its files into ``out``; returns ``fit.json``'s content.

    ``garment.ply`` is the garment as the image shows it (after both stages), ``settled.ply``
    the same garment at rest on the still body (with settling on), ``garment.usdc`` holds both
    (the garment's ``state`` variants ``fitted``, selected, and ``settled``) and ``fit.json``
    the metrics of both (``states``; the settled one's ``at_rest``: whether settling came to
    rest within its frames, a warning on stderr where not), of every stage (``stages``) and
    how the rest pattern was meshed (``pattern``: ``latent_blend``, 1 where at the code fitted
    to D's prediction, and any ``short_seams``; :meth:`~warpgarment.isp.ShapePrior.mesh_toward`).
    ``photo``: the photo in the camera's frame (:func:`read_photo`), drawn under both states in
    ``photo_overlay.png``.
    ``settings``: the fit's (default: :meth:`FitSettings.for_category`); ``inputs``: a folder
    copied into ``out/inputs`` (what ``--processed`` made the image's inputs from); ``extra``:
    more keys for ``fit.json``."""
    from ..export import write_garment_stage
    from ..io import atomic_folder, write_json, write_ply
    from ..pattern import CATEGORIES, draw_pattern
    from ..render import save_png
    from .observation import read_observation

    if category not in CATEGORIES:
        raise ValueError(f"--category {category!r}: expected one of {', '.join(CATEGORIES)}")
    settings = (FitSettings.for_category(category) if settings is None else settings).check()
    t0 = time.perf_counter()
    obs = read_observation(normal, mask, body_json)
    truth_arrays = None
    if truth is not None:
        if not Path(truth).is_file():
            raise ValueError(f"--truth {truth}: no such file")
        with np.load(truth, allow_pickle=False) as d:
            missing = [k for k in ("positions", "faces", "mask") if k not in d.files]
            if missing:
                raise ValueError(f"--truth {truth}: missing array(s) {missing}")
            truth_arrays = {k: d[k] for k in ("positions", "faces", "mask")}
    photo_rgb = None if photo is None else read_photo(photo, obs.camera)
    model = load_model(category, weights, isp)
    t_load = time.perf_counter()
    result = fit(obs, model, settings, progress=not quiet)
    g, settled = result.garment, result.settled
    with atomic_folder(out) as tmp:
        write_ply(tmp / "garment.ply", g.positions, g.faces)
        if settled is not None:
            write_ply(tmp / "settled.ply", settled.positions, g.faces)
        write_ply(tmp / "rest.ply", g.rest_positions, g.faces)
        save_png(tmp / "pattern.png", draw_pattern(g.pattern))
        (tmp / "pattern.svg").write_text(pattern_svg(g.pattern))
        stages = {}
        for name, st in result.stages.items():
            save_png(tmp / f"overlay_{name}.png", overlay(obs, st.positions, g.faces, name))
            stages[name] = {"iterations": len(st.losses), "best_iteration": st.best_iteration,
                            "seconds": round(st.seconds, 2), **st.settings,
                            "losses": st.losses[st.best_iteration] if st.losses else {},
                            **metrics(obs, st.positions, g.faces, truth_arrays)}
        plot_losses(result, tmp / "losses.png")
        spec = json.loads(Path(body_json).read_text())
        write_garment_stage(tmp / "garment.usdc", g, obs.body, skinned=False,
                            pose=spec["pose"], offset=spec.get("offset", (0.0, 0.0, 0.0)),
                            states=None if settled is None else {"settled": settled.positions})
        written = {"fitted": ("garment.ply", "vertex"), "settled": ("settled.ply", "settle")}
        states = {name: {"file": f, "stage": st, **{k: stages[st][k] for k in
                                                    ("iou", "cd_x1e3", "iou_true_mask",
                                                     "max_penetration_m") if k in stages[st]}}
                  for name, (f, st) in written.items() if st in stages}
        if "settled" in states:  # whether settling came to rest within its frames
            rest = bool(result.stages["settle"].losses[0]["at_rest"])
            states["settled"]["at_rest"] = rest
            if not rest:
                print(f"warpgarment fit: warning: {Path(out) / 'settled.ply'} did not come to "
                      f"rest in {settings.settle.frames} frames (it may slide on the body)",
                      file=sys.stderr)
        if photo_rgb is not None:
            save_png(tmp / "photo_overlay.png", photo_overlay(
                photo_rgb, obs.body, obs.camera, g.faces,
                {name: result.stages[st].positions for name, (_, st) in written.items()
                 if st in result.stages}))
        predicted = result.prediction.garment.report
        report = {"category": category, "vertices": g.vertex_count, "faces": int(len(g.faces)),
                  "states": states, "stages": stages, "seconds": {**result.seconds,
                                                "load": round(t_load - t0, 2),
                                                "total": round(time.perf_counter() - t0, 2)},
                  "prediction_seconds": result.prediction.seconds,
                  "pattern": {"latent_blend": predicted.get("latent_blend", 1.0),
                              "short_seams": predicted.get("short_seams", [])},
                  **(extra or {})}
        if inputs is not None:
            import shutil

            shutil.copytree(inputs, tmp / "inputs")
        write_json(tmp / "fit.json", report)
    return report


def pattern_svg(pattern) -> str:
    """The panels' outlines as SVG polygons (metres -> millimetres, y down), front then back."""
    lo = np.min([p.outline.min(0) for p in pattern.panels], 0)
    hi = np.max([p.outline.max(0) for p in pattern.panels], 0)
    gap = 0.05
    widths = [float(np.ptp(p.outline[:, 0])) for p in pattern.panels]
    total = sum(widths) + gap * (len(widths) + 1)
    h = hi[1] - lo[1] + 2 * gap
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{total * 1000:.0f}mm" '
             f'height="{h * 1000:.0f}mm" viewBox="0 0 {total * 1000:.1f} {h * 1000:.1f}">']
    x = gap
    for p, w in zip(pattern.panels, widths):
        o = p.outline - [p.outline[:, 0].min(), 0]
        pts = " ".join(f"{(x + u) * 1000:.1f},{(hi[1] + gap - v) * 1000:.1f}" for u, v in o)
        parts.append(f'<polygon points="{pts}" fill="none" stroke="black" stroke-width="1">'
                     f'<title>{p.name}</title></polygon>')
        x += w + gap
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


BATCH_FILES = ("normal.png", "mask.png", "body.json")
"""What each image's sub-folder of ``fit --batch DIR`` holds (as ``synth`` lays samples out; a
``sample.npz`` beside them is used as the truth)."""


def _fit_batch_item(folder: str, out: str, category: str, weights, isp,
                    settings: FitSettings | None) -> dict:
    """Fit one sub-folder; the image's own bad input becomes an ``error`` row, not a raise."""
    folder = Path(folder)
    truth = folder / "sample.npz"
    t0 = time.perf_counter()
    try:
        report = fit_command(*(folder / f for f in BATCH_FILES), category, out,
                             truth=truth if truth.is_file() else None, weights=weights,
                             isp=isp, quiet=True, settings=settings)
    except (ValueError, FileNotFoundError) as exc:
        return {"id": folder.name, "error": str(exc)}
    row = {"id": folder.name}
    for state, prefix in (("fitted", ""), ("settled", "settled_")):
        got = report["states"].get(state, {})
        row.update({prefix + k: round(got[k], 4) for k in ("iou", "cd_x1e3") if k in got})
    return {**row, "seconds": round(time.perf_counter() - t0, 2)}


def fit_batch(batch, category: str, out, *, weights=None, isp=None, workers: int = 1,
              executor: str = "local", ray_address: str | None = None,
              settings: FitSettings | None = None, quiet: bool = False) -> dict:
    """``fit --batch DIR``: fit every sub-folder of ``batch`` that holds an image
    (:data:`BATCH_FILES`) into ``out/<name>/``, on local workers or Ray.

    Resumable: an image whose ``out/<name>/fit.json`` exists is skipped. ``out/batch.jsonl``
    gets one line per image as it finishes (id; iou, and cd_x1e3 when there is a truth, of the
    fitted garment, ``garment.ply``; the same of the settled one, ``settled_iou`` and
    ``settled_cd_x1e3``; seconds; or ``error``: why its input was refused). Returns the run's
    summary (their means)."""
    from tqdm import tqdm

    from ..parallel import check_executor, run_tasks

    batch, out = Path(batch), Path(out)
    check_executor(workers, executor)
    if not batch.is_dir():
        raise ValueError(f"--batch {batch}: no such folder")
    folders = sorted(p for p in batch.iterdir() if p.is_dir() and (p / BATCH_FILES[0]).is_file())
    if not folders:
        raise ValueError(f"--batch {batch}: no sub-folder with a {BATCH_FILES[0]} "
                         f"(expected one folder per image holding {', '.join(BATCH_FILES)})")
    out.mkdir(parents=True, exist_ok=True)
    todo = [f for f in folders if not (out / f.name / "fit.json").is_file()]
    calls = [(str(f), str(out / f.name), category, weights, isp, settings) for f in todo]
    rows, t0 = [], time.perf_counter()
    bar = tqdm(total=len(todo), desc=f"fit {category}", unit="image", disable=quiet)
    with open(out / "batch.jsonl", "a") as log:
        for row in run_tasks(_fit_batch_item, calls, workers=workers, executor=executor,
                             ray_address=ray_address):
            rows.append(row)
            log.write(json.dumps(row, sort_keys=True) + "\n")
            log.flush()
            bar.update(1)
            bar.set_postfix(failed=sum("error" in r for r in rows))
    bar.close()
    done = [r for r in rows if "error" not in r]
    summary = {"images": len(folders), "skipped": len(folders) - len(todo), "fitted": len(done),
               "failed": len(rows) - len(done),
               "seconds": round(time.perf_counter() - t0, 1)}
    for key in ("iou", "cd_x1e3", "settled_iou", "settled_cd_x1e3"):
        vals = [r[key] for r in done if key in r]
        if vals:
            summary[key] = round(float(np.mean(vals)), 4)
    return summary
