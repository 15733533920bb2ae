"""The commands that recover garments from images: ``fit`` and ``eval``. Their tuning knobs
(each stage's iterations, rate, weights, visibility and start; the settling; the clearance) are
the fitter's settings, set with ``--set NAME=VALUE`` (:mod:`warpgarment.fit.settings`)."""

from __future__ import annotations

SET_HELP = ("set one of the fitter's settings over the category's (repeatable), e.g. "
            "stage_b.lr=2e-4, stage_a.iterations=100, stage_b.weights.crush=0, "
            "stage_b.start=both, stage_a.visibility=front, settle.frames=0 (no settling), "
            "clearance=0 (D's prediction as it is); the names: warpgarment.fit.FitSettings "
            "(docs/FIT.md)")
ISP_HELP = ("ISP weights that D was trained with (train-deform --isp; default: the shipped "
            "prior)")


def add_fit(sub, shared) -> None:
    from ..pattern import CATEGORIES

    f = sub.add_parser("fit", parents=[shared["workers"], shared["quiet"]],
                       help="recover the garment of one image (normal map, mask, body)")
    f.add_argument("--normal", help="normal-map PNG (the renderer's encoding)")
    f.add_argument("--mask", help="garment mask PNG")
    f.add_argument("--body", help="body.json (body shape, pose and camera)")
    f.add_argument("--batch", default=None,
                   help="instead of one image: a folder with one sub-folder per image (normal.png,"
                        " mask.png, body.json, and sample.npz as truth if present), as synth "
                        "writes them; each is fitted into OUT/<name>/, resumable (--workers, "
                        "--executor: how they are spread)")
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
    f.add_argument("--category", required=True, choices=CATEGORIES)
    f.add_argument("--out", required=True, help="output folder (replaced when the fit is done)")
    f.add_argument("--truth", default=None,
                   help="the sample's sample.npz: also report CD and IoU against it")
    f.add_argument("--weights", default=None, help="D weights (default: the shipped ones)")
    f.add_argument("--isp", default=None, help=ISP_HELP)
    f.add_argument("--photo", default=None, metavar="P.png",
                   help="the photo in the camera's frame: photo_overlay.png shows the fitted and "
                        "the settled garment over it")
    f.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    f.set_defaults(run=fit)


def _settings(args):
    from ..fit.settings import FitSettings, parse_overrides

    return FitSettings.for_category(args.category, parse_overrides(args.set))


def fit(args) -> int:
    import json

    from ..fit.run import fit_batch, fit_command

    settings = _settings(args)
    if args.batch is not None:
        given = [n for n in ("normal", "mask", "body", "truth", "photo")
                 if getattr(args, n) is not None]
        if given:
            raise ValueError(f"--batch: give the images in its folder, not --{given[0]}")
        summary = fit_batch(args.batch, args.category, args.out, weights=args.weights,
                            isp=args.isp, workers=args.workers, executor=args.executor,
                            ray_address=args.ray_address, quiet=args.quiet, settings=settings)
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
        report = _fit_converted(args, sources[0], settings)
    else:
        missing = [n for n in ("normal", "mask", "body") if getattr(args, n) is None]
        if missing:
            raise ValueError(f"fit: --{missing[0]} is required (or --batch DIR, --prepared "
                             "DIR, --processed DIR, or --body-mesh with --camera)")
        report = fit_command(args.normal, args.mask, args.body, args.category, args.out,
                             truth=args.truth, weights=args.weights, isp=args.isp,
                             quiet=args.quiet, photo=args.photo, settings=settings)
    line = {"out": str(args.out)}
    for state, prefix in (("fitted", ""), ("settled", "settled_")):
        got = report["states"].get(state, {})
        line.update({prefix + k: got[k] for k in ("iou", "cd_x1e3") if k in got})
    print(json.dumps({**line, "seconds": report["seconds"]["total"]}))
    return 0


