"""Training and evaluating a category's ISP prior (``warpgarment train-isp`` / ``eval-isp``).

Training is an auto-decoder: the networks and one latent code per training garment are optimised
together (Adam) on the signed distance (L1), the seam labels near the outline (cross-entropy), the
rest positions on the panels (L1) and the codes' squared norm. It checkpoints every few epochs
and resumes from the checkpoint.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from ..training import plot_curves, save_checkpoint
from .data import OPEN_FRONT, SIDES, build_table, coverage_maps, labels_of, read_garments
from .model import ISPConfig, ISPNet
from .prior import SEAM_SHARE, WEIGHTS_DIR, ShapePrior, seam_errors

PROTOTYPE_RESOLUTION = 128


@dataclass(frozen=True)
class TrainSettings:
    """How a prior is trained (an auto-decoder: the networks and one latent code per garment)."""

    epochs: int = 400
    batch: int = 16
    """Garments per step."""
    sdf_points: int = 384
    """Lattice points a side and garment per step for the signed distance and the labels."""
    atlas_points: int = 192
    """Panel points a side and garment per step for the atlas (UV -> 3D)."""
    lr: float = 1e-3
    """The networks' learning rate (halved at 50, 75 and 90% of the epochs)."""
    latent_lr: float = 1e-3
    """The codes' learning rate (halved with ``lr``)."""
    latent_penalty: float = 1e-3
    """Weight of the codes' squared norm."""
    label_weight: float = 0.1
    """Weight of the seam labels' cross entropy (points within 3 cm of the outline)."""
    atlas_weight: float = 1.0
    """Weight of the atlas's distance [m] (beside the signed distance's L1, both x10)."""
    seed: int = 0
    threads: int = 2
    """torch's CPU threads."""
    checkpoint_every: int = 10
    """Epochs between the work folder's checkpoints (a run resumes from the last)."""


