"""The sewing of many patterns, to the bit: a check that a change to patterns, meshing, sewing,
placement or the specification writer leaves every garment the same.

The patterns: the project's own draws of every category (seeds 0-5) and its widened draws
(seeds 0-7, skirts and dresses in the factory's gore counts; 20 more jackets), closed jackets,
every shared template at its own values and at a seed, and three training codes of each shipped
ISP prior; each sewn at spacings 0.02, 0.035 and 0.04 m. For each: the Sewing's arrays (points,
faces, panel of each face and vertex, seam pairs, seam edges), the start positions around the
canonical body, the welded mesh, and the written specification (``to_spec``).

Run: ``python bench/sewing_fingerprint.py --out BEFORE.npz`` on the code before the change and
``--out AFTER.npz`` after it, then ``python bench/sewing_fingerprint.py --compare BEFORE.npz
AFTER.npz``: prints how many arrays differ (none, for a change that must not change a figure).
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def patterns(body):
    """(name, pattern) of every case."""
    from warpgarment.body.measure import measure
    from warpgarment.isp.prior import ShapePrior
    from warpgarment.pattern import CATEGORIES, make_pattern
    from warpgarment.pattern.grading import spec_pattern
    from warpgarment.pattern.spec import read_spec
    from warpgarment.synth.factory import garment_pattern, shared_templates

    m = measure(body)
    cases = []
    for c in CATEGORIES:
        cases += [(f"own_{c}_{seed}", make_pattern(c, m, seed=seed)) for seed in range(6)]
        cases += [(f"wide_{c}_{seed}", garment_pattern(c, "wide", body, seed))
                  for seed in range(8)]
    for closed in (1.0, 0.5, 0.3):
        cases.append((f"closed_{closed}", make_pattern("jacket", m, seed=3, wide=True,
                                                       closed=closed, length=0.3)))
    cases += [(f"widejacket_{seed}", garment_pattern("jacket", "wide", body, seed))
              for seed in range(20, 40)]
    for f in shared_templates():
        for seed in (None, 1):
            spec = read_spec(f)
            if seed is not None and spec.parameters:
                spec = spec.varied(seed)
            try:
                cases.append((f"template_{f.stem}_{seed}", spec_pattern(spec, body)[0]))
            except ValueError as exc:
                print(f"template {f.stem} seed {seed}: left out ({exc})")
    for c in CATEGORIES:
        prior = ShapePrior.load(c)
        cases += [(f"isp_{c}_{k}", prior.pattern(prior.latents[k])) for k in (0, 5, 17)]
    return cases


def fingerprint(out) -> None:
    import torch

    from warpgarment.body import body_model
    from warpgarment.body.measure import measure
    from warpgarment.pattern import to_spec
    from warpgarment.sewing import place, sew, weld

    torch.set_num_threads(1)
    body = body_model("anny").body()
    m = measure(body)
    arrays = {}
    cases = patterns(body)
    for name, pattern in cases:
        for spacing in (0.04, 0.02, 0.035):
            key = f"{name}@{spacing}"
            try:
                sewing = sew(pattern, spacing)
            except ValueError as exc:
                arrays[f"{key}.error"] = np.array(str(exc))
                continue
            x0 = place(sewing, pattern, body)
            pos, faces, _, _, edges = weld(sewing, x0)
            parts = dict(points=sewing.points, faces=sewing.faces, panel_ids=sewing.panel_ids,
                         vertex_panels=sewing.vertex_panels, seams=sewing.seams,
                         seam_edges=np.unique(np.sort(sewing.seam_edges, 1), axis=0),
                         start=x0, welded=pos, welded_faces=faces, welded_seam_edges=edges)
            arrays.update({f"{key}.{k}": np.asarray(v) for k, v in parts.items()})
        try:
            spec = to_spec(pattern, measurements=m.__dict__)
            arrays[f"{name}.spec"] = np.array(json.dumps(spec, sort_keys=True))
        except ValueError as exc:
            arrays[f"{name}.spec_error"] = np.array(str(exc))
    np.savez_compressed(out, **arrays)
    print(f"{len(cases)} patterns, {len(arrays)} arrays -> {out}")


def compare(before, after) -> int:
    a, b = np.load(before), np.load(after)
    only = sorted(set(a.files) ^ set(b.files))
    common = sorted(set(a.files) & set(b.files))
    differ = [k for k in common if a[k].shape != b[k].shape or a[k].dtype != b[k].dtype
              or not np.array_equal(a[k], b[k])]
    print(f"{len(common)} arrays compared: {len(differ)} differ, {len(only)} in one file only")
    for k in (differ + only)[:40]:
        print(f"  {k}")
    return 1 if differ or only else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the fingerprint of this checkout's code")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    args = ap.parse_args(argv)
    if bool(args.out) == bool(args.compare):
        ap.error("give --out FILE.npz or --compare BEFORE.npz AFTER.npz")
    if args.out:
        fingerprint(args.out)
        return 0
    return compare(*args.compare)


if __name__ == "__main__":
    raise SystemExit(main())
