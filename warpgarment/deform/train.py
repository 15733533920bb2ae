"""Training and evaluating a category's D (``warpgarment train-deform`` / ``eval-deform``).

Loss (paper Eq. 8): the squared distance between predicted and true positions at the lattice
points the garment covers (in cm^2), plus ``occupancy_weight`` times the binary cross-entropy of
the occupancy logits at lattice points drawn uniformly. Each step takes a batch of samples, with
ground-truth normals or (half the time) the sample's estimated-looking normals
(``corrupt_normals``), and one random image-plane scale and shift per sample applied to its images
and to its points' projections alike. Adam with a cosine-decayed learning rate; checkpoints every
epoch and resumes from the last; the checkpoint with the best validation error is kept and
shipped (early stopping). A run may start from a trained D (``init``): a second cosine from where
a shorter schedule ended (a warm restart), recorded in the card with the weights it began from.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ..isp.data import SIDES
from ..training import plot_curves, save_checkpoint
from .data import build_table
from .model import DeformConfig, DeformNet
from .predict import CLEARANCE, WEIGHTS_DIR, DeformationModel, Prototype, save_weights


@dataclass(frozen=True)
class DeformSettings:
    """How D is trained on a folder of samples."""

    epochs: int = 12
    batch: int = 8
    """Samples per step."""
    points: int = 384
    """Lattice points per side and sample: half uniform (occupancy), half on the garment."""
    lr: float = 5e-4
    """Adam's learning rate."""
    occupancy_weight: float = 10.0
    """Weight of the occupancy's cross entropy beside the position loss [cm^2]."""
    estimated_fraction: float = 0.5
    """Share of the samples seen with estimated-style normals (the rest: true normals)."""
    shift: float = 0.04
    """Largest image-plane shift (fraction of the image half-width)."""
    scale: float = 0.05
    """Largest relative image-plane scale change."""
    seed: int = 0
    threads: int = 2
    """torch's CPU threads."""
    val_samples: int = 48
    """Validation samples measured after each epoch."""
    limit: int | None = None
    """Use only the first samples of the folder (tests)."""
    errors: str = "estimator"
    """The family of the estimated normals' errors (:data:`~warpgarment.synth.corrupt.ERRORS`)
    trained on."""


def _augment(images, pix_f, pix_b, rng: np.random.Generator, s: DeformSettings):
    """One random scale and shift per sample, applied to the images and to the projections."""
    b = images.shape[0]
    scale = torch.from_numpy(1 + rng.uniform(-s.scale, s.scale, b)).float()
    shift = torch.from_numpy(rng.uniform(-s.shift, s.shift, (b, 2))).float()
    # output pixel p' = scale * p + shift reads input pixel (p' - shift) / scale
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0] = theta[:, 1, 1] = 1 / scale
    theta[:, :, 2] = -shift / scale[:, None]
    grid = F.affine_grid(theta, list(images.shape), align_corners=False)
    out = F.grid_sample(images, grid, mode="bilinear", padding_mode="zeros", align_corners=False)

    def move(p):
        return p * scale[:, None, None] + shift[:, None, :]

    return out, move(pix_f), move(pix_b)


