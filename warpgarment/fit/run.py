"""``warpgarment fit``: one image's files in, the fitted garment's files out (written into a
temporary folder beside ``--out`` and moved into place, so a failed fit leaves nothing partial)."""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from .fitter import STAGE_A, STAGE_B, FitResult, Observation, StageSettings, fit


def overlay(obs: Observation, positions: np.ndarray, faces: np.ndarray, title: str) -> np.ndarray:
    """The input normal map with the fitted garment's rendered outline (red) and the input mask's
    outline (green), RGB uint8."""
    import cv2

    from ..render import encode_normals, render
    from ..synth.factory import GARMENT_DEPTH_OFFSET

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
    from ..render import render
    from ..synth.factory import GARMENT_DEPTH_OFFSET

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


def fit_command(normal, mask, body_json, category: str, out, *, truth=None, weights=None,
                quiet: bool = False, stage_a: StageSettings = STAGE_A,
                stage_b: StageSettings = STAGE_B, settle_iterations: int = 0) -> dict:
    """Fit one image and write its files into ``out``; returns ``fit.json``'s content."""
    from ..deform import DeformationModel
    from ..export import write_garment_stage
    from ..io import write_json, write_ply
    from ..pattern import CATEGORIES, draw_pattern
    from ..render import save_png
    from .observation import read_observation

    if category not in CATEGORIES:
        raise ValueError(f"--category {category!r}: expected one of {', '.join(CATEGORIES)}")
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
    model = DeformationModel.load(category, weights)
    t_load = time.perf_counter()
    result = fit(obs, model, stage_a=stage_a, stage_b=stage_b,
                 settle_iterations=settle_iterations, progress=not quiet)
    g = result.garment
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        write_ply(tmp / "garment.ply", g.positions, g.faces)
        write_ply(tmp / "rest.ply", g.rest_positions, g.faces)
        save_png(tmp / "pattern.png", draw_pattern(g.pattern))
        (tmp / "pattern.svg").write_text(pattern_svg(g.pattern))
        stages = {}
        for name, st in result.stages.items():
            save_png(tmp / f"overlay_{name}.png", overlay(obs, st.positions, g.faces, name))
            stages[name] = {"iterations": len(st.losses), "best_iteration": st.best_iteration,
                            "seconds": round(st.seconds, 2),
                            "losses": st.losses[st.best_iteration] if st.losses else {},
                            **metrics(obs, st.positions, g.faces, truth_arrays)}
        plot_losses(result, tmp / "losses.png")
        spec = json.loads(Path(body_json).read_text())
        write_garment_stage(tmp / "garment.usdc", g, obs.body, skinned=False,
                            pose=spec["pose"], offset=spec.get("offset", (0.0, 0.0, 0.0)))
        report = {"category": category, "vertices": g.vertex_count, "faces": int(len(g.faces)),
                  "stages": stages, "seconds": {**result.seconds,
                                                "load": round(t_load - t0, 2),
                                                "total": round(time.perf_counter() - t0, 2)},
                  "prediction_seconds": result.prediction.seconds}
        write_json(tmp / "fit.json", report)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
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
