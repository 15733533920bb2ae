"""Benchmark: design, mesh, sew and drape one garment of about 4,000 vertices on the Anny body,
and simulate 120 frames of a walk for a skirt of about 4,000 vertices.

    python bench/garment.py [--category skirt] [--skip-walk]

Goals (issues 4 and 5): at most 20 s for the garment, at most 60 s for the walk, no NaN and at
least 99.5% of vertices outside the body every frame. Each is timed with torch on the machine's
two threads (the simulator sweeps a mesh of this size on both, ``sim.solver``), then again on one
thread, in the same run: the ratio is the two threads' speed-up (the results are identical).
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))

SPACING = 0.0125  # about 4,000 vertices for a knee-length skirt


def main(*, category: str = "skirt", walk: bool = True) -> dict:
    import numpy as np
    import torch

    from warpgarment.body import body_model
    from warpgarment.commands import simulate_command
    from warpgarment.export import write_garment_stage
    from warpgarment.garment import make_garment

    model = body_model("anny")
    body = model.body()
    make_garment(category, body, seed=0, spacing=0.05)  # warm-up: kernel compilation
    design = {"length": 0.5} if category == "skirt" else {}
    result, garments = {}, {}
    for threads in (2, 1):
        torch.set_num_threads(threads)
        t0 = time.perf_counter()
        garment = garments[threads] = make_garment(category, body, seed=0, spacing=SPACING,
                                                   **design)
        seconds = result[f"garment_seconds_{threads}_threads"] = time.perf_counter() - t0
        r = garment.report
        print(f"{category}, {threads} thread(s): {garment.vertex_count} vertices designed, "
              f"meshed, sewn and draped in {seconds:.1f} s (goal 20 s); seam gap "
              f"{r['largest_seam_gap_before_welding']*1e3:.2f} mm, penetration "
              f"{r['largest_penetration']*1e3:.2f} mm, area ratio {r['area_ratio']:.3f}, settle "
              f"frames {r['settle_frames']}", flush=True)
    same = np.array_equal(garments[1].rest_positions, garments[2].rest_positions)
    ratio = result["garment_seconds_1_threads"] / result["garment_seconds_2_threads"]
    print(f"  two threads x{ratio:.2f} the speed of one; the same drape: {same}")
    result.update(vertices=garments[2].vertex_count, same_drape=same)
    if walk:
        for threads in (2, 1):
            torch.set_num_threads(threads)
            with tempfile.TemporaryDirectory() as tmp:
                stage = Path(tmp) / "garment.usda"
                write_garment_stage(stage, garments[2], body)
                t0 = time.perf_counter()
                report = simulate_command(stage, Path(tmp) / "walk.usdc", motion="walk",
                                          frames=120, fps=30, quiet=True)
                walk_seconds = time.perf_counter() - t0
            print(f"walk, {threads} thread(s): 120 frames at 30 fps in {walk_seconds:.1f} s (goal "
                  f"60 s, including the body posing and the file writing); largest penetration "
                  f"{report['max_penetration_m']*1e3:.2f} mm; at least "
                  f"{report['min_fraction_outside']*100:.2f}% of vertices outside every frame",
                  flush=True)
            result[f"walk_seconds_{threads}_threads"] = walk_seconds
            if threads == 2:
                result.update(**report)
        ratio = result["walk_seconds_1_threads"] / result["walk_seconds_2_threads"]
        print(f"  two threads x{ratio:.2f} the speed of one")
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--category", default="skirt")
    p.add_argument("--skip-walk", action="store_true")
    a = p.parse_args()
    main(category=a.category, walk=not a.skip_walk)
