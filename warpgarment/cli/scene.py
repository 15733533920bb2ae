"""The commands that make and move garments: ``demo``, ``drape-demo``, ``garment``,
``simulate``."""

from __future__ import annotations

from pathlib import Path

from .common import key_values


def add_demo(sub, shared) -> None:
    from ..demo import DEMO_CATEGORY, DEMO_SEEDS

    d = sub.add_parser("demo", parents=[shared["quiet"]],
                       help="the whole method on a scene made here: synthesise a dressed body, "
                            "recover its garment from the image, simulate a walk")
    d.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    d.add_argument("--category", default=DEMO_CATEGORY,
                   help=f"garment category (one with a shipped D; default {DEMO_CATEGORY})")
    d.add_argument("--seed", type=int, default=None,
                   help=f"the scene's factory seed (default {DEMO_SEEDS})")
    d.add_argument("--frames", type=int, default=45, help="frames of the walk (30 per second)")
    d.set_defaults(run=demo)


def demo(args) -> int:
    import json

    from ..demo import run_demo

    report = run_demo(Path(args.out), category=args.category, seed=args.seed, frames=args.frames,
                      quiet=args.quiet)
    last = report["stages"]["settle" if "settle" in report["stages"] else "vertex"]
    print(json.dumps({"out": str(args.out), "scene": report["scene"], "iou": last["iou"],
                      "cd_x1e3": last["cd_x1e3"], "seconds": report["seconds"]["total"]}))
    return 0


def add_drape_demo(sub, shared) -> None:
    from sim.material import PRESETS

    d = sub.add_parser("drape-demo", parents=[shared["quiet"]],
                       help="drop a cloth onto a sphere, simulate, export PLY/USD/PNG")
    d.add_argument("--out", default="out/drape-demo",
                   help="output folder (default out/drape-demo)")
    d.add_argument("--frames", type=int, default=90)
    d.add_argument("--resolution", type=int, default=31, help="cloth vertices per side")
    d.add_argument("--material", default="snug", choices=PRESETS)
    d.set_defaults(run=drape_demo)


def drape_demo(args) -> int:
    from ..demo import run_drape_demo

    report = run_drape_demo(Path(args.out), frames=args.frames, resolution=args.resolution,
                            material=args.material, quiet=args.quiet)
    print(f"simulated {report['frames']} frames of a {report['vertices']}-vertex cloth in "
          f"{report['seconds']:.1f} s ({report['ms_per_frame']:.0f} ms/frame)")
    print("energy terms [J]: " + ", ".join(f"{k} {v:.4g}" for k, v in report["energies"].items()))
    print(f"largest penetration {report['max_penetration'] * 1e3:.2f} mm, "
          f"largest speed {report['max_speed']:.3f} m/s")
    print(f"wrote {args.out}/drape.ply, drape.usda, drape.png, drape.json")
    return 0


def add_garment(sub, shared) -> None:
    from ..pattern import CATEGORIES

    g = sub.add_parser("garment", parents=[shared["quiet"]],
                       help="design, sew and drape a garment on the Anny body")
    g.add_argument("--category", choices=CATEGORIES, help="one of the project's own patterns")
    g.add_argument("--pattern-spec", default=None, metavar="FILE.json",
                   help="a sewing pattern in the JSON specification of the public datasets "
                        "(instead of --category)")
    g.add_argument("--seed", type=int, default=None,
                   help="draws the design parameters (a specification: its parameters within "
                        "their ranges; none: its own values)")
    grading = g.add_mutually_exclusive_group()
    grading.add_argument("--grade-waist", dest="grade_waist", action="store_const", const=True,
                         default=None,
                         help="grade a specification's skirt or trousers to the body's waist, "
                              "hips, rise and calf (scaled across so its waist edge is 3 cm "
                              "under the body's waist girth, its hips at least the body's hip "
                              "girth plus ease, no leg narrower than the calf, a short rise "
                              "lengthened to the body's, placed at the waist). The default for "
                              "one drafted elsewhere; one this project wrote is drafted for "
                              "the body already")
    grading.add_argument("--as-drafted", dest="grade_waist", action="store_const", const=False,
                         help="keep a specification's skirt or trousers as drafted (for its "
                              "generator's body): it may sit low or be stretched on Anny")
    g.add_argument("--panels", type=int, default=2,
                   help="a skirt's panel count: 2 (front and back) or 4, 6, 8 gores")
    g.add_argument("--write-spec", default=None, metavar="FILE.json",
                   help="also write the pattern in the JSON specification")
    g.add_argument("--design", nargs="*", metavar="NAME=VALUE", help="design parameters")
    g.add_argument("--shape", nargs="*", metavar="NAME=VALUE", help="Anny phenotypes in [0, 1]")
    g.add_argument("--spacing", type=float, default=0.02, help="mesh edge length [m]")
    g.add_argument("--out", required=True, help="output folder")
    g.add_argument("--usd", default=None, help="also write the garment and body as this stage")
    g.set_defaults(run=garment)