def _fit_converted(args, source: str, settings) -> dict:
    """``fit --processed``, ``--prepared`` or ``--body-mesh``: the inputs made from the given
    layout in a temporary folder, fitted, and kept in the output's ``inputs/``."""
    import tempfile
    from pathlib import Path

    from ..fit import prepared, processed
    from ..fit.run import fit_command

    held = ("normal", "mask", "body") if args.body_mesh is None else ("body",)
    given = [n for n in held if getattr(args, n) is not None]
    if given:
        raise ValueError(f"{source}: it gives the {'image' if len(held) > 1 else 'body'}"
                         f", not --{given[0]}")
    if args.image is not None and args.body_mesh is not None:
        raise ValueError("--name: goes with --prepared or --processed")
    if args.photo is not None and args.body_mesh is None:
        raise ValueError(f"--photo: {source}'s folder holds its photo, in its own "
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
        return fit_command(inputs / "normal.png", inputs / "mask.png", inputs / "body.json",
                           args.category, args.out, truth=args.truth, weights=args.weights,
                           isp=args.isp, quiet=args.quiet, inputs=inputs, extra={key: info},
                           photo=photo, settings=settings)


def add_eval(sub, shared) -> None:
    from ..fit.evaluate import MASKS, NORMALS
    from ..pattern import CATEGORIES
    from ..synth.factory import DESIGNS

    v = sub.add_parser("eval", parents=[shared["workers"], shared["quiet"], shared["errors"]],
                       help="synthesise unseen test samples, fit each, report the paper's "
                            "Table 2 rows; one JSON line")
    v.add_argument("--category", required=True, choices=CATEGORIES)
    v.add_argument("--count", type=int, default=None,
                   help="test samples (one per garment); with --data: at most this many")
    v.add_argument("--seed", type=int, default=None,
                   help="the factory's seed (not the training data's, 0)")
    v.add_argument("--designs", default="own", choices=DESIGNS,
                   help="what the samples made here are drawn from, as synth --designs")
    v.add_argument("--template", nargs="*", metavar="FILE.json",
                   help="templates to draw from (default: the shared ones); also where the "
                        "templates of --data samples are found")
    v.add_argument("--holdout", nargs="*", metavar="NAME", help="as synth --holdout")
    v.add_argument("--data", default=None,
                   help="instead of --count/--seed: fit the samples of a folder synth made")
    v.add_argument("--split", default="all", choices=("test", "val", "train", "all"),
                   help="with --data: which split (default all)")
    v.add_argument("--normals", default="estimated", choices=NORMALS)
    v.add_argument("--mask", default="true", choices=MASKS,
                   help="true: the rendered mask (the paper's evaluation, default); estimated: "
                        "also eroded or dilated by a pixel or two")
    v.add_argument("--out", required=True,
                   help="folder for the samples, eval.json/.md, samples.jsonl, best_worst.png")
    v.add_argument("--weights", default=None, help="D weights (default: the shipped ones)")
    v.add_argument("--isp", default=None, help=ISP_HELP)
    v.add_argument("--size", type=int, default=256, help="image side [px] (default 256)")
    v.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    v.set_defaults(run=evaluate)


def evaluate(args) -> int:
    import json

    from ..fit.evaluate import eval_fit
    from ..fit.settings import parse_overrides
    from ..pattern.spec import read_spec

    for t in args.template or ():  # read and checked before any work
        read_spec(t)
    result = eval_fit(args.category, args.count, args.seed, args.out, normals=args.normals,
                      mask=args.mask, weights=args.weights, isp=args.isp,
                      overrides=parse_overrides(args.set), size=args.size, designs=args.designs,
                      templates=tuple(args.template or ()), holdout=tuple(args.holdout or ()),
                      data=args.data, split=args.split, workers=args.workers,
                      executor=args.executor, ray_address=args.ray_address,
                      errors=args.errors, progress=not args.quiet)
    print(json.dumps(result))
    return 0


COMMANDS = (add_fit, add_eval)
