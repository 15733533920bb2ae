"""Makes docs/corrupt_normals.png: ground-truth normal maps of factory samples beside what
``corrupt_normals`` makes of them at strengths 0.5, 1 and 2.

    python docs/corrupt_normals.py DATASET_DIR [SAMPLE_ID ...]
"""

import sys
from pathlib import Path

import cv2
import numpy as np

from warpgarment.render import contact_sheet, encode_normals, save_png
from warpgarment.synth import corrupt_normals, read_sample


def normal_sheet(folder, ids, columns, out) -> None:
    """A PNG at ``out``: a row per sample of ``folder`` (``ids``, default its first three), a
    column per ``(label, make)`` of ``columns``, ``make(normals, mask) -> (normals, mask)``,
    each cropped to the garment and enlarged three times."""
    folder = Path(folder)
    if not ids:
        ids = sorted(p.name for p in folder.iterdir() if (p / "sample.npz").is_file())[:3]
    tiles = []
    for sid in ids:
        s = read_sample(folder / sid)
        rows, cols = np.nonzero(s["mask"])
        pad = 6
        box = (slice(max(rows.min() - pad, 0), rows.max() + pad),
               slice(max(cols.min() - pad, 0), cols.max() + pad))
        row = []
        for label, make in columns:
            n, m = make(s["normals"], s["mask"])
            img = np.ascontiguousarray(encode_normals(n, m)[box])
            img = cv2.resize(img, (img.shape[1] * 3, img.shape[0] * 3),
                             interpolation=cv2.INTER_NEAREST)
            cv2.putText(img, label, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1,
                        cv2.LINE_AA)
            row.append(img)
        tiles.append(np.concatenate(row, axis=1))
    width = max(t.shape[1] for t in tiles)
    tiles = [np.pad(t, ((0, 0), (0, width - t.shape[1]), (0, 0))) for t in tiles]
    height = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, height - t.shape[0]), (0, 0), (0, 0))) for t in tiles]
    save_png(out, contact_sheet(tiles, columns=1))


def main(folder, ids):
    def strength(k):
        return lambda n, m: corrupt_normals(n, m, np.random.default_rng(0), strength=k)

    columns = [("ground truth", lambda n, m: (n, m))]
    columns += [(f"strength {k:g}", strength(k)) for k in (0.5, 1.0, 2.0)]
    normal_sheet(folder, ids, columns, Path(__file__).with_name("corrupt_normals.png"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