def train_isp(category: str, data, *, out=None, workdir=None, settings: TrainSettings = None,
              config: ISPConfig = None, resume: bool = False, progress: bool = True,
              command: str | None = None, log=print) -> dict:
    """Train a category's prior on the train split of a synth folder.

    Writes ``out`` (default: the package's ``weights/<category>.safetensors``) with its card
    (``.json`` beside it) and a training-curve PNG; checkpoints in ``workdir`` (default
    ``<data>/isp_<category>``). Returns the card.
    """
    from tqdm import tqdm

    from ..io import load_torch

    settings = settings or TrainSettings()
    config = config or ISPConfig()
    if int(settings.epochs) != settings.epochs or settings.epochs < 1:
        raise ValueError(f"--epochs {settings.epochs!r}: expected at least 1")
    if not 8 <= config.width <= 1024:
        raise ValueError(f"--width {config.width!r}: expected 8 to 1024")
    torch.set_num_threads(settings.threads)
    data = Path(data)
    out = Path(out) if out is not None else WEIGHTS_DIR / f"{category}.safetensors"
    workdir = Path(workdir) if workdir is not None else data / f"isp_{category}"
    workdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    records = read_garments(data, category, ("train",))
    if len(records) < 2:
        raise ValueError(f"--data {data}: {len(records)} train garment(s) of {category}; "
                         "need at least 2")
    for rec in records[:1]:
        for side in SIDES:
            names = sorted(p.name for p in rec.pattern.panels if p.side == side)
            if len(names) != 1 and names != sorted(OPEN_FRONT):
                raise ValueError(f"--category {category}: panels {names} on one side; the "
                                 "prior models one panel per side, or an open front's two "
                                 f"halves {sorted(OPEN_FRONT)}")
    labels = labels_of(records)
    digest = records_digest(records)
    table = _table(records, labels, workdir / "table.npz", settings.seed, resume, log, digest)
    torch.manual_seed(settings.seed)
    net = ISPNet(config, len(labels))
    latents = torch.nn.Parameter(torch.randn(len(records), config.latent) * 0.01)
    opt = torch.optim.Adam([{"params": net.parameters(), "lr": settings.lr},
                            {"params": [latents], "lr": settings.latent_lr}])
    history: list[dict] = []
    start_epoch = 0
    ckpt = workdir / "checkpoint.pt"
    if resume and ckpt.is_file():
        state = load_torch(ckpt)
        if state.get("digest") == digest and state["config"] == config.to_dict():
            net.load_state_dict(state["net"])
            latents.data.copy_(state["latents"])
            opt.load_state_dict(state["opt"])
            history, start_epoch = state["history"], state["epoch"]
            log(f"resumed at epoch {start_epoch}")
    tensors = {k: torch.from_numpy(np.asarray(getattr(table, k))) for k in
               ("sdf_uv", "sdf", "label", "atlas_uv", "atlas_xyz")}
    gen = torch.Generator().manual_seed(settings.seed + start_epoch)
    G = len(records)
    bar = tqdm(total=settings.epochs, initial=start_epoch, desc=f"train-isp {category}",
               unit="epoch", disable=not progress)
    for epoch in range(start_epoch, settings.epochs):
        _set_lr(opt, settings, epoch)
        order = torch.randperm(G, generator=gen)
        sums = np.zeros(4)
        for batch in torch.split(order, settings.batch):
            losses = _step(net, latents, tensors, batch, settings, gen)
            opt.zero_grad()
            losses["total"].backward()
            opt.step()
            sums += np.array([float(torch.as_tensor(losses[k]).detach())
                              for k in ("sdf", "label", "atlas", "total")]) * len(batch)
        sums /= G
        history.append({"epoch": epoch + 1, "sdf": sums[0], "label": sums[1], "atlas": sums[2],
                        "total": sums[3]})
        bar.update(1)
        bar.set_postfix(sdf_mm=f"{sums[0] * 1e3:.2f}", atlas_mm=f"{sums[2] * 1e3:.2f}")
        if (epoch + 1) % settings.checkpoint_every == 0 or epoch + 1 == settings.epochs:
            _save_checkpoint(ckpt, net, latents, opt, history, epoch + 1, table, config, digest)
    bar.close()
    seconds = time.perf_counter() - t0
    proto, count = coverage_maps(records, table.domain, PROTOTYPE_RESOLUTION)
    prior = ShapePrior(category, net, latents.detach(), labels, table.domain, proto, count)
    out.parent.mkdir(parents=True, exist_ok=True)
    prior.save(out)
    curve = out.with_name(f"{category}_training.png")
    plot_history(history, curve, f"ISP {category}")
    return _write_card(out, {
        "category": category, "weights": out.name,
        "training_command": command,
        "data": str(data), "train_garments": len(records),
        "train_ids_first_last": [records[0].id, records[-1].id],
        "config": config.to_dict(), "settings": asdict(settings),
        "labels": list(labels), "domain": table.domain.tolist(),
        "final_losses": history[-1] if history else None,
        "training_seconds_this_run": round(seconds, 1),
        "epochs": settings.epochs, "curve": curve.name,
        "data_command": data_command(data, category),
        "data_revision": data_revision(data, category),
    })


def _table(records, labels, path: Path, seed: int, resume: bool, log, digest: str):
    """The training table of ``records``: the one saved at ``path`` when resuming the same
    garments (``digest``, their :func:`records_digest`: a folder whose samples were made again
    gets a new table), else sampled afresh and saved there."""
    from .data import Table

    if resume and path.is_file():
        with np.load(path) as t:
            if "digest" in t.files and str(t["digest"]) == digest:
                return Table(tuple(str(i) for i in t["ids"]), labels, t["sdf_uv"], t["sdf"],
                             t["label"], t["atlas_uv"], t["atlas_xyz"], t["domain"])
    log(f"sampling {len(records)} garments ...")
    table = build_table(records, labels, seed=seed)
    np.savez(path, ids=np.array(table.ids), sdf_uv=table.sdf_uv, sdf=table.sdf,
             label=table.label, atlas_uv=table.atlas_uv, atlas_xyz=table.atlas_xyz,
             domain=table.domain, digest=np.array(digest))
    return table


def records_digest(records) -> str:
    """A SHA-256 of the records' ids, patterns (outlines and labels) and rest meshes."""
    import hashlib

    h = hashlib.sha256()
    for r in records:
        h.update(r.id.encode())
        for p in r.pattern.panels:
            h.update(f"{p.name}|{p.side}|{'|'.join(p.labels)}".encode())
            h.update(np.ascontiguousarray(p.outline, np.float64).tobytes())
        for a in (r.rest_positions, r.faces, r.face_uv, r.panel_ids):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _write_card(out: Path, card: dict) -> dict:
    """Write the weights' card beside ``out``, keeping what an earlier run (or eval-isp)
    recorded (its ``data_commands``, ``eval``); returns it."""
    from ..io import write_json

    prev = out.with_suffix(".json")
    if prev.is_file():
        old = json.loads(prev.read_text())
        for key in ("data_commands", "eval"):
            if key in old:
                card.setdefault(key, old[key])
    write_json(prev, card)
    return card


