"""The ``warpgarment`` command line. Errors in the input end in one line and exit status 2."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def _demo(args) -> int:
    from .demo import run_demo

    report = run_demo(Path(args.out), frames=args.frames, resolution=args.resolution,
                      material=args.material, quiet=args.quiet)
    print(f"simulated {report['frames']} frames of a {report['vertices']}-vertex cloth in "
          f"{report['seconds']:.1f} s ({report['ms_per_frame']:.0f} ms/frame)")
    print("energy terms [J]: " + ", ".join(f"{k} {v:.4g}" for k, v in report["energies"].items()))
    print(f"largest penetration {report['max_penetration'] * 1e3:.2f} mm, "
          f"largest speed {report['max_speed']:.3f} m/s")
    print(f"wrote {args.out}/drape.ply, drape.usda, drape.png, drape.json")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="warpgarment", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="drop a cloth onto a sphere, simulate, export PLY/USD/PNG")
    d.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    d.add_argument("--frames", type=int, default=90)
    d.add_argument("--resolution", type=int, default=31, help="cloth vertices per side")
    d.add_argument("--material", default="snug", choices=["snug", "cotton", "denim", "silk"])
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.set_defaults(run=_demo)
    return p


def main(argv=None) -> int:
    os.environ.setdefault("WARPGARMENT_KERNEL_CACHE",
                          str(Path.home() / ".cache" / "warpgarment" / "warp"))
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"warpgarment: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
