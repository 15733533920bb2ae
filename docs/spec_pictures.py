"""Pictures of the shared sewing-pattern templates as `warpgarment.pattern.spec` reads them:
``docs/spec_templates.png``, one row per template: its panels at the template's own values, then
at seeds 0, 1 and 2 (parameters drawn within the template's ranges). Stitched sides share a
colour; curved edges are sampled at 1 cm.

    python docs/spec_pictures.py [--patterns ../shared/patterns]

The templates are Maria Korosteleva's (Garment-Pattern-Generator, MIT licence)."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from figures import save_figure  # noqa: E402

from warpgarment.pattern.spec import read_spec  # noqa: E402


def draw(ax, spec, title):
    colours = plt.get_cmap("tab20")
    stitched = {}
    for k, refs in enumerate(spec.stitches):
        for ref in refs:
            stitched[ref] = colours(k % 20)
    x0 = 0.0
    for name in spec.panels:
        pts, owner = spec.outline(name, 0.01)
        pts = pts - [pts[:, 0].min(), 0.0] + [x0, 0.0]
        loop = np.vstack([pts, pts[:1]])
        own = np.append(owner, owner[0])
        for e in np.unique(owner):
            sel = np.flatnonzero(own == e)
            sel = np.append(sel, sel[-1] + 1) if sel[-1] + 1 < len(loop) else sel
            ax.plot(loop[sel, 0], loop[sel, 1], color=stitched.get((name, int(e)), "0.3"),
                    lw=2.0 if (name, int(e)) in stitched else 0.8)
        ax.text(pts[:, 0].mean(), pts[:, 1].mean(), name, fontsize=5, ha="center")
        x0 = pts[:, 0].max() + 0.05
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=7)
    ax.axis("off")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--patterns", default=str(Path(__file__).resolve().parents[2] / "shared" /
                                             "patterns"))
    p.add_argument("--out", default=str(Path(__file__).resolve().parent / "spec_templates.png"))
    args = p.parse_args()
    paths = sorted(Path(args.patterns).glob("*.json"))
    if not paths:
        raise SystemExit(f"{args.patterns}: no templates")
    fig, axes = plt.subplots(len(paths), 4, figsize=(14, 2.2 * len(paths)), dpi=70)
    for row, path in zip(axes, paths):
        spec = read_spec(path)
        draw(row[0], spec, f"{path.stem} (template, {spec.area:.2f} m^2)")
        for k in range(3):
            v = spec.varied(k)
            draw(row[k + 1], v, f"seed {k} ({v.area:.2f} m^2)")
    fig.tight_layout()
    save_figure(fig, args.out)


if __name__ == "__main__":
    main()
