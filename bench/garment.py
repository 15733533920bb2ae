"""Benchmark: design, mesh, sew and drape one garment of about 4,000 vertices on the Anny body,
and simulate 120 frames of a walk for a skirt of about 4,000 vertices.

    python bench/garment.py [--category skirt] [--skip-walk]

Goals (issues 4 and 5): at most 20 s for the garment, at most 60 s for the walk, no NaN and at
least 99.5% of vertices outside the body every frame. Torch and Warp use one thread each.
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
    import torch

    from warpgarment.body import body_model
    from warpgarment.commands import simulate_command
    from warpgarment.export import write_garment_stage
    from warpgarment.garment import make_garment

    torch.set_num_threads(1)
    model = body_model("anny")
    body = model.body()
    make_garment(category, body, seed=0, spacing=0.05)  # warm-up: kernel compilation
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import make_pattern

    design = {"length": 0.5} if category == "skirt" else {}
    t0 = time.perf_counter()
    garment = make_garment(category, body, seed=0, spacing=SPACING, **design)
    seconds = time.perf_counter() - t0
    r = garment.report
    print(f"{category}: {garment.vertex_count} vertices designed, meshed, sewn and draped in "
          f"{seconds:.1f} s (goal 20 s); seam gap {r['largest_seam_gap_before_welding']*1e3:.2f} mm, "
          f"penetration {r['largest_penetration']*1e3:.2f} mm, area ratio {r['area_ratio']:.3f}, "
          f"settle frames {r['settle_frames']}")
    # the same drape with the damped settling at the animation's 30 fps (the earlier default)
    t0 = time.perf_counter()
    before = drape(make_pattern(category, measure(body), seed=0, **design), body,
                   spacing=SPACING, settle_dt=1.0 / 30.0)
    before_seconds = time.perf_counter() - t0
    print(f"  with damped settling at 30 fps: {before_seconds:.1f} s, settle frames "
          f"{before.report['settle_frames']}; x{before_seconds / seconds:.2f} the time of the "
          "default")
    result = {"garment_seconds": seconds, "vertices": garment.vertex_count,
              "garment_seconds_settle_30fps": before_seconds}
    if walk:
        with tempfile.TemporaryDirectory() as tmp:
            stage = Path(tmp) / "garment.usda"
            write_garment_stage(stage, garment, body)
            t0 = time.perf_counter()
            report = simulate_command(stage, Path(tmp) / "walk.usdc", motion="walk", frames=120,
                                      fps=30, quiet=True)
            walk_seconds = time.perf_counter() - t0
        print(f"walk: 120 frames at 30 fps in {walk_seconds:.1f} s (goal 60 s, including the body "
              f"posing and the file writing); largest penetration "
              f"{report['max_penetration_m']*1e3:.2f} mm; at least "
              f"{report['min_fraction_outside']*100:.2f}% of vertices outside every frame")
        result.update(walk_seconds=walk_seconds, **report)
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--category", default="skirt")
    p.add_argument("--skip-walk", action="store_true")
    a = p.parse_args()
    main(category=a.category, walk=not a.skip_walk)
