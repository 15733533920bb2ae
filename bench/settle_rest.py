"""How the fitter refines the pattern before settling, measured on unseen samples (docs/FIT.md):
each sample is fitted once (both stages), then settled from the same state on ISP's pattern as
it is (``pattern``), on it shortened to the fit's median stretch (``rescale``), on it
re-flattened from the fit (``flatten``) and re-flattened with up to two strain corrections
(``corrected``, the fitter's default: :func:`warpgarment.fit.settle.settle_fitted`, each
correction kept while it raises the IoU with the input mask; ``correctedN``: up to N); for each:
CD x 10^3 / IoU / deepest vertex inside the body [mm] after settling, its frames, how far 10
frames of the simulator with the body held still then move it [mm], seconds, corrections kept.
Mode ``hemA`` is ``corrected`` on a pattern flattened with
:func:`rest_modes.hem_prestress` of amount ``A`` (more cloth along the hem); the
summary adds ``corrected|hemA``, what ``rest_modes.settle_with(hem_cloth=(0, A))`` keeps of
the two (one at rest over one not, else the lower mask score) and how many took the hem. Mode
``curved`` is ``corrected`` with the bending's rest angles taken from the fitted state instead
of 0 (the fit's folds as the simulator's rest; not the fitter's: a stage would have to carry
them for ``simulate``). Mode ``criteria`` settles with 0, 1 and 2 corrections and reports which each
way of choosing among them would keep (the mean distance from the fit, the image loss, the IoU
with the input mask, and the true CD as an oracle). Each row adds the kept state's score,
whether it came to rest and the faces its settling kept at their pattern shapes (the fallback for
crushed triangles; 0: none), and how many faces the fit crushed (``collapsed_faces``).

    python bench/settle_rest.py --data DIR ID [ID ...] [--threads 2] [--category shirt]
        [--set stage_b.weights.crush=10] [--crush-stretch 0.5] [--cache DIR] [--diagnose]
        [--weights D --isp P]

``--diagnose`` adds to every settled mode where the settling moved the garment (docs/FIT.md,
"Why a settled skirt's flare falls", "Cloth drawn onto the body"): per fifth of the fit's
vertices by height, bottom to top, their mean move down and away from the garment's vertical
axis [mm] (``drift_mm``: [dy, dr]; dr < 0 toward the axis) and the median and 10th percentile of
the cloth's stretch along the horizontal tangent from the fit to the settled state (``hoop``);
and the fraction of vertices within 5 mm of the body of the true garment, the fit and the
settled garment (``near_body``).

``--set NAME=VALUE`` sets one of the fitter's settings over the category's (as ``warpgarment
eval --set`` does); ``--crush-stretch`` where the ``crush`` term starts
(``fit.energies.CRUSH_STRETCH``).

``DIR`` holds the factory's samples (``warpgarment synth --category shirt --count 10 --seed 1
--samples-per-garment 1 --out DIR`` makes the ones of ``warpgarment eval``). Estimated normals on
the true mask, as ``warpgarment eval`` uses them. One JSON line per sample; a summary line last.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import common  # the kernel cache too
import numpy as np
import torch


def main() -> None:
    p = common.samples_parser(__doc__)
    p.add_argument("--modes", default="pattern,rescale,flatten,corrected")
    p.add_argument("--cache", default=None,
                   help="folder for each sample's fitted state (ID.npz): a later run with the "
                        "same folder settles them again without fitting")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set one of the fitter's settings (e.g. stage_b.weights.crush=10)")
    p.add_argument("--crush-stretch", type=float, default=None,
                   help="where the crush term starts (default: energies.CRUSH_STRETCH, 0.5)")
    p.add_argument("--diagnose", action="store_true",
                   help="add where settling moved each garment (drift_mm, hoop, near_body)")
    p.add_argument("--weights", default=None, help="a D instead of the shipped one")
    p.add_argument("--isp", default=None, help="the prior that D was trained with")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    if args.crush_stretch is not None:
        import warpgarment.fit.energies as energies

        energies.CRUSH_STRETCH = args.crush_stretch

    from rest_modes import settle_with

    import sim
    from warpgarment.fit import FitSettings, fit, parse_overrides
    from warpgarment.fit.flatten import collapsed_faces
    from warpgarment.fit.run import load_model, metrics
    from warpgarment.fit.settings import STRAIN_CORRECTIONS
    from warpgarment.fit.settle import mask_score

    settings = FitSettings.for_category(args.category, {**parse_overrides(args.set),
                                                        "settle.frames": 0})
    model = load_model(args.category, args.weights, args.isp)
    modes = args.modes.split(",")
    rows = []
    for sid in args.ids:
        s, obs, truth = common.observed_sample(args.data, sid)
        cached = Path(args.cache) / f"{sid}.npz" if args.cache else None
        if cached is not None and cached.is_file():
            # the prediction is deterministic: its garment (ISP's pattern) is made again
            garment = model.predict(obs.normal_map, obs.mask, obs.body, obs.camera).garment
            x = np.load(cached)["x"]
        else:
            r = fit(obs, model, settings, progress=False)
            garment, x = r.garment, r.stages["vertex"].positions
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                np.savez(cached, x=x)
        faces = garment.faces
        mt = metrics(obs, x, faces, truth)
        row = {"id": sid, "both": [round(mt["cd_x1e3"], 3), round(mt["iou_true_mask"], 3),
                                   round(mt["max_penetration_m"] * 1e3, 1)],
               "collapsed_faces": int(collapsed_faces(garment, x, ring=False).sum())}
        for mode in modes:
            if mode == "criteria":
                row[mode] = criteria(garment, x, obs, truth)
                continue
            t = time.perf_counter()
            rest, corrections, hem = (mode, 0, (0.0,))
            if mode.startswith("hem"):  # hemA: corrected, on a pattern with hem_prestress A
                rest, corrections, hem = "flatten", STRAIN_CORRECTIONS, (float(mode[3:]),)
            elif mode in ("corrected", "curved"):
                rest, corrections = "flatten", STRAIN_CORRECTIONS
            elif mode.startswith("corrected"):  # correctedN: up to N corrections
                rest, corrections = "flatten", int(mode[len("corrected"):])
            with curved_rest(x if mode == "curved" else None):
                g, settled, st = settle_with(garment, x, obs.body, rest=rest,
                                             corrections=corrections,
                                             score=mask_score(obs, faces), hem_cloth=hem)
                cloth = g.cloth()
            mt = metrics(obs, settled, faces, truth)
            still = sim.Simulator(cloth, settled, obs.body.collider(query_radius=0.05),
                                  dt=1.0 / 30.0)
            for _ in range(10):
                still.step()
            row[mode] = [round(mt["cd_x1e3"], 3), round(mt["iou_true_mask"], 3),
                         round(mt["max_penetration_m"] * 1e3, 1), st["frames"],
                         round(float(np.linalg.norm(still.x.numpy() - settled, axis=1).max())
                               * 1e3, 2), round(time.perf_counter() - t, 1), st["corrections"],
                         round(st["score"], 5), st["at_rest"], st["kept_faces"]]
            if args.diagnose:
                row[f"{mode}_diagnose"] = diagnose(faces, x, settled, obs.body, s["positions"])
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(json.dumps(summarise(rows, modes)), flush=True)


def summarise(rows: list, modes: list) -> dict:
    """The means over the samples of each mode's figures."""
    summary = {"count": len(rows), "columns": "cd_x1e3, iou, (frames, still10_mm)"}
    if "criteria" in modes:
        summary["criteria"] = {name: [round(float(np.mean([r["criteria"][name][k] for r in rows])),
                                            4) for k in (1, 2)] + [[r["criteria"][name][0]
                                                                    for r in rows]]
                               for name in rows[0]["criteria"]}
        modes = [m for m in modes if m != "criteria"]
    for mode in ["both"] + modes:
        summary[mode] = [round(float(np.mean([r[mode][k] for r in rows])), 4) for k in (0, 1)]
        if mode != "both":
            summary[mode] += [round(float(np.mean([r[mode][k] for r in rows])), 1)
                              for k in (3, 4)]
    for mode in modes:
        if mode.startswith("hem") and "corrected" in modes:
            # what settle_with(hem_cloth=(0, A)) keeps: one at rest over one not, else the
            # lower score
            picked = [r[mode] if (r[mode][8] and not r["corrected"][8]) or (
                r[mode][8] == r["corrected"][8] and r[mode][7] < r["corrected"][7])
                else r["corrected"] for r in rows]
            summary[f"corrected|{mode}"] = [round(float(np.mean([p[k] for p in picked])), 4)
                                            for k in (0, 1)] + [
                sum(p is r[mode] for p, r in zip(picked, rows))]
    return summary


