"""Should the prior's mesher keep each side's own line of a seam? ``isp.mesh.outlines`` replaces
a seam's front and back runs by their mean (and a corner found on both sides by its mean), so
that both sides have the same geometry; a garment cut from another pattern has its seams' two
lines apart (docs/ISP.md), and the mean moves cloth from one panel to the other. The variant
here keeps each side's own line and corners, resampled to the same number of points at the same
arc-length fractions and simplified at the points either side keeps, so that the sewing still
pairs the two sides segment by segment.

    python bench/seam_sides.py --category trousers --data DIR [--weights W] [--split all]
        [--limit N]

Prints ``eval-isp``'s JSON line for the library's mesher and for the variant, one after the
other on the same samples. Two torch threads.
"""

from __future__ import annotations

import argparse
import json

import common  # noqa: F401  (kernel cache)
import cv2
import numpy as np
import torch


def _kept(line: np.ndarray, tolerance: float) -> set[int]:
    """Indices of the points of ``line`` that Douglas-Peucker keeps (its ends included)."""
    scale = 1e4
    keep = cv2.approxPolyDP((line * scale).astype(np.float32)[:, None], tolerance * scale,
                            False)[:, 0]
    return {int(np.argmin(((line * scale - k) ** 2).sum(1))) for k in keep} | {0, len(line) - 1}


def own_side_outlines(contours, point_labels, labels, free_label, *, sides=None,
                      tolerance=0.0015, min_edge=0.0):
    """``isp.mesh.outlines`` with each side keeping its own seam lines and corners."""
    from warpgarment.isp.mesh import (_polyline, _resample, one_run_per_seam, runs, seam_pairs,
                                      simplify)
    from warpgarment.pattern.pattern import FREE

    sides = list(range(len(contours))) if sides is None else [int(s) for s in sides]
    seam_ids = {k for k, lab in enumerate(labels) if lab not in FREE}
    panel_runs = [one_run_per_seam(runs(lab), seam_ids) for lab in point_labels]
    names = [[labels[r[0]] for r in rs] for rs in panel_runs]
    seams, within, pairs = seam_pairs(names, sides)
    lines = [[_polyline(pts, a, b).copy() for _, a, b in rs]
             for pts, rs in zip(contours, panel_runs)]
    done = set()
    for _, (pf, kf), (pb, kb), way in pairs:
        f, b = lines[pf][kf], lines[pb][kb][::way]
        count = max(len(f), len(b), 2)
        f, b = _resample(f, count), _resample(b, count)
        idx = sorted(_kept(f, tolerance) | _kept(b, tolerance))
        keep = [idx[0]]
        for i in idx[1:-1]:   # min_edge on both sides, as simplify does on one
            if all(np.linalg.norm(x[i] - x[keep[-1]]) >= min_edge
                   and np.linalg.norm(x[i] - x[idx[-1]]) >= min_edge for x in (f, b)):
                keep.append(i)
        keep.append(idx[-1])
        lines[pf][kf], lines[pb][kb] = f[keep], b[keep][::way]
        done |= {(pf, kf), (pb, kb)}
    out = []
    for p, (panel_lines, nm) in enumerate(zip(lines, names)):
        pts, segs = [], []
        for k, (line, lab) in enumerate(zip(panel_lines, nm)):
            lab = lab if lab in FREE or lab in seams or lab in within else free_label
            poly = line if (p, k) in done else simplify(line, tolerance, min_edge)
            pts.append(poly[:-1])
            segs += [lab] * (len(poly) - 1)
        out.append((np.concatenate(pts), tuple(segs)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--weights", default=None)
    ap.add_argument("--split", default="all")
    ap.add_argument("--limit", type=int, default=None)
    args = ap.parse_args()
    torch.set_num_threads(2)

    from warpgarment.isp import mesh
    from warpgarment.isp.train import eval_isp

    library = mesh.outlines
    for name, fn in (("mean line", library), ("own lines", own_side_outlines)):
        mesh.outlines = fn
        try:
            row = eval_isp(args.category, args.data, weights=args.weights, split=args.split,
                           limit=args.limit, progress=False)
        finally:
            mesh.outlines = library
        print(json.dumps({"mesher": name, **row}), flush=True)


if __name__ == "__main__":
    main()
