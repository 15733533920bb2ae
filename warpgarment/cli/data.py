"""The commands that make training data and train and measure the priors: ``synth``,
``train-isp``, ``eval-isp``, ``train-deform``, ``eval-deform``."""

from __future__ import annotations

from pathlib import Path

from .common import command_line, key_values, prior

SPLITS = ("test", "val", "all")
"""What ``eval-isp`` and ``eval-deform`` measure: a folder's test or validation split, or all
of it (a folder made with a new seed, whose garments no prior saw)."""


def add_synth(sub, shared) -> None:
    from ..body.motion import MOTIONS
    from ..pattern import CATEGORIES
    from ..synth.factory import DESIGNS, SAMPLES_PER_GARMENT
    from ..synth.ranges import MOTION_CHOICES, WIDE_MOTIONS

    y = sub.add_parser("synth", parents=[shared["workers"], shared["quiet"]],
                       help="make training data: simulated, rendered garments")
    y.add_argument("--category", required=True, help=f"one of {', '.join(CATEGORIES)}")
    y.add_argument("--count", type=int, required=True, help="garments to make")
    y.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    y.add_argument("--samples-per-garment", type=int, default=SAMPLES_PER_GARMENT,
                   help=f"deformed states rendered per garment (default {SAMPLES_PER_GARMENT})")
    y.add_argument("--size", type=int, default=256, help="image side [px] (default 256)")
    y.add_argument("--spacing", type=float, default=0.035,
                   help="garment mesh spacing [m] (default 0.035: 600-1,100 vertices)")
    y.add_argument("--shape", nargs="*", metavar="NAME=VALUE",
                   help="fixed Anny phenotypes instead of drawn ones (within their ranges)")
    y.add_argument("--designs", default="own", choices=DESIGNS,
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
    y.add_argument("--out", required=True, help="dataset folder (created; a rerun resumes)")
    y.set_defaults(run=synth)


def synth_config(args):
    """The :class:`~warpgarment.synth.SynthConfig` of parsed ``synth`` arguments."""
    from ..synth import SynthConfig

    return SynthConfig(category=args.category, count=args.count, seed=args.seed,
                       samples_per_garment=args.samples_per_garment, size=args.size,
                       spacing=args.spacing,
                       shape=tuple(sorted(key_values(args.shape, "--shape").items())),
                       designs=args.designs,
                       templates=tuple(str(t) for t in args.template or ()),
                       holdout=tuple(args.holdout or ()),
                       motions=tuple(args.motions or ()))


def synth(args) -> int:
    from ..pattern.spec import read_spec
    from ..synth import synthesize

    for t in args.template or ():  # read and checked before any work
        read_spec(t)
    config = synth_config(args)
    report = synthesize(config, Path(args.out), workers=args.workers, executor=args.executor,
                        ray_address=args.ray_address, quiet=args.quiet)
    print(f"{report['category']}: {report['samples_made']} samples made from "
          f"{report['garments_run']} garments ({report['rejected']} rejected) in "
          f"{report['seconds']:.1f} s: {report['samples_per_hour']:.0f} samples/hour; "
          f"{report['samples_total']} samples of this run in {args.out}")
    return 0


def _folder(path) -> Path:
    data = Path(path)
    if not data.is_dir():
        raise ValueError(f"--data {data}: not a folder")
    return data


def _training_parser(sub, shared, name: str, room: str, what: str, epochs: int,
                     parents=("quiet",)):
    """A training subcommand's parser with the flags every training takes: the category, the
    data, epochs, seed, threads, resuming, the weights written and the working folder."""
    from ..pattern import CATEGORIES

    t = sub.add_parser(name, parents=[shared[p] for p in parents],
                       help=f"train a category's {what} on a synth folder")
    t.add_argument("--category", required=True, choices=CATEGORIES)
    t.add_argument("--data", required=True, help="a folder made by 'warpgarment synth'")
    t.add_argument("--epochs", type=int, default=epochs)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    t.add_argument("--out", default=None,
                   help=f"weights to write (default: the package's {room}/weights/C.safetensors)")
    t.add_argument("--workdir", default=None,
                   help=f"checkpoints and the sample table (default DATA/{room}_C)")
    return t


def add_train_isp(sub, shared) -> None:
    t = _training_parser(sub, shared, "train-isp", "isp", "ISP shape prior", 400)
    t.add_argument("--width", type=int, default=128, help="MLP width (default 128)")
    t.set_defaults(run=train_isp)


def train_isp(args) -> int:
    from ..isp.model import ISPConfig
    from ..isp.train import TrainSettings, train_isp

    settings = TrainSettings(epochs=args.epochs, seed=args.seed, threads=args.threads)
    card = train_isp(args.category, _folder(args.data), out=args.out, workdir=args.workdir,
                     settings=settings, config=ISPConfig(width=args.width), resume=args.resume,
                     progress=not args.quiet, command=command_line(args))
    losses = card["final_losses"] or {}
    print(f"{args.category}: {card['train_garments']} garments, {card['epochs']} epochs in "
          f"{card['training_seconds_this_run']:.0f} s; signed distance L1 "
          f"{losses.get('sdf', float('nan')) * 1e3:.2f} mm, rest L1 "
          f"{losses.get('atlas', float('nan')) * 1e3:.2f} mm; wrote {card['weights']}")
    return 0


def add_eval_isp(sub, shared) -> None:
    from ..pattern import CATEGORIES

    e = sub.add_parser("eval-isp", parents=[shared["quiet"]],
                       help="panel IoU and rest Chamfer of an ISP prior; one JSON line")
    e.add_argument("--category", required=True, choices=CATEGORIES)
    e.add_argument("--data", required=True,
                   help="a synth folder: its test split, or every garment if it has no train "
                        "split")
    e.add_argument("--weights", default=None, help="weights file (default: the shipped ones)")
    e.add_argument("--split", default="test", choices=SPLITS,
                   help="garments to evaluate (default test; 'all' for a folder made with a new "
                        "--seed, whose garments the prior never saw)")
    e.add_argument("--limit", type=int, default=None, help="evaluate the first N garments")
    e.add_argument("--card", action="store_true",
                   help="also record the result and this command in the weights' card")
    e.set_defaults(run=eval_isp)


def eval_isp(args) -> int:
    import json

    from ..isp.train import eval_isp

    result = eval_isp(args.category, _folder(args.data), weights=args.weights, limit=args.limit,
                      split=args.split, progress=not args.quiet)
    if args.card:
        from ..isp.train import record_eval

        record_eval(args.category, args.weights, result, command_line(args))
    print(json.dumps(result))
    return 0


def add_train_deform(sub, shared) -> None:
    from ..deform.convnext import ARCHITECTURES

    encoders = sorted(ARCHITECTURES)
    t = _training_parser(sub, shared, "train-deform", "deform", "deformation model D", 12,
                         parents=("quiet", "errors", "workers"))
    t.add_argument("--batch", type=int, default=8)
    t.add_argument("--encoder", default="convnext_atto", choices=encoders,
                   help="normal-map encoder (default convnext_atto)")
    t.add_argument("--body-encoder", default="convnext_zepto_rms", choices=encoders,
                   help="body-map encoder (default convnext_zepto_rms)")
    t.add_argument("--width", type=int, default=256, help="point MLP width (default 256)")
    t.add_argument("--isp", default=None, help="ISP weights (default: the shipped prior)")
    t.add_argument("--limit", type=int, default=None, help="use the first N samples only")
    t.add_argument("--lr", type=float, default=5e-4,
                   help="Adam's starting learning rate, cosine-decayed (default 5e-4)")
    t.add_argument("--init", default=None,
                   help="start from these D weights (a warm restart; the card records them)")
    t.set_defaults(run=train_deform)


def train_deform(args) -> int:
    from ..deform.model import DeformConfig
    from ..deform.train import DeformSettings, train_deform

    data = _folder(args.data)
    if args.width is not None and not 8 <= args.width <= 1024:
        raise ValueError(f"--width {args.width!r}: expected 8 to 1024")
    if not args.lr > 0:
        raise ValueError(f"--lr {args.lr!r}: expected a positive learning rate")
    settings = DeformSettings(epochs=args.epochs, seed=args.seed, threads=args.threads,
                              batch=args.batch, limit=args.limit, lr=args.lr,
                              errors=args.errors)
    config = DeformConfig(normal_encoder=args.encoder, body_encoder=args.body_encoder,
                          width=args.width)
    card = train_deform(args.category, data, out=args.out, workdir=args.workdir,
                        settings=settings, config=config, resume=args.resume,
                        progress=not args.quiet, command=command_line(args),
                        prior=prior(args.category, args.isp), init=args.init,
                        workers=args.workers, executor=args.executor,
                        ray_address=args.ray_address)
    print(f"{args.category}: {card['train_samples']} samples, best epoch {card['best_epoch']} "
          f"of {len(card['history'])}: validation position error "
          f"{card['best_val_error_mm']:.1f} mm; wrote {card['weights']}")
    return 0


def add_eval_deform(sub, shared) -> None:
    from ..pattern import CATEGORIES

    e = sub.add_parser("eval-deform", parents=[shared["quiet"], shared["errors"]],
                       help="raw inference of D (IoU, Chamfer, seconds per image, with true and "
                            "estimated normals); one JSON line")
    e.add_argument("--category", required=True, choices=CATEGORIES)
    e.add_argument("--data", required=True,
                   help="a synth folder: its test split, or every sample if it has no train "
                        "split")
    e.add_argument("--weights", default=None, help="weights file (default: the shipped ones)")
    e.add_argument("--isp", default=None, help="ISP weights (default: the shipped prior)")
    e.add_argument("--split", default="test", choices=SPLITS)
    e.add_argument("--limit", type=int, default=None, help="evaluate the first N samples")
    e.add_argument("--clearance", type=float, default=None,
                   help="move the predicted garment this far [m] out of the body (default: "
                        "the inference's, 0.002; 0: as D puts it)")
    e.add_argument("--card", action="store_true",
                   help="also record the result and this command in the weights' card")
    e.set_defaults(run=eval_deform)


def eval_deform(args) -> int:
    import json

    from ..deform.predict import DeformationModel
    from ..deform.train import eval_deform

    data = _folder(args.data)
    model = DeformationModel.load(args.category, args.weights,
                                  prior=prior(args.category, args.isp))
    clearance = {} if args.clearance is None else {"clearance": args.clearance}
    result = eval_deform(args.category, data, split=args.split, limit=args.limit,
                         progress=not args.quiet, model=model, errors=args.errors,
                         **clearance)
    if args.card:
        from ..deform.train import record_eval

        record_eval(args.category, args.weights, result, command_line(args))
    print(json.dumps(result))
    return 0


COMMANDS = (add_synth, add_train_isp, add_eval_isp, add_train_deform, add_eval_deform)
