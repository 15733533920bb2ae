"""Pictures of a trained D (docs/deform_<category>.png): for a few samples, the input normal map
(estimated-looking, as the fitter gets it), D's occupancy maps (front and back) with the true
panels' outlines (orange), and the predicted garment's normals rendered with the body beside the
true ones.

Run: ``python docs/deform_pictures.py --category shirt --data data/synth_seed1 [--weights W]``.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from figures import pictures_parser, save_figure


def main() -> None:
    os.environ.setdefault("WARPGARMENT_KERNEL_CACHE",
                          str(Path(__file__).resolve().parents[1] / ".cache" / "warp"))
    args = pictures_parser(__doc__).parse_args()
    import torch

    torch.set_num_threads(2)
    from warpgarment.body.measure import measure
    from warpgarment.deform import DeformationModel
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.isp.data import canonical_body, pattern_in_layout
    from warpgarment.pattern import make_pattern
    from warpgarment.render import GARMENT_DEPTH_OFFSET, Camera, encode_normals, render
    from warpgarment.synth.corrupt import corrupt_normals
    from warpgarment.synth.sample import read_sample

    measures = measure(canonical_body())
    model = DeformationModel.load(args.category, args.weights)
    rows = sample_rows(Path(args.data), args.category)
    test = [r for r in rows if r["split"] == "test"]
    if len(test) < args.count:   # a folder of unseen garments: few of them fall in the test split
        test = rows
    pick = [test[k] for k in np.unique(np.linspace(0, len(test) - 1, args.count).astype(int))]
    fig, axes = plt.subplots(len(pick), 5, figsize=(15, 3.2 * len(pick)), dpi=90,
                             squeeze=False)
    for row, ax in zip(pick, axes):
        s = read_sample(Path(args.data) / row["id"])
        body, cam = sample_body(s), Camera.from_dict(s["camera"])
        est_n, est_m = corrupt_normals(s["normals"], s["mask"], np.random.default_rng(0))
        pred = model.predict(est_n, est_m, body, cam)
        g = pred.garment
        r = render([(g.positions, g.faces), body], cam, depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
        m = r.mask(0)
        iou = (m & s["mask"]).sum() / max((m | s["mask"]).sum(), 1)
        ax[0].imshow(encode_normals(est_n, est_m))
        ax[0].set_title(f"{row['id']}: input (estimated)", fontsize=8)
        lo, hi = model.prior.domain
        # the occupancy maps are in the prior's UV layout (an open front's halves apart)
        pattern = pattern_in_layout(make_pattern(args.category, measures, **s["design"]))
        for k, name in enumerate(("front", "back")):
            ax[1 + k].imshow(pred.occupancy[k], cmap="gray", vmin=0, vmax=1,
                             extent=(lo[0], hi[0], lo[1], hi[1]))
            for p in pattern.panels:
                if p.side == (1 if k == 0 else -1):
                    o = np.vstack([p.outline, p.outline[:1]])
                    ax[1 + k].plot(o[:, 0], o[:, 1], color="tab:orange", lw=1)
            ax[1 + k].set_title(f"occupancy {name} (D)", fontsize=8)
        ax[3].imshow(encode_normals(np.where(m[..., None], r.normals, 0), m))
        ax[3].set_title(f"predicted garment, IoU {iou:.3f}", fontsize=8)
        ax[4].imshow(encode_normals(s["normals"], s["mask"]))
        ax[4].set_title("ground truth", fontsize=8)
        for a in ax:
            a.set_xticks([])
            a.set_yticks([])
    fig.tight_layout()
    save_figure(fig, Path(args.out) / f"deform_{args.category}.png")


if __name__ == "__main__":
    main()