def _set_lr(opt, settings: TrainSettings, epoch: int) -> None:
    """Halve the learning rates at 50%, 75% and 90% of the epochs."""
    f = 0.5 ** sum(epoch >= settings.epochs * q for q in (0.5, 0.75, 0.9))
    opt.param_groups[0]["lr"] = settings.lr * f
    opt.param_groups[1]["lr"] = settings.latent_lr * f


def _step(net, latents, t, batch, s: TrainSettings, gen) -> dict:
    B = len(batch)
    z = latents[batch]
    sdf_loss = label_loss = atlas_loss = 0.0
    for side in range(len(SIDES)):
        q = torch.randint(t["sdf_uv"].shape[2], (B, s.sdf_points), generator=gen)
        uv = torch.gather(t["sdf_uv"][batch, side], 1, q[..., None].expand(-1, -1, 2))
        true = torch.gather(t["sdf"][batch, side], 1, q)
        lab = torch.gather(t["label"][batch, side], 1, q)
        pred, logits = net.pattern[side](uv, z)
        sdf_loss = sdf_loss + (pred - true.clamp(-0.1, 0.1)).abs().mean()
        near = true.abs() < 0.03
        if near.any():
            label_loss = label_loss + torch.nn.functional.cross_entropy(logits[near], lab[near])
        qa = torch.randint(t["atlas_uv"].shape[2], (B, s.atlas_points), generator=gen)
        auv = torch.gather(t["atlas_uv"][batch, side], 1, qa[..., None].expand(-1, -1, 2))
        axyz = torch.gather(t["atlas_xyz"][batch, side], 1, qa[..., None].expand(-1, -1, 3))
        atlas_loss = atlas_loss + (net.atlas[side](auv, z) - axyz).norm(dim=-1).mean()
    sdf_loss, label_loss, atlas_loss = sdf_loss / 2, label_loss / 2, atlas_loss / 2
    total = 10 * sdf_loss + s.label_weight * label_loss + 10 * s.atlas_weight * atlas_loss + \
        s.latent_penalty * (z * z).sum(1).mean()
    return {"sdf": sdf_loss, "label": label_loss, "atlas": atlas_loss, "total": total}


def _save_checkpoint(path, net, latents, opt, history, epoch, table, config, digest) -> None:
    save_checkpoint(path, {"net": net.state_dict(), "latents": latents.detach(),
                           "opt": opt.state_dict(), "history": history, "epoch": epoch,
                           "ids": list(table.ids), "config": config.to_dict(),
                           "digest": digest})


def plot_history(history: list[dict], path: Path, title: str) -> None:
    """Signed distance, rest position and seam label losses per epoch."""
    plot_curves(path, title, [h["epoch"] for h in history], {
        "signed distance L1 [mm]": [h["sdf"] * 1e3 for h in history],
        "rest position L1 [mm]": [h["atlas"] * 1e3 for h in history],
        "seam label CE": [max(h["label"], 1e-6) for h in history],
    })


# -- evaluation --------------------------------------------------------------------------------

EVAL_RESOLUTION = 256
CD_POINTS = 10_000


