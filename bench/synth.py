"""Benchmark: the data factory's throughput on this machine.

    python bench/synth.py [--category shirt] [--garments 4] [--samples-per-garment 8] [--workers 2]
        [--spacing 0.035]

Goal (issue 9): at least 1,500 samples per hour on the 2 cores at 256 x 256 with garments of about
1,000 vertices, drape included. Runs ``warpgarment synth`` on a fresh folder (the first garment of
each worker includes loading Anny and Warp's compiled kernels) and, in the same run, one worker,
to give the speed-up of the workers.
"""

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))


def main(*, category: str = "shirt", garments: int = 4, samples_per_garment: int = 8,
         workers: int = 2, spacing: float = 0.035) -> dict:
    from warpgarment.synth import SynthConfig, read_manifest, synthesize

    config = SynthConfig(category=category, count=garments, seed=101,
                         samples_per_garment=samples_per_garment, spacing=spacing)
    results = {}
    for w in sorted({1, workers}, reverse=True):
        with tempfile.TemporaryDirectory() as tmp:
            report = synthesize(config, Path(tmp), workers=w, quiet=True)
            rows = [r for r in read_manifest(Path(tmp)).values() if "rejected" not in r]
            results[w] = {"samples": report["samples_made"], "seconds": report["seconds"],
                          "samples_per_hour": report["samples_per_hour"],
                          "mean_vertices": sum(r["vertices"] for r in rows) / max(len(rows), 1)}
    out = {"category": category, "spacing": spacing, "garments": garments, "samples_per_garment":
           samples_per_garment, "by_workers": results,
           "worker_speedup": results[workers]["samples_per_hour"] /
           results[1]["samples_per_hour"] if workers != 1 else 1.0}
    print(json.dumps(out, indent=2))
    print(f"{results[workers]['samples_per_hour']:.0f} samples/hour with {workers} workers "
          f"(x{out['worker_speedup']:.2f} of one worker), garments of "
          f"{results[workers]['mean_vertices']:.0f} vertices (goal >= 1,500)")
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="shirt")
    ap.add_argument("--garments", type=int, default=4)
    ap.add_argument("--samples-per-garment", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--spacing", type=float, default=0.035, help="mesh spacing [m]")
    main(**vars(ap.parse_args()))
