"""Pictures of a trained ISP prior (docs/isp_<category>_*.png):

- ``_panels.png``: for a few test garments, the true panels (grey) and the recovered ones (fit_latent
  on the true occupancy, then traced), outlines coloured by seam label, front and back; and each
  recovered garment's sewn rest mesh on the canonical body.
- ``_walk.png``: a latent-space walk: the panels of codes interpolated between two training
  garments' codes.

Run: ``python docs/isp_pictures.py --category shirt --data /work/data/synth [--weights W]``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from figures import pictures_parser, save_figure


def _outline(ax, panel, colors, lw=1.5, alpha=1.0):
    pts = np.vstack([panel.outline, panel.outline[:1]])
    for k, lab in enumerate(panel.labels):
        ax.plot(pts[k:k + 2, 0], pts[k:k + 2, 1], color=colors[lab], lw=lw, alpha=alpha)


def main() -> None:
    args = pictures_parser(__doc__).parse_args()

    from warpgarment.body import body_model
    from warpgarment.isp import ShapePrior
    from warpgarment.isp.data import (SIDES, occupancy, pattern_in_layout, read_garments,
                                      side_panels)
    from warpgarment.render.preview import PreviewMesh, preview

    prior = ShapePrior.load(args.category, args.weights)
    tests = [r for r in read_garments(args.data, args.category, ("test",))][: args.count]
    cmap = plt.get_cmap("tab10")
    colors = {lab: cmap(k % 10) for k, lab in enumerate(prior.labels)}
    grid = prior.lattice(256)
    body = body_model("anny").body()
    fig, axes = plt.subplots(len(tests), 3, figsize=(11, 3.6 * len(tests)), dpi=90,
                             squeeze=False)
    for row, rec in zip(axes, tests):
        truth = [occupancy(side_panels(rec.pattern, s), grid) for s in SIDES]
        z = prior.fit_latent(truth[0], truth[1])
        pattern = pattern_in_layout(prior.pattern(z, 256))   # drawn in the prior's layout
        garment = prior.mesh(z)
        for ax, side, name in zip(row[:2], SIDES, ("front", "back")):
            for p in side_panels(rec.pattern, side):
                ax.fill(p.outline[:, 0], p.outline[:, 1], color="0.85", zorder=0)
            for p in side_panels(pattern, side):
                _outline(ax, p, colors)
            ax.set_aspect("equal")
            ax.set_title(f"{rec.id} {name}: true (grey), recovered", fontsize=8)
            ax.tick_params(labelsize=6)
        img = preview([PreviewMesh(body.vertices, body.faces, (0.8, 0.75, 0.7)),
                       PreviewMesh(garment.rest_positions, garment.faces, (0.3, 0.5, 0.8))],
                      size=320, pitch=0.1)
        row[2].imshow(img)
        row[2].axis("off")
        row[2].set_title(f"sewn rest mesh, {garment.vertex_count} vertices", fontsize=8)
    handles = [plt.Line2D([], [], color=c, label=lab) for lab, c in colors.items()]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    out = Path(args.out)
    save_figure(fig, out / f"isp_{args.category}_panels.png")

    # a latent walk from the first training garment's code to the code farthest from it
    codes = prior.latents
    a, b = codes[0], codes[int(np.argmax(((codes - codes[0]) ** 2).sum(1)))]
    steps = np.linspace(0, 1, 6)
    fig, axes = plt.subplots(2, len(steps), figsize=(2.2 * len(steps), 4.6), dpi=90)
    for k, t in enumerate(steps):
        pattern = pattern_in_layout(prior.pattern((1 - t) * a + t * b, 192))
        for r, side in enumerate(SIDES):
            ax = axes[r, k]
            for p in side_panels(pattern, side):
                _outline(ax, p, colors, lw=1.2)
            ax.set_aspect("equal")
            ax.set_xlim(*prior.domain[:, 0])
            ax.set_ylim(*prior.domain[:, 1])
            ax.axis("off")
            ax.set_title(f"t = {t:.1f} {'front' if side > 0 else 'back'}", fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / f"isp_{args.category}_walk.png")


if __name__ == "__main__":
    main()