def chamfer_x1e3(a_vertices, a_faces, b_vertices, b_faces, points: int = CD_POINTS,
                 seed: int = 0) -> float:
    """The paper's Chamfer distance x 10^3: ``points`` samples uniform on each surface, the mean
    squared distance to the nearest sample of the other set, both directions summed [m^2]."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    pa = _sample_surface(a_vertices, a_faces, points, rng)
    pb = _sample_surface(b_vertices, b_faces, points, rng)
    da, _ = cKDTree(pb).query(pa)
    db, _ = cKDTree(pa).query(pb)
    return float(((da ** 2).mean() + (db ** 2).mean()) * 1e3)


def _sample_surface(v, f, n, rng):
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    pick = rng.choice(len(f), size=n, p=area / area.sum())
    r = rng.random((n, 2))
    flip = r.sum(1) > 1
    r[flip] = 1 - r[flip]
    t = tri[pick]
    return t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])


def eval_isp(category: str, data, *, weights=None, limit: int | None = None, split: str = "test",
             progress: bool = True) -> dict:
    """Panel IoU and rest Chamfer of the prior on a synth folder's garments of ``split`` ("test",
    "val", or "all": every garment, for a folder made with a new ``--seed``, whose garments the
    prior never saw; a folder without a train split is evaluated whole): for each garment,
    ``fit_latent`` on its true occupancy, then IoU of the predicted against the true panels on a
    256 x 256 lattice and the Chamfer distance between the sewn rest mesh and the true one;
    over every true seam of every garment, ``seam_error``, the mean of its length's absolute
    relative error in the predicted pattern (:func:`~.prior.seam_errors`), and
    ``short_seams``, the share under :data:`~.prior.SEAM_SHARE` of the true length (a
    prediction's open shoulder line)."""
    if split not in ("test", "val", "all"):
        raise ValueError(f"--split {split!r}: expected test, val or all")
    from tqdm import tqdm

    from .data import occupancy, side_panels

    t0 = time.perf_counter()
    prior = ShapePrior.load(category, weights)
    everything = read_garments(data, category, None)
    if not everything:
        raise ValueError(f"--data {data}: no {category} garments")
    has_train = any(r.split == "train" for r in everything)
    records = [r for r in everything if r.split == split] if has_train and split != "all" \
        else everything
    records = records[:limit] if limit else records
    grid = prior.lattice(EVAL_RESOLUTION)
    ious, cds, failures, seams = [], [], [], []
    for rec in tqdm(records, desc=f"eval-isp {category}", unit="garment", disable=not progress):
        truth = [occupancy(side_panels(rec.pattern, side), grid) for side in SIDES]
        z = prior.fit_latent(truth[0], truth[1])
        pred = prior.panels(z, EVAL_RESOLUTION).occupancy
        inter = sum((p & t).sum() for p, t in zip(pred, truth))
        union = sum((p | t).sum() for p, t in zip(pred, truth))
        ious.append(inter / max(union, 1))
        try:
            g = prior.mesh(z)
            cds.append(chamfer_x1e3(g.rest_positions, g.faces, rec.rest_positions, rec.faces))
            pattern = g.pattern
        except ValueError as exc:
            failures.append(f"{rec.id}: {exc}")
            try:
                pattern = prior.pattern(z)
            except ValueError:
                pattern = None
        seams += seam_errors(pattern, rec.pattern).values()
    return {"category": category, "count": len(records),
            "split": split if has_train else "all",
            "panel_iou": round(float(np.mean(ious)), 4) if ious else None,
            "rest_cd_x1e3": round(float(np.mean(cds)), 4) if cds else None,
            "seam_error": round(float(np.mean(np.abs(seams))), 4) if seams else None,
            "short_seams": round(float(np.mean(np.asarray(seams) < SEAM_SHARE - 1)), 4)
            if seams else None,
            "mesh_failures": len(failures), "failed": failures,
            "seconds": round(time.perf_counter() - t0, 1)}


def record_eval(category: str, weights, result: dict, command: str) -> None:
    """Add an eval-isp result and its command to the card beside the weights."""
    from ..io import record_card_eval

    record_card_eval(WEIGHTS_DIR, category, weights, result, command)


def data_command(data, category: str) -> str:
    """The ``warpgarment synth`` command(s) that made a folder's garments of a category: as the
    folder's ``synth.json`` records them, else read back from its manifest (run seed, garment
    count, samples per garment)."""
    from ..synth import read_manifest, read_runs

    runs = read_runs(data, category)
    if runs:
        return " && ".join(r["command"] for r in runs)

    rows = [r for r in read_manifest(Path(data)).values() if r.get("category") == category]
    kept = [r for r in rows if "rejected" not in r]
    if not kept:
        return ""
    seeds = sorted({r["body_seed"][0] for r in kept})
    count = max(r["body_seed"][1] for r in kept) + 1
    per = max(int(r["id"].rsplit("_", 1)[1]) for r in kept) + 1
    return (f"warpgarment synth --category {category} --count {count} --seed "
            f"{','.join(map(str, seeds))} --samples-per-garment {per} --out {data}")


def data_revision(data, category: str) -> str | None:
    """The code revision(s) the folder's ``synth.json`` records for the category's runs, those
    of the runs they resumed included (None when it records none)."""
    from ..synth import read_runs

    revisions = sorted({rev for r in read_runs(data, category)
                        for rev in [r.get("revision"), *r.get("earlier_revisions", [])] if rev})
    return " ".join(revisions) or None
