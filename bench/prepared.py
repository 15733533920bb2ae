"""``fit --prepared`` end to end on factory garments rendered into the prepared-photo layout: the
registration's fit to the given body, and the IoU / CD x 10^3 of the fitted (``garment.ply``)
and the settled (``settled.ply``) garment against the true garment.

    python bench/prepared.py [--category skirt] [--seed 1] [--count 3] [--torch-file]
                             [--out out/prepared] [--threads 2]

Each garment is an unseen one made by the factory (``--seed``, not the training data's 0), one
deformed state, rendered at 512 px into the layout (``tests/test_prepared.py``'s fixture: the
sample's Anny body as the body PLY, its normals through ``corrupt_normals`` on the garment,
the garment label, a shaded picture as the photo); ``--torch-file`` adds the 4DHumans-style
file (joints and surface registration; without it, the surface alone). One JSON line per
garment, then the means.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
from pathlib import Path

import common  # noqa: F401  (kernel cache; tests/ on the path)
import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--category", default="skirt")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=3)
    ap.add_argument("--torch-file", action="store_true")
    ap.add_argument("--out", default="out/prepared")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    import cv2
    from test_prepared import _root, prepared_scene

    from warpgarment.cli import main as cli
    from warpgarment.deform.data import sample_body, sample_rows
    from warpgarment.fit.observation import read_observation
    from warpgarment.fit.run import metrics
    from warpgarment.render import encode_normals
    from warpgarment.synth import SynthConfig, synthesize
    from warpgarment.synth.corrupt import corrupt_normals
    from warpgarment.synth.sample import read_sample

    out = Path(args.out)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        synthesize(SynthConfig(category=args.category, count=args.count, seed=args.seed,
                               samples_per_garment=1), data, quiet=True)
        for row in sample_rows(data, args.category):
            s = read_sample(data / row["id"])
            body = sample_body(s)
            photos = Path(tmp) / row["id"] / "photos"
            prepared_scene(photos, s, body, category=args.category, name=row["id"],
                           torch_file=args.torch_file)
            # the estimator's errors, as the factory imitates them, on the garment's normals
            path = photos / f"{row['id']}_normal_align.png"
            rgb = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
            n = rgb.astype(np.float32) / 255.0 * 2.0 - 1.0
            label = cv2.imread(str(photos / f"{row['id']}_seg_align.png"))[..., 2] > 0
            rng = np.random.default_rng(int(hashlib.sha256(row["id"].encode()).hexdigest()[:8],
                                            16))
            n = np.where(label[..., None], n / np.linalg.norm(n, axis=-1, keepdims=True), 0.0)
            noisy, _ = corrupt_normals(n, label, rng, boundary=False)
            rgb[label] = encode_normals(noisy, label)[label]
            cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            fit_dir = out / row["id"]
            code = cli(["fit", "--prepared", str(photos), "--category", args.category,
                        "--out", str(fit_dir), "--quiet"])
            if code != 0:
                print(json.dumps({"id": row["id"], "error": code}), flush=True)
                continue
            report = json.loads((fit_dir / "fit.json").read_text())
            obs = read_observation(*(fit_dir / "inputs" / f for f in
                                     ("normal.png", "mask.png", "body.json")))
            # the truth in the prepared frame: root-centred metres
            truth_x = np.asarray(s["positions"], np.float64) - _root(body)
            from warpgarment.render import render

            r = render([(truth_x, s["faces"]), (body.vertices - _root(body), body.faces)],
                       obs.camera, depth_offsets=(0.01, 0.0))
            truth = {"positions": truth_x, "faces": s["faces"], "mask": r.mask(0)}
            got = {"id": row["id"], **{k: v for k, v in report["prepared"].items()
                                       if k.startswith("anny_")}}
            for state, stage in (("fitted", "vertex"), ("settled", "settle")):
                import trimesh

                mesh = trimesh.load(fit_dir / report["states"][state]["file"], process=False)
                mt = metrics(obs, np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces),
                             truth)
                got[state] = [round(mt["iou_true_mask"], 4), round(mt["cd_x1e3"], 4),
                              round(report["stages"][stage]["iou"], 4)]
            got["seconds"] = report["seconds"]["total"]
            rows.append(got)
            print(json.dumps(got), flush=True)
    if rows:
        mean = {k: round(float(np.mean([r[k] for r in rows])), 2) for k in rows[0]
                if k.startswith("anny_")}
        for state in ("fitted", "settled"):
            mean[state] = [round(float(np.mean([r[state][i] for r in rows])), 4)
                           for i in range(3)]
        print(json.dumps({"category": args.category, "seed": args.seed, "count": len(rows),
                          "torch_file": args.torch_file,
                          "columns": "[IoU vs true garment, CD x 10^3, IoU vs label]",
                          **mean}))


if __name__ == "__main__":
    main()
