"""D's sizes against this CPU's budgets: for three sizes, the parameter count and half-precision
weight size, one image's encoding, D over the 2 x 64 x 64 UV lattice, one fine-tuning iteration of
the point MLP alone on a garment's points (the fitter's stage A: forward and backward, cached
features), and one training step per sample. Untrained weights: the times do not depend on them.

    python bench/deform.py [--threads 2]

The issue's budgets: inference on one image at most 2 s (whole ``predict``, measured by
``eval-deform``), one stage-A iteration of the MLP at most 0.1 s.
"""

from __future__ import annotations

import argparse

import common  # noqa: F401  (kernel cache)
import numpy as np
import torch

SIZES = {
    "small": dict(normal_encoder="convnext_zepto_rms", body_encoder="convnext_zepto_rms",
                  width=128, feature=64, embed=32),
    "default": dict(),
    "large": dict(normal_encoder="convnext_femto", body_encoder="convnext_atto", width=384,
                  feature=192, embed=96),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--points", type=int, default=1600,
                    help="garment points for the stage-A iteration (a ~800-vertex garment "
                         "has about 1,600 vertex-side points)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from common import median_time

    from warpgarment.deform import DeformConfig, DeformNet
    from warpgarment.deform.data import CHANNELS

    rng = np.random.default_rng(0)
    print(f"| size | encoders (normal / body) | MLP width | parameters | fp16 weights | encode 1 "
          f"image | lattice 2x64^2 | stage-A iteration ({args.points} pts) | training step "
          "per sample |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, kw in SIZES.items():
        torch.manual_seed(0)
        cfg = DeformConfig(**kw)
        net = DeformNet(cfg)
        params = sum(p.numel() for p in net.parameters())
        res = cfg.image_size
        img = torch.from_numpy(rng.normal(size=(1, CHANNELS, res, res)).astype(np.float32))

        def points(q, b=1):
            uvs = torch.cat([torch.rand(b, q, 2) - 0.5, torch.ones(b, q, 1)], -1)
            return (uvs, torch.randn(b, q, 3) * 0.3, torch.rand(b, q, 2) * 2 - 1,
                    torch.rand(b, q, 2) * 2 - 1)

        with torch.no_grad():
            t_enc = median_time(lambda: net.encode(img), repeats=5)
            pyr = net.encode(img)
            lat = points(2 * 64 * 64)
            t_lat = median_time(lambda: net.head(net.point_features(pyr, lat[2], lat[3]),
                                                 lat[0], lat[1]), repeats=5)
            g = points(args.points)
            feats = net.point_features(pyr, g[2], g[3])
        opt = torch.optim.Adam(net.head.parameters(), lr=1e-4)

        def stage_a():
            logit, disp = net.head(feats, g[0], g[1])
            opt.zero_grad()
            (disp.square().sum() + logit.mean()).backward()
            opt.step()

        t_a = median_time(stage_a, repeats=10)
        b = 8
        imgs = torch.from_numpy(rng.normal(size=(b, CHANNELS, res, res)).astype(np.float32))
        tr = points(768, b)
        topt = torch.optim.Adam(net.parameters(), lr=1e-4)

        def train_step():
            logit, pos = net(imgs, *tr)
            topt.zero_grad()
            (pos.square().mean() + logit.mean()).backward()
            topt.step()

        t_tr = median_time(train_step, repeats=3, warmup=1) / b
        print(f"| {name} | {cfg.normal_encoder} / {cfg.body_encoder} | {cfg.width} | "
              f"{params / 1e6:.2f} M | {params * 2 / 1e6:.1f} MB | {t_enc * 1e3:.0f} ms | "
              f"{t_lat * 1e3:.0f} ms | {t_a * 1e3:.1f} ms | {t_tr * 1e3:.0f} ms |")


if __name__ == "__main__":
    main()
