"""Benchmark: how the canonical cut triangulates the pieces of a split triangle. A triangle the
cut surface crosses leaves a triangle and a quad (and its neighbours across a split edge a
corner on a straight edge); the quad is split along one of its diagonals. Two rules:

- ``shorter``: the shorter diagonal; a longer polygon fanned from its first corner.
- ``angle`` (the library's, :func:`warpgarment.isp.canonical._fan`): the fan whose largest
  angle is smallest.

For each garment (widened designs of gored skirts and dresses, gathered dresses), drape it on the
canonical Anny body, cut it with each rule, count the flat triangles (the simulator refuses
them), and settle the cut mesh again as the factory does, with the factory's drape check
(largest triangle angle 150 degrees):

    python bench/canonical_split.py [--out canonical_split.json]
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))

CASES = [  # (category, seed, panels, design values)
    ("skirt", 0, 4, {}), ("skirt", 1, 6, {}), ("skirt", 2, 8, {}),
    ("dress", 0, 4, {}), ("dress", 1, 6, {}),
    ("dress", 0, 2, {"gather": 0.3}), ("dress", 0, 2, {"gather": 0.8}),
    ("dress", 2, 2, {"gather": 0.5}), ("dress", 3, 2, {"gather": 1.0}),
    ("dress", 1, 6, {"gather": 1.0}), ("dress", 2, 4, {"gather": 0.5}),
]


def shorter(chain, poly_uv):
    """The rule compared against: a quad split along its shorter diagonal, a longer polygon
    fanned from its first corner."""
    import numpy as np

    if len(chain) == 3:
        return [tuple(chain)]
    if len(chain) == 4:
        a, b, c, d = chain
        if np.linalg.norm(poly_uv[a] - poly_uv[c]) <= np.linalg.norm(poly_uv[b] - poly_uv[d]):
            return [(a, b, c), (a, c, d)]
        return [(b, c, d), (b, d, a)]
    return [(chain[0], chain[i], chain[i + 1]) for i in range(1, len(chain) - 1)]


def flat_count(face_uv) -> int:
    """Triangles whose sewing coordinates (F, 3, 2) have (almost) no area: the simulator's
    sliver test (twice the area below 1e-10 of the longest edge squared)."""
    import numpy as np

    a, b, c = face_uv[:, 0], face_uv[:, 1], face_uv[:, 2]
    e1, e2 = b - a, c - a
    area2 = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    longest = np.max(np.stack([((b - a) ** 2).sum(1), ((c - b) ** 2).sum(1),
                               ((a - c) ** 2).sum(1)]), 0)
    return int((area2 <= 1e-10 * longest).sum())


def main(out: str | None = None) -> list:
    import torch

    from warpgarment.body import body_model
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape, settle_again
    from warpgarment.isp import canonical
    from warpgarment.pattern import make_pattern, triangle_angles
    from warpgarment.synth.factory import check_drape

    torch.set_num_threads(1)
    body = body_model("anny").body()
    m = measure(body)
    rules = {"shorter": shorter, "angle": canonical._fan}
    rows = []
    for category, seed, panels, design in CASES:
        t0 = time.perf_counter()
        pattern = make_pattern(category, m, seed=seed, wide=True, panels=panels, **design)
        garment = drape(pattern, body, spacing=0.035)
        row = {"category": category, "seed": seed, "panels": panels, **design,
               "drape": check_drape(garment, body) or "ok",
               "drape_largest_deg": round(float(
                   triangle_angles(garment.rest_positions, garment.faces).max()), 1)}
        for name, rule in rules.items():
            canonical._fan = rule
            try:
                c = canonical.cut(garment, body)
            finally:
                canonical._fan = rules["angle"]
            g = c.garment
            row[f"{name}_flat"] = flat_count(g.face_uv)
            row[f"{name}_cut_largest_deg"] = round(float(
                triangle_angles(g.rest_positions, g.faces).max()), 1)
            try:
                row[f"{name}_resettled"] = check_drape(settle_again(g, body), body) or "ok"
            except ValueError as exc:
                row[f"{name}_resettled"] = str(exc).split(";")[0]
        row["seconds"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        print(json.dumps(row), flush=True)
    for name in rules:
        passed = sum(r[f"{name}_resettled"] == "ok" for r in rows if r["drape"] == "ok")
        print(f"{name}: {passed} of {sum(r['drape'] == 'ok' for r in rows)} cuts pass the "
              f"factory's check after settling again; flat triangles "
              f"{sum(r[f'{name}_flat'] for r in rows)}; largest angle after the cut "
              f"{max(r[f'{name}_cut_largest_deg'] for r in rows):.1f} degrees")
    if out:
        tmp = Path(out).with_suffix(".tmp")
        tmp.write_text(json.dumps(rows, indent=1))
        tmp.replace(out)
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="write the rows as JSON here")
    main(parser.parse_args().out)
