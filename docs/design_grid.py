"""Pictures of the widened design space: ``docs/design_grid.png``, one row per category, six
draws of ``make_pattern(category, ..., wide=True)`` at seeds 0-5 (skirts and dresses in the panel
counts the factory draws them in, :data:`warpgarment.synth.factory.WIDE_GORES`), each draped on
the canonical body as the factory drapes it and drawn from the front over the body; the title
gives the design values.

    python docs/design_grid.py [--seeds 6] [--out docs/design_grid.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from figures import save_figure  # noqa: E402

SHOWN = {"length": "len", "flare": "flare", "hilo": "hilo", "slant": "slant", "sleeve": "sleeve",
         "neck_width": "neck", "leg": "leg", "width": "width", "panels": "panels",
         "hanky": "hanky", "vee": "vee", "closed": "closed", "gather": "gather",
         "sleeve_room": "room", "bell": "bell"}


def main(argv=None) -> None:
    import torch

    torch.set_num_threads(1)
    from warpgarment.body import body_model
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import CATEGORIES, make_pattern
    from warpgarment.synth.factory import WIDE_GORES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "design_grid.png")
    args = ap.parse_args(argv)
    body = body_model("anny").body()
    m = measure(body)
    fig, axes = plt.subplots(len(CATEGORIES), args.seeds,
                             figsize=(2.0 * args.seeds, 3.2 * len(CATEGORIES)), squeeze=False)
    for row, category in zip(axes, CATEGORIES):
        for seed, ax in enumerate(row):
            gores = WIDE_GORES.get(category, (2,))
            panels = gores[int(np.random.default_rng([seed, 1]).integers(len(gores)))]
            pattern = make_pattern(category, m, seed=seed, panels=panels, wide=True)
            ax.scatter(body.vertices[::5, 0], body.vertices[::5, 1], s=0.2, c="0.75")
            try:
                g = drape(pattern, body, spacing=0.035)
                ax.triplot(g.rest_positions[:, 0], g.rest_positions[:, 1], g.faces, lw=0.25,
                           color="tab:blue")
            except ValueError as exc:  # a design that does not sew: shown as such
                ax.text(0, 0, f"not sewn:\n{exc}"[:80], fontsize=5, ha="center")
            d = pattern.design
            values = [f"{SHOWN[k]} {d[k]:.2f}" if k != "panels" else f"{d[k]} gores"
                      for k in SHOWN if k in d]
            ax.set_title(f"{category} {seed}\n" + "\n".join(
                ", ".join(values[i:i + 3]) for i in range(0, len(values), 3)), fontsize=5.5)
            ax.set_aspect("equal")
            ax.set_xlim(-0.6, 0.6)
            ax.set_ylim(-0.95, 0.85)
            ax.axis("off")
        print(category, flush=True)
    fig.tight_layout()
    save_figure(fig, args.out, dpi=100)


if __name__ == "__main__":
    main()
