"""How fine D's occupancy lattice must be over a prior's UV domain: per garment, the true panels'
occupancy drawn on an R x R lattice of the prior's domain (what a perfect D would predict at
that resolution), ``fit_latent`` on it, and the panel IoU of the fitted code's panels against
the true panels on the 256 x 256 lattice ``eval-isp`` measures on.

    python bench/occupancy_grid.py --category skirt --data DIR [--data DIR2 ...]
        [--weights W] [--grids 64,96,128,256] [--limit N] [--threads 2] [--out FILE.json]
        [--deform [--deform-weights D]]

A wider design space widens the prior's domain, so at a fixed R each lattice cell covers more
cloth. With ``--deform``, D's own prediction instead (``DeformationModel.predict(...,
resolution=R)`` from the sample's estimated-looking normals, seeded as ``eval-deform`` seeds
them; ``--weights`` then must be the prior D was trained with): the panel IoU of its fitted
code, the rendered mask's IoU and the deformed mesh's CD x 10^3 against the truth, and the
seconds of a prediction. ``DIR`` then holds 256 px samples. One JSON line per folder and grid,
the lines also written to ``--out``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    from common import panel_iou, prior_folders, prior_parser, write_json_lines  # cache first

    p = prior_parser(__doc__)
    p.add_argument("--grids", default="64,96,128,256")
    p.add_argument("--deform", action="store_true", help="D's prediction at each grid")
    p.add_argument("--deform-weights", default=None, help="D weights (default: the shipped D)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    from warpgarment.isp.data import SIDES, occupancy, side_panels
    from warpgarment.isp.prior import ShapePrior
    from warpgarment.isp.train import EVAL_RESOLUTION

    prior = ShapePrior.load(args.category, args.weights)
    model = None
    if args.deform:
        from warpgarment.deform import DeformationModel

        model = DeformationModel.load(args.category, args.deform_weights, prior=prior)
    grids = [int(g) for g in args.grids.split(",")]
    span = float(np.ptp(prior.domain, axis=0).max())
    fine = prior.lattice(EVAL_RESOLUTION)
    lines = []
    for data, records in prior_folders(p, args.data, args.category, args.limit):
        for grid in grids:
            coarse = prior.lattice(grid)
            ious, extra = [], {"mask_iou": [], "cd_x1e3": [], "seconds": []}
            for rec in records:
                panels = [side_panels(rec.pattern, side) for side in SIDES]
                if model is None:
                    z = prior.fit_latent(*[occupancy(q, coarse) for q in panels])
                else:
                    z = _predicted(model, Path(data) / f"{rec.id}_00", grid, extra)
                truth = [occupancy(q, fine) for q in panels]
                ious.append(panel_iou(prior.panels(z, EVAL_RESOLUTION).occupancy, truth))
            line = {"data": data, "weights": args.weights or "shipped", "grid": grid,
                    "cell_mm": round(span / grid * 1e3, 1), "garments": len(records),
                    "panel_iou": round(float(np.mean(ious)), 4),
                    "panel_iou_min": round(float(np.min(ious)), 4)}
            if model is not None:
                line.update({"deform": args.deform_weights or "shipped",
                             **{k: round(float(np.mean(v)), 4) for k, v in extra.items()}})
            print(json.dumps(line), flush=True)
            lines.append(line)
    write_json_lines(args.out, lines)


def _predicted(model, folder: Path, grid: int, out: dict) -> np.ndarray:
    """D's prediction of one sample at a grid: its latent code; the mask IoU, the CD and the
    seconds appended to ``out``."""
    import hashlib

    from warpgarment.deform.data import sample_body
    from warpgarment.isp.train import chamfer_x1e3
    from warpgarment.render import GARMENT_DEPTH_OFFSET, Camera, render
    from warpgarment.synth.corrupt import estimated_normals
    from warpgarment.synth.sample import read_sample

    sample = read_sample(folder)
    body = sample_body(sample)
    camera = Camera.from_dict(sample["camera"])
    seed = int(hashlib.sha256(folder.name.encode()).hexdigest()[:8], 16) + 1
    normals, mask = estimated_normals(sample["normals"], sample["mask"],
                                      np.random.default_rng(seed))
    pred = model.predict(normals, mask, body, camera, resolution=grid)
    g = pred.garment
    r = render([(g.positions, g.faces), body], camera, depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
    m, t = r.mask(0), np.asarray(sample["mask"], bool)
    out["mask_iou"].append((m & t).sum() / max((m | t).sum(), 1))
    out["cd_x1e3"].append(chamfer_x1e3(g.positions, g.faces,
                                       sample["positions"].astype(np.float64), sample["faces"]))
    out["seconds"].append(pred.seconds["total"])
    return pred.latent


if __name__ == "__main__":
    main()