def diagnose(faces, x, settled, body, truth, bands: int = 5) -> dict:
    """Where settling moved a fitted garment ``x`` (V, 3) [m] to ``settled``: per band of the
    fit's vertices by height (bottom first), the mean move [dy, dr] [mm] (dr: the change of the
    horizontal distance to the vertical axis through the fit's mean, < 0 inward) and the median
    and 10th percentile of each face's stretch along its horizontal tangent (the hoop
    direction; faces whose normal is within 17 degrees of vertical are left out); and the
    fraction of vertices within 5 mm of ``body`` of ``truth``, the fit and the settled state."""
    faces = np.asarray(faces)
    x, settled = np.asarray(x, np.float64), np.asarray(settled, np.float64)
    cuts = np.quantile(x[:, 1], np.linspace(0.0, 1.0, bands + 1))
    cuts[-1] += 1e-9
    axis = x[:, [0, 2]].mean(0)
    radius = [np.linalg.norm(p[:, [0, 2]] - axis, axis=1) for p in (x, settled)]
    band = np.clip(np.searchsorted(cuts, x[:, 1], side="right") - 1, 0, bands - 1)
    # hoop stretch: the horizontal tangent t of each fitted face as a e1 + b e2, mapped by the
    # settled face's edges
    p, q = x[faces], settled[faces]
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], 2)  # (F, 3, 2)
    normal = np.cross(e[..., 0], e[..., 1])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    t = np.cross(np.array([0.0, 1.0, 0.0]), normal)
    tn = np.linalg.norm(t, axis=1)
    ok = tn > 0.3
    t /= np.maximum(tn, 1e-12)[:, None]
    gram = np.einsum("fki,fkj->fij", e, e) + 1e-18 * np.eye(2)
    ab = np.linalg.solve(gram, np.einsum("fki,fk->fi", e, t)[..., None])[..., 0]
    f = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], 2)
    hoop = np.linalg.norm(np.einsum("fij,fj->fi", f, ab), axis=1)
    face_band = np.clip(np.searchsorted(cuts, p[:, :, 1].mean(1), side="right") - 1, 0,
                        bands - 1)
    drift, stretch = [], []
    for b in range(bands):
        sel = band == b
        drift.append([round(float((settled[sel, 1] - x[sel, 1]).mean() * 1e3), 1),
                      round(float((radius[1][sel] - radius[0][sel]).mean() * 1e3), 1)])
        h = hoop[ok & (face_band == b)]
        stretch.append([round(float(np.median(h)), 3), round(float(np.percentile(h, 10)), 3)]
                       if len(h) else None)
    collider = body.collider(query_radius=0.2)
    near = [round(float((np.asarray(collider.signed_distance(np.asarray(v, np.float64))) <
                         0.005).mean()), 3) for v in (truth, x, settled)]
    return {"drift_mm": drift, "hoop": stretch, "near_body": near}


