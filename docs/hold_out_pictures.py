"""Makes docs/hold_out.png: factory skirts at the last sample of the ``hold_out`` motion (the
hands take the skirt beside the thighs and hold it out), front and side, and prints how far each
hand is from the cloth.

    warpgarment synth --category skirt --count 4 --seed 3 --samples-per-garment 4 \\
        --motions hold_out --out DIR
    python docs/hold_out_pictures.py DIR
"""

import sys
from pathlib import Path

import numpy as np

from warpgarment.body import PART_NAMES, body_model
from warpgarment.render import PreviewMesh, contact_sheet, preview, save_png
from warpgarment.synth import read_sample

BODY, CLOTH = (0.85, 0.7, 0.6), (0.2, 0.4, 0.8)


def main(folder):
    folder = Path(folder)
    rest = body_model("anny").body()
    last = sorted({p.name.rsplit("_", 1)[0] for p in folder.iterdir() if p.is_dir()})
    tiles = []
    for garment in last:
        sid = max(p.name for p in folder.glob(f"{garment}_*") if p.is_dir())
        s = read_sample(folder / sid)
        body = s["body_vertices"].astype(np.float64)
        x = s["positions"].astype(np.float64)
        meshes = [PreviewMesh(body, rest.faces, BODY), PreviewMesh(x, s["faces"], CLOTH)]
        tiles += [preview(meshes, size=320, yaw=yaw, pitch=0.1, title=sid if yaw == 0 else "")
                  for yaw in (0.0, 1.2)]
        gaps = [float(np.linalg.norm(x - body[rest.parts == PART_NAMES.index(h)].mean(0),
                                     axis=1).min()) for h in ("hand_l", "hand_r")]
        print(sid, "hands to the cloth [cm]:", " ".join(f"{g * 100:.1f}" for g in gaps))
    save_png(Path(__file__).with_name("hold_out.png"), contact_sheet(tiles, columns=4))


if __name__ == "__main__":
    main(sys.argv[1])