def garment(args) -> int:
    from ..commands import garment_command

    if (args.category is None) == (args.pattern_spec is None):
        raise ValueError("garment: give --category or --pattern-spec (one of them)")
    if args.pattern_spec is not None and args.design:
        raise ValueError("--design: a specification is varied by --seed within its own ranges")
    report = garment_command(args.category, Path(args.out), seed=args.seed, spacing=args.spacing,
                             shape=key_values(args.shape, "--shape"),
                             design=key_values(args.design, "--design"),
                             usd=Path(args.usd) if args.usd else None, quiet=args.quiet,
                             pattern_spec=args.pattern_spec, panels=args.panels,
                             grade_waist=args.grade_waist,
                             write_spec=Path(args.write_spec) if args.write_spec else None)
    print(f"{report['category']}: {report['vertices']} vertices, {report['faces']} faces in "
          f"{report['seconds']:.1f} s; largest seam gap {report['largest_seam_gap'] * 1e3:.2f} mm, "
          f"largest penetration {report['largest_penetration'] * 1e3:.2f} mm, rest-area ratio "
          f"{report['rest_area_ratio']:.3f}")
    if report.get("waist_drop_m") is not None:
        print(f"waist edge {report['waist_drop_m'] * 100:.1f} cm below its designed height")
    if report["drape_check"] != "ok":  # what the data factory would redraw
        print(f"warning: the drape fails the factory's check: {report['drape_check']}")
    print(f"wrote {args.out}/garment.ply, body.ply, pattern.png, drape.png, garment.json"
          + (f", {args.usd}" if args.usd else "")
          + (f", {args.write_spec}" if args.write_spec else ""))
    return 0


def add_simulate(sub, shared) -> None:
    from ..body.motion import MOTIONS
    from ..io import GARMENT_STATES

    m = sub.add_parser("simulate", parents=[shared["quiet"]],
                       help="animate a garment stage's body and simulate the garment")
    m.add_argument("--stage", required=True,
                   help="a stage written by 'garment --usd' or 'fit' (garment.usdc)")
    m.add_argument("--start", default="settled", choices=GARMENT_STATES,
                   help="a fitted stage's state to start from: settled (at rest, the default) "
                        "or fitted (as the image shows it)")
    m.add_argument("--motion", default="walk", choices=MOTIONS)
    m.add_argument("--frames", type=int, default=120)
    m.add_argument("--fps", type=float, default=30.0)
    m.add_argument("--out", required=True,
                   help="animated stage to write: .usdc (binary, recommended: about a third of "
                        "the size of the same stage as .usda text), .usd or .usda")
    m.set_defaults(run=simulate)


def simulate(args) -> int:
    from ..commands import simulate_command

    if not Path(args.stage).is_file():
        raise FileNotFoundError(f"{args.stage}: no such stage")
    report = simulate_command(Path(args.stage), Path(args.out), motion=args.motion,
                              frames=args.frames, fps=args.fps, start=args.start,
                              quiet=args.quiet)
    print(f"{report['frames']} frames of {report['motion']} in {report['seconds']:.1f} s; "
          f"largest penetration {report['max_penetration_m'] * 1e3:.2f} mm, at least "
          f"{report['min_fraction_outside'] * 100:.2f}% of vertices outside the body every frame")
    out = Path(args.out)
    print(f"wrote {out}, {out.with_suffix('.png')}, {out.with_suffix('.csv')}, "
          f"{out.with_suffix('.json')}")
    return 0


COMMANDS = (add_demo, add_drape_demo, add_garment, add_simulate)