@contextlib.contextmanager
def curved_rest(x):
    """While active (``x`` not None), every garment's cloth takes its hinges' rest angles from
    the state ``x`` (V, 3) instead of 0."""
    import dataclasses

    from sim.cloth import dihedral_angles
    from warpgarment.garment import Garment

    if x is None:
        yield
        return
    flat = Garment.cloth

    def cloth(self, material=None):
        c = flat(self, material)
        angle = dihedral_angles(np.asarray(x, np.float64), c.hinges.numpy())
        return dataclasses.replace(c, hinge_rest_angle=torch.from_numpy(angle))

    Garment.cloth = cloth
    try:
        yield
    finally:
        Garment.cloth = flat


def criteria(garment, x, obs, truth) -> dict:
    """Settle with 0, 1 and 2 strain corrections (none skipped) and say which each criterion of
    keeping a correction would keep: name -> (corrections, CD x 10^3, IoU). A correction is kept
    while the criterion falls and the settling comes to rest where the one before did."""
    from rest_modes import image_score

    from warpgarment.fit.flatten import carried_strain, flatten_pattern
    from warpgarment.fit.run import metrics
    from warpgarment.fit.settle import mask_score, settle

    scores = {"mean_distance": lambda s: float(np.linalg.norm(s - x, axis=1).mean()),
              "image_loss": image_score(obs, garment.faces),
              "mask_iou": mask_score(obs, garment.faces)}
    g, _ = flatten_pattern(garment, x)
    pre, states = None, []
    for c in range(3):
        settled, st = settle(g, x, obs.body)
        mt = metrics(obs, settled, garment.faces, truth)
        states.append({"cd": mt["cd_x1e3"], "iou": mt["iou_true_mask"], "at_rest": st["at_rest"],
                       **{k: f(settled) for k, f in scores.items()}})
        step = carried_strain(g, x, settled, power=-1.0)
        pre = step if pre is None else step @ pre
        pre = 0.5 * (pre + np.swapaxes(pre, 1, 2))
        g, _ = flatten_pattern(garment, x, prestress=pre)
    out = {}
    for name in list(scores) + ["truth_cd"]:
        key = "cd" if name == "truth_cd" else name
        kept = 0
        for c in (1, 2):
            if states[c][key] >= states[kept][key] or (states[0]["at_rest"] and
                                                       not states[c]["at_rest"]):
                break
            kept = c
        out[name] = [kept, round(states[kept]["cd"], 4), round(states[kept]["iou"], 4)]
    return out


if __name__ == "__main__":
    main()
