"""Makes docs/gathered.png: widened skirts of one seed (55 cm long, no handkerchief hem) at three
gathers (0: the band is the skirt's top strip; 0.5 and 1: the top edge 1.5 and 2 times the
band's, gathered into a band panel), as two panels and as six gores, each draped on the
canonical body as the factory drapes it, from the front and from the side; prints each drape's
report.

    python docs/gathered_pictures.py [--seed 4]
"""

import argparse
from pathlib import Path

from warpgarment.body import body_model
from warpgarment.body.measure import measure
from warpgarment.garment import drape, waist_drop
from warpgarment.pattern import make_pattern
from warpgarment.render import PreviewMesh, contact_sheet, preview, save_png

BODY, CLOTH = (0.85, 0.7, 0.6), (0.2, 0.4, 0.8)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=4)
    args = ap.parse_args(argv)
    body = body_model("anny").body()
    m = measure(body)
    tiles = []
    for panels in (2, 6):
        for gather in (0.0, 0.5, 1.0):
            pattern = make_pattern("skirt", m, seed=args.seed, wide=True, panels=panels,
                                   gather=gather, hanky=0.0, length=0.55)
            g = drape(pattern, body)
            r = g.report
            print(f"panels {panels} gather {gather}: area ratio {r['area_ratio']:.3f}, largest "
                  f"penetration {r['largest_penetration'] * 1000:.1f} mm, waist drop "
                  f"{waist_drop(g, body) * 100:.1f} cm, {len(g.faces)} faces", flush=True)
            meshes = [PreviewMesh(body.vertices, body.faces, BODY),
                      PreviewMesh(g.rest_positions, g.faces, CLOTH)]
            tiles += [preview(meshes, size=300, yaw=yaw, pitch=0.1,
                              title=f"{panels} panels, gather {gather}" if yaw == 0 else "")
                      for yaw in (0.0, 1.4)]
    save_png(Path(__file__).with_name("gathered.png"), contact_sheet(tiles, columns=6))


if __name__ == "__main__":
    main()
