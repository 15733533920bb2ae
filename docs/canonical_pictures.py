"""Pictures of garments cut into their category's canonical ISP panels
(:func:`warpgarment.isp.canonical.cut`): ``docs/canonical_cuts.png``, one row per garment: the
front and the back panel in the category's UV frame, the cloth shaded by the source panel it
came from and the outline coloured by its canonical label.

    python docs/canonical_pictures.py [--patterns ../shared/patterns] [--only NAME ...]

Garments: the project's own 4-, 6- and 8-gore skirts and the shared templates (Maria
Korosteleva's, MIT licence) graded and draped on the canonical body as ``garment --pattern-spec``
does."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from figures import save_figure  # noqa: E402

GARMENTS = (("own", "skirt", 4), ("own", "skirt", 6), ("own", "skirt", 8),
            ("spec", "skirt_8_panels", None), ("spec", "tee", None),
            ("spec", "pants_straight_sides", None), ("spec", "dress_sleeveless", None),
            ("spec", "jacket", None))


def garments(patterns: Path, only=None):
    import torch

    torch.set_num_threads(1)
    from warpgarment.body import body_model
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import make_pattern
    from warpgarment.pattern.grading import spec_pattern
    from warpgarment.pattern.spec import read_spec

    body = body_model("anny").body()
    m = measure(body)
    for kind, name, gores in GARMENTS:
        if only and name not in only:
            continue
        if kind == "own":
            pattern, title = make_pattern(name, m, seed=3, panels=gores), f"own {gores}-gore skirt"
        else:
            path = patterns / f"{name}.json"
            if not path.is_file():
                continue
            pattern, title = spec_pattern(read_spec(path), body)[0], name
        yield title, drape(pattern, body, spacing=0.035), body


def draw(axes, canon, title):
    labels = sorted({lab for p in canon.pattern.panels for lab in p.labels})
    colours = plt.get_cmap("tab20")
    shade = plt.get_cmap("Pastel1")
    g = canon.garment
    for ax, panel in zip(axes, canon.pattern.panels[-2:]):
        for cj, p in enumerate(canon.pattern.panels):
            if p.side != panel.side:
                continue
            sel = np.flatnonzero(canon.panel_ids == cj)
            for s in np.unique(g.panel_ids[sel]):
                tri = canon.face_uv[sel[g.panel_ids[sel] == s]]
                ax.add_collection(matplotlib.collections.PolyCollection(
                    tri, facecolor=shade(int(s) % 9), edgecolor="0.75", lw=0.2))
            loop = np.vstack([p.outline, p.outline[:1]])
            for k, lab in enumerate(p.labels):
                ax.plot(loop[k:k + 2, 0], loop[k:k + 2, 1], lw=2.2,
                        color=colours(labels.index(lab) % 20))
        ax.set_aspect("equal")
        ax.autoscale()
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{title}: {'front' if panel.side > 0 else 'back'}", fontsize=8)
    r = canon.report
    axes[0].text(0.02, 0.02, f"area {r['area_distortion']:.3f}, edge {r['edge_distortion']:.3f}",
                 transform=axes[0].transAxes, fontsize=7)
    handles = [plt.Line2D([], [], color=colours(i % 20), lw=2, label=lab)
               for i, lab in enumerate(labels)]
    axes[1].legend(handles=handles, fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))


def main(argv=None):
    from warpgarment.isp.canonical import cut

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--patterns", type=Path, default=Path(__file__).parents[2] / "shared"
                    / "patterns")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "canonical_cuts.png")
    ap.add_argument("--only", nargs="*", help="template names (or skirt) to draw")
    args = ap.parse_args(argv)
    rows = [(title, cut(garment, body))
            for title, garment, body in garments(args.patterns, args.only)]
    fig, axes = plt.subplots(len(rows), 2, figsize=(7, 3.0 * len(rows)), squeeze=False)
    for ax, (title, canon) in zip(axes, rows):
        draw(ax, canon, title)
        print(title, {k: v for k, v in canon.report.items() if k != "placement"})
    fig.tight_layout()
    save_figure(fig, args.out, dpi=110)


if __name__ == "__main__":
    main()
