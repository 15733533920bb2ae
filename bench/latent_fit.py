"""How a prior's latent fit (paper Eq. 9) finds its code, on the true occupancy of a folder's
garments: ``fit_latent`` as the library runs it against a longer run, a coarse-to-fine run (the
maps drawn on a 64 x 64 lattice first, the fine fit started from that code) and several starts
(the K training codes whose panels agree best with the maps, each fitted, the one whose panels
agree best with the maps kept). Per variant the panel IoU against the true panels on the
256 x 256 lattice ``eval-isp`` measures on (mean and lowest), with ``--mesh`` the sewn rest
mesh's CD x 10^3 against the true rest (and the codes that do not mesh), and the seconds of a
fit.

    python bench/latent_fit.py --category skirt --data DIR [--data DIR2 ...] [--weights W]
        [--variants shipped,iter300,coarse,starts3,starts3_coarse] [--mesh] [--limit N]
        [--threads 2] [--out FILE.json]

One JSON line per folder and variant, the lines also written to ``--out``.
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch

COARSE = 64
"""The lattice of the coarse-to-fine variants' first fit and of the several starts' choice."""


def main() -> None:
    from common import panel_iou, prior_folders, prior_parser, write_json_lines  # cache first

    p = prior_parser(__doc__)
    p.add_argument("--variants", default="shipped,iter300,coarse,starts3,starts3_coarse")
    p.add_argument("--mesh", action="store_true", help="also the rest CD of each fitted code")
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    from warpgarment.isp.data import SIDES, occupancy, side_panels
    from warpgarment.isp.prior import ShapePrior
    from warpgarment.isp.train import EVAL_RESOLUTION, chamfer_x1e3

    variants = args.variants.split(",")
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        p.error(f"--variants {','.join(unknown)}: expected some of {', '.join(VARIANTS)}")
    prior = ShapePrior.load(args.category, args.weights)
    fine = prior.lattice(EVAL_RESOLUTION)
    coarse = prior.lattice(COARSE)
    lines = []
    for data, records in prior_folders(p, args.data, args.category, args.limit):
        for name in variants:
            ious, cds, failures, seconds = [], [], 0, []
            for rec in records:
                panels = [side_panels(rec.pattern, side) for side in SIDES]
                truth = [occupancy(q, fine) for q in panels]
                small = [occupancy(q, coarse) for q in panels]
                t0 = time.perf_counter()
                z = VARIANTS[name](prior, truth, small)
                seconds.append(time.perf_counter() - t0)
                ious.append(panel_iou(prior.panels(z, EVAL_RESOLUTION).occupancy, truth))
                if args.mesh:
                    try:
                        g = prior.mesh(z)
                    except ValueError:
                        failures += 1
                        continue
                    cds.append(chamfer_x1e3(g.rest_positions, g.faces, rec.rest_positions,
                                            rec.faces))
            line = {"data": data, "weights": args.weights or "shipped", "variant": name,
                    "garments": len(records), "panel_iou": round(float(np.mean(ious)), 4),
                    "panel_iou_min": round(float(np.min(ious)), 4),
                    "fit_s": round(float(np.median(seconds)), 3)}
            if args.mesh:
                line.update({"rest_cd_x1e3": round(float(np.mean(cds)), 4) if cds else None,
                             "mesh_failures": failures})
            print(json.dumps(line), flush=True)
            lines.append(line)
    write_json_lines(args.out, lines)


def _starts(prior, maps, k: int) -> list[np.ndarray]:
    """The k training codes whose panels agree best with the maps (the library's start
    first)."""
    from warpgarment.isp.prior import BEST_CODE_RESOLUTION, cv2_resize

    maps = np.stack([cv2_resize(o.astype(np.float32), BEST_CODE_RESOLUTION).reshape(-1) > 0.5
                     for o in maps])
    codes = prior.training_occupancy()
    score = (codes & maps[None]).sum((1, 2)) / np.maximum((codes | maps[None]).sum((1, 2)), 1)
    latents = prior.latents
    return [latents[i] for i in np.argsort(-score, kind="stable")[:k]]


def _several(prior, truth, small, k: int, coarse_first: bool) -> np.ndarray:
    """Each of k starts fitted (coarse first where asked); the code whose panels agree best with
    the coarse maps."""
    from common import panel_iou

    best, best_iou = None, -1.0
    for start in _starts(prior, truth, k):
        z = prior.fit_latent(*small, start=start) if coarse_first else start
        z = prior.fit_latent(*truth, start=z)
        iou = panel_iou(prior.panels(z, COARSE).occupancy, small)
        if iou > best_iou:
            best, best_iou = z, iou
    return best


VARIANTS = {
    "shipped": lambda prior, truth, small: prior.fit_latent(*truth),
    "iter300": lambda prior, truth, small: prior.fit_latent(*truth, iterations=300),
    "coarse": lambda prior, truth, small: prior.fit_latent(
        *truth, start=prior.fit_latent(*small)),
    "starts3": lambda prior, truth, small: _several(prior, truth, small, 3, False),
    "starts3_coarse": lambda prior, truth, small: _several(prior, truth, small, 3, True),
}


if __name__ == "__main__":
    main()