def _batch(table, index, rng, s: DeformSettings, augment: bool, estimated=None):
    """Inputs and targets of samples ``index``: images (B, C, H, W), per point uvs, skin,
    projections, occupancy and positions, and which points carry a position loss."""
    b, q = len(index), s.points
    images = torch.from_numpy(np.asarray(table.images[index], np.float32))
    if estimated is None:
        estimated = rng.random(b) < s.estimated_fraction if augment else np.zeros(b, bool)
    if estimated.any():
        images[estimated, :4] = torch.from_numpy(
            np.asarray(table.estimated[index[estimated]], np.float32))
    cols = {k: [] for k in ("uvs", "skin", "pf", "pb", "occ", "pos", "pos_w")}
    for i in index:
        occ = np.asarray(table.occupied[i])
        for side in range(len(SIDES)):
            uniform = rng.integers(occ.shape[1], size=q // 2)
            inside = np.flatnonzero(occ[side])
            on = inside[rng.integers(len(inside), size=q - q // 2)] if len(inside) else \
                rng.integers(occ.shape[1], size=q - q // 2)
            pick = np.concatenate([uniform, on])
            cols["uvs"].append(np.c_[table.uv[side][pick], np.full(q, SIDES[side])])
            cols["skin"].append(table.skin[i, side][pick])
            cols["pf"].append(table.pix_front[i, side][pick])
            cols["pb"].append(table.pix_back[i, side][pick])
            cols["occ"].append(occ[side][pick])
            cols["pos"].append(table.positions[i, side][pick])
            cols["pos_w"].append(np.r_[np.zeros(q // 2), np.ones(q - q // 2)] * occ[side][pick])
    t = {k: torch.from_numpy(np.asarray(np.stack(v).reshape(b, 2 * q, -1).squeeze(-1)
                                        if k in ("occ", "pos_w") else
                                        np.stack(v).reshape(b, 2 * q, -1), np.float32))
         for k, v in cols.items()}
    if augment:
        images, t["pf"], t["pb"] = _augment(images, t["pf"], t["pb"], rng, s)
    return images, t


def _losses(net, images, t, s: DeformSettings):
    logit, pos = net(images, t["uvs"], t["skin"], t["pf"], t["pb"])
    err2 = ((pos - t["pos"]) ** 2).sum(-1)
    w = t["pos_w"]
    position = (err2 * w).sum() / w.sum().clamp_min(1) * 1e4            # cm^2
    uniform = torch.zeros_like(w)
    half = s.points // 2
    for side in range(len(SIDES)):
        uniform[:, side * s.points: side * s.points + half] = 1
    bce = (F.binary_cross_entropy_with_logits(logit, t["occ"], reduction="none") * uniform).sum() \
        / uniform.sum()
    error_mm = ((err2.sqrt() * w).sum() / w.sum().clamp_min(1)) * 1e3
    correct = (((logit > 0).float() == t["occ"]).float() * uniform).sum() / uniform.sum()
    parts = {"position_cm2": position, "bce": bce, "error_mm": error_mm,
             "occupancy_acc": correct}
    return position + s.occupancy_weight * bce, {k: float(v.detach()) for k, v in parts.items()}


def train_deform(category: str, data, *, out=None, workdir=None, settings: DeformSettings = None,
                 config: DeformConfig = None, resume: bool = False, progress: bool = True,
                 command: str | None = None, prior=None, init=None, log=print, workers: int = 1,
                 executor: str = "local", ray_address: str | None = None) -> dict:
    """Train a category's D on the train split of a synth folder, with the category's shipped
    shape prior (or ``prior``). Writes ``out`` (default the package's
    ``deform/weights/<category>.safetensors``), its card (``.json``) and a training-curve PNG;
    the table and checkpoints live in ``workdir`` (default ``<data>/deform_<category>``).

    ``init``: a D weights file of the category to start from instead of a random network (its
    configuration is used, and its prototype must be the prior's, which the table is built on);
    the card records it (``init``: path, SHA-256, its card's commands and best epoch).
    ``workers``, ``executor``, ``ray_address``: where the table's rows are made
    (:func:`~.data.build_table`)."""
    from ..io import load_torch, write_json
    from ..isp import ShapePrior

    settings = settings or DeformSettings()
    config = config or DeformConfig()
    if int(settings.epochs) != settings.epochs or settings.epochs < 1:
        raise ValueError(f"--epochs {settings.epochs!r}: expected at least 1")
    torch.set_num_threads(settings.threads)
    torch.manual_seed(settings.seed)
    data = Path(data)
    workdir = Path(workdir) if workdir is not None else data / f"deform_{category}"
    out = Path(out) if out is not None else WEIGHTS_DIR / f"{category}.safetensors"
    prior = prior if prior is not None else ShapePrior.load(category)
    start_model = None
    if init is not None:
        start_model, config = _init_model(category, init, prior, config)
    t0 = time.perf_counter()
    table = build_table(data, category, prior, workdir, limit=settings.limit,
                        image_size=config.image_size, errors=settings.errors, progress=progress,
                        workers=workers, executor=executor, ray_address=ray_address)
    table_seconds = time.perf_counter() - t0
    train = np.flatnonzero(table.splits == "train")
    val = np.flatnonzero(table.splits == "val")
    if len(train) == 0:
        raise ValueError(f"--data {data}: no {category} samples in the train split")
    if len(val) == 0:  # a tiny folder: validate on the training samples
        val = train
    val = val[np.linspace(0, len(val) - 1, min(settings.val_samples, len(val))).astype(int)]
    # the table in memory (a few hundred MB per category): random access to a memory map is
    # slower than the network
    table = _load(table)

    net = DeformNet(config)
    if start_model is not None:
        net.load_state_dict(start_model.net.state_dict())
    opt = torch.optim.Adam(net.parameters(), lr=settings.lr)
    steps_per_epoch = max(1, len(train) // settings.batch)
    total = settings.epochs * steps_per_epoch
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: 0.5 * (1 + np.cos(np.pi * min(k, total) / total)) * 0.95 + 0.05)
    ckpt = workdir / "checkpoint.pt"
    best_path = workdir / "best.pt"
    history, start, best = [], 0, None
    # which samples a checkpoint was made on: a run on a grown dataset does not resume it
    samples = [len(table), hashlib.sha256(json.dumps(list(table.ids)).encode()).hexdigest()[:16]]
    if resume and ckpt.is_file():
        history, start, best = _resume(ckpt, config, samples, net, opt, sched)
        log(f"train-deform {category}: resuming after epoch {start}")
    val_rng_seed = settings.seed + 1
    for epoch in range(start, settings.epochs):
        row = _epoch(net, opt, sched, table, train, settings, epoch,
                     f"train-deform {category} {epoch + 1}/{settings.epochs}", progress)
        row.update({f"val_{k}": v for k, v in _validate(net, table, val, settings,
                                                           val_rng_seed).items()})
        history.append(row)
        if best is None or row["val_error_mm"] < best["val_error_mm"]:
            best = {"epoch": epoch + 1, "val_error_mm": row["val_error_mm"]}
            save_checkpoint(best_path, {"net": net.state_dict()})
        save_checkpoint(ckpt, {"net": net.state_dict(), "opt": opt.state_dict(),
                                "sched": sched.state_dict(), "history": history,
                                "epoch": epoch + 1, "best": best, "config": config.to_dict(),
                                "samples": samples})
        log(f"train-deform {category}: epoch {epoch + 1} train {row['error_mm']:.1f} mm, "
            f"val {row['val_error_mm']:.1f} mm, val occupancy {row['val_occupancy_acc']:.3f} "
            f"({row['seconds']:.0f} s)")
    net.load_state_dict(load_torch(best_path)["net"])
    out.parent.mkdir(parents=True, exist_ok=True)
    save_weights(net, category, out, Prototype.of(prior))
    curve = out.with_name(out.stem + "_training.png")
    before = _init_card(init, start_model).get("history", []) if start_model is not None else []
    plot_history(history, curve, f"D {category}: {len(train)} training samples", before)
    card = _card(category, out, config, settings, command, data, prior, train, val, best,
                 table_seconds, history, init, start_model)
    write_json(out.with_suffix(".json"), card)
    return card


def _card(category, out, config, settings, command, data, prior, train, val, best,
          table_seconds, history, init, start_model) -> dict:
    """The weights' card: the commands, data, sizes, times and the per-epoch history."""
    from ..isp.train import data_command, data_revision

    return {"category": category, "model": "deform", "weights": str(out),
            "config": config.to_dict(),
            "settings": asdict(settings), "training_command": command or "",
            "data_command": data_command(data, category),
            "data_revision": data_revision(data, category),
            "isp_training_command": prior.card.get("training_command", ""),
            "train_samples": len(train), "val_samples": len(val),
            "best_epoch": best["epoch"], "best_val_error_mm": round(best["val_error_mm"], 2),
            "table_seconds": round(table_seconds, 1),
            "training_seconds": round(sum(h["seconds"] for h in history), 1),
            "threads": settings.threads, "torch": torch.__version__,
            **({"init": _init_record(init, start_model)} if start_model is not None else {}),
            "history": [{k: round(v, 4) if isinstance(v, float) else v for k, v in h.items()}
                        for h in history]}


def _resume(ckpt: Path, config: DeformConfig, samples: list, net, opt, sched):
    """Load a checkpoint made with ``config`` on ``samples`` (their count and hash) into the
    network, the optimiser and the schedule; (history, epochs done, best)."""
    from ..io import load_torch

    state = load_torch(ckpt)
    if state["config"] != config.to_dict():
        raise ValueError(f"--resume: {ckpt} was made with {state['config']}, not "
                         f"{config.to_dict()}")
    if state.get("samples", samples) != samples:
        raise ValueError(f"--resume: {ckpt} was made on another set of samples "
                         f"({state['samples'][0]}) than this table's ({samples[0]}: the data "
                         "changed since); pass another --workdir to train afresh")
    net.load_state_dict(state["net"])
    opt.load_state_dict(state["opt"])
    sched.load_state_dict(state["sched"])
    return state["history"], state["epoch"], state["best"]


def _epoch(net, opt, sched, table, train, settings: DeformSettings, epoch: int, desc: str,
           progress: bool) -> dict:
    """One epoch of :func:`train_deform`: the training samples in the epoch's order, in
    batches; its row of the history (mean losses, seconds)."""
    from tqdm import tqdm

    steps = max(1, len(train) // settings.batch)
    rng = np.random.default_rng([settings.seed, epoch])
    order = rng.permutation(train)[:steps * settings.batch]
    net.train()
    sums: dict[str, float] = {}
    te = time.perf_counter()
    bar = tqdm(range(steps), desc=desc, unit="step", disable=not progress)
    for k in bar:
        idx = order[k * settings.batch:(k + 1) * settings.batch]
        images, t = _batch(table, idx, rng, settings, augment=True)
        loss, parts = _losses(net, images, t, settings)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
        opt.step()
        sched.step()
        for key, v in parts.items():
            sums[key] = sums.get(key, 0.0) + v
        bar.set_postfix(error_mm=f"{parts['error_mm']:.1f}", bce=f"{parts['bce']:.3f}")
    return {"epoch": epoch + 1, **{k: v / steps for k, v in sums.items()},
            "seconds": time.perf_counter() - te}


def _init_model(category: str, init, prior, config: DeformConfig):
    """The D to start from and the configuration to train with (its own)."""
    init = Path(init)
    try:
        model = DeformationModel.load(category, init, prior=prior)
    except (FileNotFoundError, ValueError) as e:
        raise ValueError(f"--init {init}: {e}") from None
    if config != DeformConfig() and config != model.net.config:
        raise ValueError(f"--init {init}: its configuration {model.net.config.to_dict()} is not "
                         f"the one asked for ({config.to_dict()})")
    mine = Prototype.of(prior)
    if model.prototype.maps.shape != mine.maps.shape or not (
            np.allclose(model.prototype.maps, mine.maps, atol=1e-5)
            and np.allclose(model.prototype.domain, mine.domain)):
        raise ValueError(f"--init {init}: trained with another prototype than the {category} "
                         "shape prior's (the prior was trained again since); train from scratch")
    return model, model.net.config


def _init_card(init, model) -> dict:
    """The card of the ``--init`` weights: their own, or, for a file without a card beside it
    that is a copy of the shipped weights, the shipped card."""
    card = model.card
    if card:
        return card
    shipped = WEIGHTS_DIR / f"{model.category}.safetensors"
    if shipped.is_file() and shipped.with_suffix(".json").is_file() and (
            _sha256(shipped) == _sha256(init)):
        return json.loads(shipped.with_suffix(".json").read_text())
    return {}


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _init_record(init, model) -> dict:
    """What the card records of ``--init``: its path, SHA-256 and its card's commands
    (:func:`_init_card`)."""
    card = _init_card(init, model)
    return {"weights": str(init),
            "sha256": _sha256(init),
            "training_command": card.get("training_command", ""),
            "data_command": card.get("data_command", ""),
            "best_epoch": card.get("best_epoch"),
            "best_val_error_mm": card.get("best_val_error_mm"),
            "epochs": len(card.get("history", [])),
            **({"init": card["init"]} if "init" in card else {})}


def embed_prototype(category: str, isp_weights, *, weights=None, command: str = "") -> Path:
    """Write into a D weights file written before D carried its prototype (default the shipped
    ``<category>.safetensors``) the prototype of the shape prior it was trained with
    (``isp_weights``, e.g. the prior's file from the commit D was trained at), and record it in
    D's card; the network's weights are untouched. Then the category's shape prior can be
    trained again without changing what D's displacements start from."""
    import hashlib

    from ..io import write_json
    from ..isp import ShapePrior

    path = Path(weights) if weights is not None else WEIGHTS_DIR / f"{category}.safetensors"
    isp_weights = Path(isp_weights)
    prior = ShapePrior.load(category, isp_weights)
    model = DeformationModel.load(category, path, prior=prior)
    model.prototype = Prototype.of(prior)
    model.save(path)
    card_path = path.with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.is_file() else {"category": category}
    card["prototype"] = {
        "isp_weights_sha256": hashlib.sha256(isp_weights.read_bytes()).hexdigest(),
        "isp_training_command": prior.card.get("training_command", ""),
        "command": command}
    write_json(card_path, card)
    return path


def plot_history(history: list[dict], path: Path, title: str, before: list[dict] = ()) -> None:
    """Training and validation position error and validation occupancy error per epoch;
    ``before``: the history of the weights a warm restart began from (from their card, or the
    shipped one for a copy of the shipped weights: :func:`_init_card`), drawn first (its epochs
    numbered before this run's, a dotted line where the restart begins)."""
    offset = len(before)
    history = list(before) + [{**h, "epoch": h["epoch"] + offset} for h in history]
    plot_curves(path, title, [h["epoch"] for h in history], {
        "train position error [mm]": [h["error_mm"] for h in history],
        "val position error [mm]": [h["val_error_mm"] for h in history],
        "val occupancy error [%]": [100 * (1 - h["val_occupancy_acc"]) for h in history],
    }, restart=offset)


def _load(table):
    from dataclasses import replace

    return replace(table, **{k: np.ascontiguousarray(getattr(table, k)) for k in
                             ("images", "estimated", "skin", "pix_front", "pix_back", "occupied",
                              "positions")})


def _validate(net, table, val, s: DeformSettings, seed: int) -> dict:
    """Mean position error [mm] and occupancy accuracy on validation samples, half of them with
    estimated normals (fixed draws)."""
    rng = np.random.default_rng(seed)
    net.eval()
    sums: dict[str, float] = {}
    chunks = [val[k:k + s.batch] for k in range(0, len(val), s.batch)]
    with torch.no_grad():
        for chunk in chunks:
            est = np.arange(len(chunk)) % 2 == 1
            images, t = _batch(table, chunk, rng, s, augment=False, estimated=est)
            _, parts = _losses(net, images, t, s)
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v
    return {k: v / len(chunks) for k, v in sums.items()}


def eval_deform(category: str, data, *, weights=None, split: str = "test", limit: int | None = None,
                progress: bool = True, model=None, clearance: float = CLEARANCE,
                errors: str = "estimator") -> dict:
    """Raw inference (no fitting) on a synth folder's samples of ``split`` ("test", "val" or
    "all"; a folder without a train split, made with a new ``--seed``, is evaluated whole), with
    ground-truth normals and with estimated-looking input
    (:func:`~warpgarment.synth.corrupt.estimated_normals` of the family ``errors``, seeded by the
    sample id): IoU of the
    true mask against the rendered mask of the predicted garment (with the body in front of
    it where it is), and the Chamfer distance x 10^3 between the predicted and the true deformed
    meshes. The predictions are moved ``clearance`` [m] out of the body (0: as D puts them;
    ``DeformationModel.predict``). ``failures`` counts the predictions that raised, ``failed``
    names each (sample id, input kind, error)."""
    import hashlib

    from tqdm import tqdm

    from ..isp.train import chamfer_x1e3
    from ..render import GARMENT_DEPTH_OFFSET, Camera, render
    from ..synth.corrupt import ERRORS, estimated_normals
    from ..synth.sample import read_sample
    from .data import sample_body, sample_rows

    if errors not in ERRORS:
        raise ValueError(f"--errors {errors!r}: expected one of {', '.join(ERRORS)}")

    if split not in ("test", "val", "all"):
        raise ValueError(f"--split {split!r}: expected test, val or all")
    if not (np.isfinite(clearance) and 0 <= clearance <= 0.05):
        raise ValueError(f"--clearance {clearance!r}: expected 0 to 0.05 m")
    model = model if model is not None else DeformationModel.load(category, weights)
    rows = sample_rows(Path(data), category)
    if not rows:
        raise ValueError(f"--data {data}: no {category} samples")
    has_train = any(r["split"] == "train" for r in rows)
    if has_train and split != "all":
        rows = [r for r in rows if r["split"] == split]
    rows = rows[:limit] if limit else rows
    result = {"gt": {"iou": [], "cd_x1e3": []}, "estimated": {"iou": [], "cd_x1e3": []}}
    seconds, failures = [], []
    for row in tqdm(rows, desc=f"eval-deform {category}", unit="sample", disable=not progress):
        sample = read_sample(Path(data) / row["id"])
        body = sample_body(sample)
        camera = Camera.from_dict(sample["camera"])
        seed = int(hashlib.sha256(row["id"].encode()).hexdigest()[:8], 16) + 1
        inputs = {"gt": (sample["normals"], sample["mask"]),
                  "estimated": estimated_normals(sample["normals"], sample["mask"],
                                                 np.random.default_rng(seed), errors=errors)}
        for kind, (normals, mask) in inputs.items():
            try:
                pred = model.predict(normals, mask, body, camera,
                                     clearance=clearance if clearance > 0 else None)
            except ValueError as exc:
                failures.append(f"{row['id']} ({kind}): {exc}")
                continue
            seconds.append(pred.seconds["total"])
            g = pred.garment
            r = render([(g.positions, g.faces), body], camera,
                       depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
            m, t = r.mask(0), np.asarray(sample["mask"], bool)
            result[kind]["iou"].append((m & t).sum() / max((m | t).sum(), 1))
            result[kind]["cd_x1e3"].append(chamfer_x1e3(g.positions, g.faces,
                                                        sample["positions"].astype(np.float64),
                                                        sample["faces"]))
    out = {"category": category, "count": len(rows), "split": split if has_train else "all",
           "clearance": clearance}
    if errors != "estimator":
        out["errors"] = errors
    for kind in ("gt", "estimated"):
        out[kind] = {k: (round(float(np.mean(v)), 4) if v else None)
                     for k, v in result[kind].items()}
    out["seconds_per_image"] = round(float(np.mean(seconds)), 3) if seconds else None
    out["failures"] = len(failures)
    out["failed"] = failures
    return out


def record_eval(category: str, weights, result: dict, command: str) -> None:
    """Add an eval-deform result and its command to the card beside the weights."""
    from ..io import record_card_eval

    record_card_eval(WEIGHTS_DIR, category, weights, result, command)
