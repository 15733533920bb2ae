"""The ``warpgarment`` command line. Errors in the input end in one line and exit status 2."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def _demo(args) -> int:
    import json

    from .demo import run_demo

    report = run_demo(Path(args.out), category=args.category, seed=args.seed, frames=args.frames,
                      quiet=args.quiet)
    last = report["stages"]["settle" if "settle" in report["stages"] else "vertex"]
    print(json.dumps({"out": str(args.out), "scene": report["scene"], "iou": last["iou"],
                      "cd_x1e3": last["cd_x1e3"], "seconds": report["seconds"]["total"]}))
    return 0


def _drape_demo(args) -> int:
    from .demo import run_drape_demo

    report = run_drape_demo(Path(args.out), frames=args.frames, resolution=args.resolution,
                            material=args.material, quiet=args.quiet)
    print(f"simulated {report['frames']} frames of a {report['vertices']}-vertex cloth in "
          f"{report['seconds']:.1f} s ({report['ms_per_frame']:.0f} ms/frame)")
    print("energy terms [J]: " + ", ".join(f"{k} {v:.4g}" for k, v in report["energies"].items()))
    print(f"largest penetration {report['max_penetration'] * 1e3:.2f} mm, "
          f"largest speed {report['max_speed']:.3f} m/s")
    print(f"wrote {args.out}/drape.ply, drape.usda, drape.png, drape.json")
    return 0


def _key_values(items, name) -> dict:
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{name}: expected NAME=VALUE, got {item!r}")
        try:
            out[key] = float(value)
        except ValueError:
            raise ValueError(f"{name}: {key} needs a number, got {value!r}") from None
    return out


def _garment(args) -> int:
    from .commands import garment_command

    if (args.category is None) == (args.pattern_spec is None):
        raise ValueError("garment: give --category or --pattern-spec (one of them)")
    if args.pattern_spec is not None and args.design:
        raise ValueError("--design: a specification is varied by --seed within its own ranges")
    report = garment_command(args.category, Path(args.out), seed=args.seed, spacing=args.spacing,
                             shape=_key_values(args.shape, "--shape"),
                             design=_key_values(args.design, "--design"),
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
    print(f"wrote {args.out}/garment.ply, body.ply, pattern.png, drape.png, garment.json"
          + (f", {args.usd}" if args.usd else "")
          + (f", {args.write_spec}" if args.write_spec else ""))
    return 0


def _simulate(args) -> int:
    from .commands import simulate_command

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


def _synth(args) -> int:
    from .synth import SynthConfig, synthesize

    from .pattern.spec import read_spec

    for t in args.template or ():  # read and checked before any work
        read_spec(t)
    config = SynthConfig(category=args.category, count=args.count, seed=args.seed,
                         samples_per_garment=args.samples_per_garment, size=args.size,
                         spacing=args.spacing,
                         shape=tuple(sorted(_key_values(args.shape, "--shape").items())),
                         designs=args.designs,
                         templates=tuple(str(t) for t in args.template or ()),
                         holdout=tuple(args.holdout or ()),
                         motions=tuple(args.motions or ()))
    report = synthesize(config, Path(args.out), workers=args.workers, executor=args.executor,
                        ray_address=args.ray_address, quiet=args.quiet)
    print(f"{report['category']}: {report['samples_made']} samples made from "
          f"{report['garments_run']} garments ({report['rejected']} rejected) in "
          f"{report['seconds']:.1f} s: {report['samples_per_hour']:.0f} samples/hour; "
          f"{report['samples_total']} samples of this run in {args.out}")
    return 0


def _train_isp(args) -> int:
    from .isp.model import ISPConfig
    from .isp.train import TrainSettings, train_isp

    data = Path(args.data)
    if not data.is_dir():
        raise ValueError(f"--data {data}: not a folder")
    settings = TrainSettings(epochs=args.epochs, seed=args.seed, threads=args.threads)
    card = train_isp(args.category, data, out=args.out, workdir=args.workdir, settings=settings,
                     config=ISPConfig(width=args.width), resume=args.resume,
                     progress=not args.quiet, command=_command_line(args))
    losses = card["final_losses"] or {}
    print(f"{args.category}: {card['train_garments']} garments, {card['epochs']} epochs in "
          f"{card['training_seconds_this_run']:.0f} s; signed distance L1 "
          f"{losses.get('sdf', float('nan')) * 1e3:.2f} mm, rest L1 "
          f"{losses.get('atlas', float('nan')) * 1e3:.2f} mm; wrote {card['weights']}")
    return 0


def _command_line(args) -> str:
    """The command that is running, as a user would type it."""
    import shlex

    return "warpgarment " + " ".join(shlex.quote(a) for a in args.argv)


def _eval_isp(args) -> int:
    import json

    from .isp.train import eval_isp

    data = Path(args.data)
    if not data.is_dir():
        raise ValueError(f"--data {data}: not a folder")
    result = eval_isp(args.category, data, weights=args.weights, limit=args.limit,
                      split=args.split, progress=not args.quiet)
    if args.card:
        from .isp.train import record_eval

        record_eval(args.category, args.weights, result, _command_line(args))
    print(json.dumps(result))
    return 0


def _train_deform(args) -> int:
    from .deform.model import DeformConfig
    from .deform.train import DeformSettings, train_deform

    data = Path(args.data)
    if not data.is_dir():
        raise ValueError(f"--data {data}: not a folder")
    if args.width is not None and not 8 <= args.width <= 1024:
        raise ValueError(f"--width {args.width!r}: expected 8 to 1024")
    if not args.lr > 0:
        raise ValueError(f"--lr {args.lr!r}: expected a positive learning rate")
    settings = DeformSettings(epochs=args.epochs, seed=args.seed, threads=args.threads,
                              batch=args.batch, limit=args.limit, lr=args.lr)
    config = DeformConfig(normal_encoder=args.encoder, body_encoder=args.body_encoder,
                          width=args.width)
    card = train_deform(args.category, data, out=args.out, workdir=args.workdir,
                        settings=settings, config=config, resume=args.resume,
                        progress=not args.quiet, command=_command_line(args),
                        prior=_prior(args.category, args.isp), init=args.init)
    print(f"{args.category}: {card['train_samples']} samples, best epoch {card['best_epoch']} "
          f"of {len(card['history'])}: validation position error "
          f"{card['best_val_error_mm']:.1f} mm; wrote {card['weights']}")
    return 0


def _prior(category: str, path):
    from .isp import ShapePrior

    return ShapePrior.load(category, path)


def _eval_deform(args) -> int:
    import json

    from .deform.predict import DeformationModel
    from .deform.train import eval_deform

    data = Path(args.data)
    if not data.is_dir():
        raise ValueError(f"--data {data}: not a folder")
    model = DeformationModel.load(args.category, args.weights,
                                  prior=_prior(args.category, args.isp))
    clearance = {} if args.clearance is None else {"clearance": args.clearance}
    result = eval_deform(args.category, data, split=args.split, limit=args.limit,
                         progress=not args.quiet, model=model, **clearance)
    if args.card:
        from .deform.train import record_eval

        record_eval(args.category, args.weights, result, _command_line(args))
    print(json.dumps(result))
    return 0


def _fit(args) -> int:
    import json

    from .fit.run import fit_batch, fit_command

    settle = {} if args.settle_frames is None else {"settle_frames": args.settle_frames}
    settle["rest"] = args.rest
    if args.batch is not None:
        given = [n for n in ("normal", "mask", "body", "truth", "photo")
                 if getattr(args, n) is not None]
        if given:
            raise ValueError(f"--batch: give the images in its folder, not --{given[0]}")
        summary = fit_batch(args.batch, args.category, args.out, weights=args.weights,
                            workers=args.workers, executor=args.executor,
                            ray_address=args.ray_address, quiet=args.quiet, **settle)
        print(json.dumps(summary))
        return 1 if summary["failed"] else 0
    sources = [f"--{n.replace('_', '-')}" for n in ("processed", "prepared", "body_mesh")
               if getattr(args, n) is not None]
    if len(sources) > 1:
        raise ValueError(f"{sources[0]} and {sources[1]}: give one source of the image")
    if args.camera is not None and args.body_mesh is None:
        raise ValueError("--camera: goes with --body-mesh (body.json holds its own camera)")
    if args.joints is not None and args.body_mesh is None:
        raise ValueError("--joints: goes with --body-mesh")
    if sources:
        import tempfile
        from pathlib import Path

        from .fit import prepared, processed

        held = ("normal", "mask", "body") if args.body_mesh is None else ("body",)
        given = [n for n in held if getattr(args, n) is not None]
        if given:
            raise ValueError(f"{sources[0]}: it gives the {'image' if len(held) > 1 else 'body'}"
                             f", not --{given[0]}")
        if args.image is not None and args.body_mesh is not None:
            raise ValueError("--name: goes with --prepared or --processed")
        if args.photo is not None and args.body_mesh is None:
            raise ValueError(f"--photo: {sources[0]}'s folder holds its photo, in its own "
                             "frame (the layout's name for it)")
        with tempfile.TemporaryDirectory(prefix="warpgarment-inputs-") as tmp:
            inputs = Path(tmp) / "inputs"
            progress = not args.quiet
            if args.processed is not None:
                key = "processed"
                info = processed.convert_processed(args.processed, args.category,
                                                   args.smpl_model, inputs, name=args.image,
                                                   progress=progress)
            elif args.prepared is not None:
                key = "prepared"
                info = prepared.convert_prepared(args.prepared, args.category, inputs,
                                                 name=args.image, progress=progress)
            else:
                key = "body_mesh"
                missing = [n for n in ("normal", "mask", "camera") if getattr(args, n) is None]
                if missing:
                    raise ValueError(f"--body-mesh: needs --{missing[0]}")
                info = prepared.convert_body_mesh(args.normal, args.mask, args.body_mesh,
                                                  args.camera, inputs, joints=args.joints,
                                                  photo=args.photo, progress=progress)
            photo = inputs / "photo.png" if (inputs / "photo.png").is_file() else None
            report = fit_command(inputs / "normal.png", inputs / "mask.png",
                                 inputs / "body.json", args.category, args.out,
                                 truth=args.truth, weights=args.weights, quiet=args.quiet,
                                 inputs=inputs, extra={key: info}, photo=photo, **settle)
    else:
        missing = [n for n in ("normal", "mask", "body") if getattr(args, n) is None]
        if missing:
            raise ValueError(f"fit: --{missing[0]} is required (or --batch DIR, --prepared "
                             "DIR, --processed DIR, or --body-mesh with --camera)")
        report = fit_command(args.normal, args.mask, args.body, args.category, args.out,
                             truth=args.truth, weights=args.weights, quiet=args.quiet,
                             photo=args.photo, **settle)
    line = {"out": str(args.out)}
    for state, prefix in (("fitted", ""), ("settled", "settled_")):
        got = report["states"].get(state, {})
        line.update({prefix + k: got[k] for k in ("iou", "cd_x1e3") if k in got})
    print(json.dumps({**line, "seconds": report["seconds"]["total"]}))
    return 0


def _eval(args) -> int:
    import json

    from .fit.evaluate import eval_fit, parse_weights

    result = eval_fit(args.category, args.count, args.seed, args.out, normals=args.normals,
                      mask=args.mask, weights=args.weights,
                      stage_a_iterations=args.stage_a_iterations,
                      stage_b_iterations=args.stage_b_iterations, size=args.size,
                      workers=args.workers, executor=args.executor, ray_address=args.ray_address,
                      visibility=args.visibility, stage_a_lr=args.stage_a_lr,
                      stage_b_lr=args.stage_b_lr, stage_b_start=args.stage_b_start,
                      stage_b_weights=parse_weights(args.stage_b_weight),
                      settle_frames=args.settle_frames, progress=not args.quiet,
                      **({} if args.clearance is None else {"clearance": args.clearance}))
    print(json.dumps(result))
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors in one line (exit status 2), like the commands' own."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="warpgarment", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    from .demo import DEMO_CATEGORY, DEMO_SEEDS

    d = sub.add_parser("demo", help="the whole method on a scene made here: synthesise a dressed "
                                    "body, recover its garment from the image, simulate a walk")
    d.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    d.add_argument("--category", default=DEMO_CATEGORY,
                   help=f"garment category (one with a shipped D; default {DEMO_CATEGORY})")
    d.add_argument("--seed", type=int, default=None,
                   help=f"the scene's factory seed (default {DEMO_SEEDS})")
    d.add_argument("--frames", type=int, default=45, help="frames of the walk (30 per second)")
    d.add_argument("--quiet", action="store_true", help="no progress bars")
    d.set_defaults(run=_demo)

    d = sub.add_parser("drape-demo", help="drop a cloth onto a sphere, simulate, export "
                                          "PLY/USD/PNG")
    d.add_argument("--out", default="out/drape-demo", help="output folder (default "
                                                          "out/drape-demo)")
    d.add_argument("--frames", type=int, default=90)
    d.add_argument("--resolution", type=int, default=31, help="cloth vertices per side")
    d.add_argument("--material", default="snug", choices=["snug", "cotton", "denim", "silk"])
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.set_defaults(run=_drape_demo)

    from .body.motion import MOTIONS
    from .io import GARMENT_STATES
    from .pattern import CATEGORIES
    from .synth.factory import DESIGNS
    from .synth.ranges import MOTION_CHOICES, WIDE_MOTIONS

    g = sub.add_parser("garment", help="design, sew and drape a garment on the Anny body")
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
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(run=_garment)

    m = sub.add_parser("simulate", help="animate a garment stage's body and simulate the garment")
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
    m.add_argument("--quiet", action="store_true")
    m.set_defaults(run=_simulate)

    y = sub.add_parser("synth", help="make training data: simulated, rendered garments")
    y.add_argument("--category", required=True, help=f"one of {', '.join(CATEGORIES)}")
    y.add_argument("--count", type=int, required=True, help="garments to make")
    y.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    y.add_argument("--samples-per-garment", type=int, default=6,
                   help="deformed states rendered per garment (default 6)")
    y.add_argument("--size", type=int, default=256, help="image side [px] (default 256)")
    y.add_argument("--spacing", type=float, default=0.035,
                   help="garment mesh spacing [m] (default 0.035: 600-1,100 vertices)")
    y.add_argument("--shape", nargs="*", metavar="NAME=VALUE",
                   help="fixed Anny phenotypes instead of drawn ones (within their ranges)")
    y.add_argument("--designs", default="own", choices=list(DESIGNS),
                   help="own: the project's generator in its standard ranges (default); "
                        "wide: in its widened ranges; templates: the category's GarmentCode-"
                        "format templates; all: wide and templates, half and half. Every "
                        "garment not drawn in the category's canonical panels is cut into them")
    y.add_argument("--template", nargs="*", metavar="FILE.json",
                   help="templates to draw from (default: the shared templates)")
    y.add_argument("--holdout", nargs="*", metavar="NAME",
                   help="template names no garment is drawn from (a test set's)")
    extra = ", ".join(m for m in WIDE_MOTIONS if m not in MOTION_CHOICES)
    y.add_argument("--motions", nargs="*", choices=MOTIONS, metavar="MOTION",
                   help=f"built-in motions to draw from (default: {' '.join(MOTION_CHOICES)}; "
                        f"also {extra})")
    y.add_argument("--workers", type=int, default=1, help="local processes (default 1)")
    y.add_argument("--executor", default="local", choices=["local", "ray"])
    y.add_argument("--ray-address", default=None,
                   help="Ray cluster address (default $RAY_ADDRESS, else a local Ray)")
    y.add_argument("--out", required=True, help="dataset folder (created; a rerun resumes)")
    y.add_argument("--quiet", action="store_true")
    y.set_defaults(run=_synth)

    t = sub.add_parser("train-isp", help="train a category's ISP shape prior on a synth folder")
    t.add_argument("--category", required=True, choices=CATEGORIES)
    t.add_argument("--data", required=True, help="a folder made by 'warpgarment synth'")
    t.add_argument("--epochs", type=int, default=400)
    t.add_argument("--width", type=int, default=128, help="MLP width (default 128)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    t.add_argument("--out", default=None,
                   help="weights to write (default: the package's isp/weights/C.safetensors)")
    t.add_argument("--workdir", default=None,
                   help="checkpoints and the sample table (default DATA/isp_C)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(run=_train_isp)

    e = sub.add_parser("eval-isp", help="panel IoU and rest Chamfer of an ISP prior; one JSON "
                                        "line")
    e.add_argument("--category", required=True, choices=CATEGORIES)
    e.add_argument("--data", required=True,
                   help="a synth folder: its test split, or every garment if it has no train "
                        "split")
    e.add_argument("--weights", default=None, help="weights file (default: the shipped ones)")
    e.add_argument("--split", default="test", choices=["test", "val", "all"],
                   help="garments to evaluate (default test; 'all' for a folder made with a new "
                        "--seed, whose garments the prior never saw)")
    e.add_argument("--limit", type=int, default=None, help="evaluate the first N garments")
    e.add_argument("--card", action="store_true",
                   help="also record the result and this command in the weights' card")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(run=_eval_isp)

    from .deform.convnext import ARCHITECTURES

    encoders = sorted(ARCHITECTURES)
    t = sub.add_parser("train-deform", help="train a category's deformation model D on a synth "
                                            "folder")
    t.add_argument("--category", required=True, choices=CATEGORIES)
    t.add_argument("--data", required=True, help="a folder made by 'warpgarment synth'")
    t.add_argument("--epochs", type=int, default=12)
    t.add_argument("--batch", type=int, default=8)
    t.add_argument("--encoder", default="convnext_atto", choices=encoders,
                   help="normal-map encoder (default convnext_atto)")
    t.add_argument("--body-encoder", default="convnext_zepto_rms", choices=encoders,
                   help="body-map encoder (default convnext_zepto_rms)")
    t.add_argument("--width", type=int, default=256, help="point MLP width (default 256)")
    t.add_argument("--isp", default=None, help="ISP weights (default: the shipped prior)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    t.add_argument("--limit", type=int, default=None, help="use the first N samples only")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    t.add_argument("--lr", type=float, default=5e-4,
                   help="Adam's starting learning rate, cosine-decayed (default 5e-4)")
    t.add_argument("--init", default=None,
                   help="start from these D weights (a warm restart; the card records them)")
    t.add_argument("--out", default=None,
                   help="weights to write (default: the package's deform/weights/C.safetensors)")
    t.add_argument("--workdir", default=None,
                   help="checkpoints and the sample table (default DATA/deform_C)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(run=_train_deform)

    e = sub.add_parser("eval-deform", help="raw inference of D (IoU, Chamfer, seconds per "
                                           "image, with true and estimated normals); one JSON "
                                           "line")
    e.add_argument("--category", required=True, choices=CATEGORIES)
    e.add_argument("--data", required=True,
                   help="a synth folder: its test split, or every sample if it has no train "
                        "split")
    e.add_argument("--weights", default=None, help="weights file (default: the shipped ones)")
    e.add_argument("--isp", default=None, help="ISP weights (default: the shipped prior)")
    e.add_argument("--split", default="test", choices=["test", "val", "all"])
    e.add_argument("--limit", type=int, default=None, help="evaluate the first N samples")
    e.add_argument("--clearance", type=float, default=None,
                   help="move the predicted garment this far [m] out of the body (default: "
                        "the inference's, 0.002; 0: as D puts it)")
    e.add_argument("--card", action="store_true",
                   help="also record the result and this command in the weights' card")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(run=_eval_deform)

    f = sub.add_parser("fit", help="recover the garment of one image (normal map, mask, body)")
    f.add_argument("--normal", help="normal-map PNG (the renderer's encoding)")
    f.add_argument("--mask", help="garment mask PNG")
    f.add_argument("--body", help="body.json (body shape, pose and camera)")
    f.add_argument("--batch", default=None,
                   help="instead of one image: a folder with one sub-folder per image (normal.png,"
                        " mask.png, body.json, and sample.npz as truth if present), as synth "
                        "writes them; each is fitted into OUT/<name>/, resumable")
    f.add_argument("--processed", default=None,
                   help="instead of --normal/--mask/--body: a folder in the published code's "
                        "processed layout (align/NAME_normal_align.png, align/NAME_bni_v2.npz, "
                        "segmentation/NAME-sam-labeled.png); needs --smpl-model")
    f.add_argument("--prepared", default=None,
                   help="instead of --normal/--mask/--body: a folder of photos prepared by "
                        "today's estimators (NAME_normal_align.png, NAME_seg_align.png, "
                        "NAME_body.ply, optionally NAME_crop_align.png and a sibling "
                        "smpl-<category>/NAME_all.pt); no SMPL model file needed")
    f.add_argument("--name", "--image", dest="image", default=None,
                   help="with --prepared or --processed: which photo NAME (needed when the "
                        "folder holds several)")
    f.add_argument("--body-mesh", default=None, metavar="BODY.ply",
                   help="instead of --body: the body as a mesh of any topology (SMPL, SMPL-X, "
                        "a scan) in metres in the camera's world frame; needs --camera")
    f.add_argument("--camera", default=None, metavar="CAMERA.json",
                   help="with --body-mesh: the camera of the normal map and mask")
    f.add_argument("--joints", default=None, metavar="JOINTS.json",
                   help="with --body-mesh: optional semantic joint positions [m]")
    f.add_argument("--smpl-model", default=None,
                   help="with --processed: the SMPL model file (.pkl or .npz) of its bodies")
    f.add_argument("--workers", type=int, default=1, help="with --batch: local worker processes")
    f.add_argument("--executor", default="local", choices=["local", "ray"],
                   help="with --batch: run the images on a Ray cluster")
    f.add_argument("--ray-address", default=None, help="Ray cluster address (default: local)")
    f.add_argument("--category", required=True, choices=CATEGORIES)
    f.add_argument("--out", required=True, help="output folder (replaced when the fit is done)")
    f.add_argument("--truth", default=None,
                   help="the sample's sample.npz: also report CD and IoU against it")
    f.add_argument("--weights", default=None, help="D weights (default: the shipped ones)")
    f.add_argument("--photo", default=None, metavar="P.png",
                   help="the photo in the camera's frame: photo_overlay.png shows the fitted and "
                        "the settled garment over it")
    f.add_argument("--settle-frames", type=int, default=None,
                   help="most frames of the simulator, body held still, that bring the fitted "
                        "garment to rest (default: fit.fitter.SETTLE_FRAMES; 0: off)")
    f.add_argument("--rest", default="flatten", choices=["flatten", "rescale", "pattern"],
                   help="the pattern settling starts from: each panel re-flattened from the "
                        "fit (default), ISP's shortened to the fit's median stretch, or ISP's "
                        "as it is")
    f.add_argument("--quiet", action="store_true")
    f.set_defaults(run=_fit)

    v = sub.add_parser("eval", help="synthesise unseen test samples, fit each, report the "
                                    "paper's Table 2 rows; one JSON line")
    v.add_argument("--category", required=True, choices=CATEGORIES)
    v.add_argument("--count", type=int, required=True, help="test samples (one per garment)")
    v.add_argument("--seed", type=int, required=True,
                   help="the factory's seed (not the training data's, 0)")
    v.add_argument("--normals", default="estimated", choices=["gt", "estimated"])
    v.add_argument("--mask", default="true", choices=["true", "estimated"],
                   help="true: the rendered mask (the paper's evaluation, default); estimated: "
                        "also eroded or dilated by a pixel or two")
    v.add_argument("--out", required=True,
                   help="folder for the samples, eval.json/.md, samples.jsonl, best_worst.png")
    v.add_argument("--weights", default=None, help="D weights (default: the shipped ones)")
    v.add_argument("--stage-a-iterations", type=int, default=None)
    v.add_argument("--stage-b-iterations", type=int, default=None)
    v.add_argument("--stage-a-lr", type=float, default=None,
                   help="stage A's learning rate (default: the fitter's, 1e-4)")
    v.add_argument("--stage-b-lr", type=float, default=None,
                   help="stage B's learning rate (default: the fitter's, 1e-4; 2e-4 for jackets)")
    v.add_argument("--stage-b-start", default=None,
                   choices=["finetune", "lower", "both", "by_category"],
                   help="where stage B starts: finetune (stage A's result, the published "
                        "schedule), lower (stage A's result or D's raw prediction, whichever has "
                        "the lower stage-B loss), both (from each, keeping the lower final "
                        "loss); default: the fitter's, by_category: both for jackets, otherwise "
                        "finetune (docs/FIT.md)")
    v.add_argument("--stage-b-weight", action="append", default=[], metavar="TERM=W",
                   help="set one of stage B's loss weights for every category (repeatable; "
                        "e.g. crush=0 turns off the barrier against crushed triangles that "
                        "skirts get by default; docs/FIT.md)")
    v.add_argument("--clearance", type=float, default=None,
                   help="move D's prediction this far [m] out of the body before fitting "
                        "(default: the inference's, 0.002; 0: as D puts it)")
    v.add_argument("--visibility", default=None,
                   choices=["two_layers", "front", "front_mask", "by_category"],
                   help="which faces both stages' image terms see (default: the fitter's, "
                        "by_category: front for jackets, otherwise two_layers, the published "
                        "front two layers; docs/FIT.md)")
    v.add_argument("--settle-frames", type=int, default=None,
                   help="most frames settling the fit and the truth may take (default: "
                        "fit.fitter.SETTLE_FRAMES; 0: no settling, the paper's four rows only, "
                        "in well under the time)")
    v.add_argument("--size", type=int, default=256, help="image side [px] (default 256)")
    v.add_argument("--workers", type=int, default=1, help="local worker processes")
    v.add_argument("--executor", default="local", choices=["local", "ray"],
                   help="run the samples on a Ray cluster")
    v.add_argument("--ray-address", default=None, help="Ray cluster address (default: local)")
    v.add_argument("--quiet", action="store_true")
    v.set_defaults(run=_eval)
    return p


def main(argv=None) -> int:
    os.environ.setdefault("WARPGARMENT_KERNEL_CACHE",
                          str(Path.home() / ".cache" / "warpgarment" / "warp"))
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"warpgarment: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
