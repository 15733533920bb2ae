"""Benchmark: is a draped garment at rest? For every category, drape it and run the simulator it
is animated with (30 fps, its defaults) for 10 frames on the still body.

    python bench/rest.py [--spacing 0.04] [--seed 4]

Goal (issue 5): over those 10 frames no vertex moves 2 mm. Torch and Warp use one thread each.
"""

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))


def main(*, spacing: float = 0.04, seed: int = 4) -> dict:
    import numpy as np
    import torch

    import sim
    from warpgarment.body import body_model
    from warpgarment.garment import make_garment
    from warpgarment.pattern import CATEGORIES

    torch.set_num_threads(1)
    body = body_model("anny").body()
    collider = body.collider(query_radius=0.05)
    make_garment("skirt", body, seed=0, spacing=0.05)  # warm-up: kernel compilation
    results = {}
    for category in CATEGORIES:
        t0 = time.perf_counter()
        design = {"length": 0.5} if category == "skirt" else {}
        g = make_garment(category, body, seed=seed, spacing=spacing, **design)
        seconds = time.perf_counter() - t0
        s = sim.Simulator(g.cloth(), g.rest_positions, collider, dt=1 / 30)
        for _ in range(10):
            s.step()
        motion = np.linalg.norm(s.x.numpy() - g.rest_positions, axis=1)
        results[category] = {"vertices": g.vertex_count, "seconds": seconds,
                             "settle_frames": g.report["settle_frames"],
                             "max_motion_m": float(motion.max()),
                             "median_motion_m": float(np.median(motion))}
        print(f"{category}: {g.vertex_count} vertices draped in {seconds:.1f} s "
              f"(settling frames {g.report['settle_frames']}); over 10 frames at rest the largest "
              f"motion is {motion.max() * 1e3:.2f} mm (goal < 2 mm), the median "
              f"{np.median(motion) * 1e3:.2f} mm", flush=True)
    return results


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacing", type=float, default=0.04)
    p.add_argument("--seed", type=int, default=4)
    a = p.parse_args()
    main(spacing=a.spacing, seed=a.seed)
