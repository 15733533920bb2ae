"""Benchmark: the renderer at 256 x 256 on the Anny body (28k faces) wearing a 10,000-face garment.

    python bench/render.py [--size 256] [--repeats 15]

Goals (issue 9): ``visible_faces`` (the fitter's per-iteration visibility set) at most 30 ms; the
full render set (normals + masks of garment and body, and both body maps) at most 0.3 s. Both
ways of finding the front two layers are timed in the same run: the Warp triangle rasteriser
(what the package uses) and one ray per pixel against a Warp BVH (built each call, as the body and
garment move every iteration). Warp runs a CPU launch on one thread; numpy and torch use one.
"""

import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))


def main(*, size: int = 256, repeats: int = 15) -> dict:
    import numpy as np
    import torch

    from common import median_time, tube
    from warpgarment.body import body_model
    from warpgarment.render import Camera, body_maps, raycast, render, visible_faces

    torch.set_num_threads(1)
    body = body_model("anny").body()
    # a 10,000-face tube skirt around the hips, wrinkled
    from warpgarment.body.measure import measure

    m = measure(body)
    hips = body.vertices[(body.vertices[:, 1] > m.crotch_y) & (body.vertices[:, 1] < m.waist_y)]
    radius = float(np.linalg.norm(hips[:, [0, 2]] - hips[:, [0, 2]].mean(0), axis=1).max()) + 0.03
    gv, gf = tube(100, 50, radius, m.waist_y - m.knee_y, y0=m.knee_y)
    gv[:, [0, 2]] += hips[:, [0, 2]].mean(0)
    theta = np.arctan2(gv[:, 0], gv[:, 2])
    gv[:, [0, 2]] *= (1 + 0.03 * np.sin(11 * theta))[:, None]
    camera = Camera.framing(body.vertices, size=size)

    def visibility_raycast():
        verts = np.concatenate([gv, body.vertices])
        faces = np.concatenate([gf, body.faces + len(gv)])
        o, d = camera.rays()
        frags = raycast(verts, faces, o, d, layers=2)
        seen = np.unique(frags.face[frags.face >= 0])
        return seen[seen < len(gf)]

    vis = visible_faces((gv, gf), body, camera)
    vis_rc = np.zeros(len(gf), bool)
    vis_rc[visibility_raycast()] = True
    agree = float((vis == vis_rc).mean())
    t_vis = median_time(lambda: visible_faces((gv, gf), body, camera), repeats=repeats)
    t_vis_rc = median_time(visibility_raycast, repeats=repeats)

    def full_set():
        r = render([(gv, gf), body], camera)
        return r.normals, r.masks, body_maps(body, camera)

    t_full = median_time(full_set, repeats=repeats)
    t_body = median_time(lambda: body_maps(body, camera), repeats=repeats)
    out = {"size": size, "garment_faces": int(len(gf)), "body_faces": int(len(body.faces)),
           "visible_faces_raster_ms": t_vis * 1e3, "visible_faces_raycast_ms": t_vis_rc * 1e3,
           "raster_speedup_over_raycast": t_vis_rc / t_vis,
           "visible_sets_agree_fraction": agree, "visible_count": int(vis.sum()),
           "full_render_set_s": t_full, "body_maps_s": t_body}
    print(json.dumps(out, indent=2))
    print(f"visible_faces: rasteriser {t_vis * 1e3:.1f} ms, ray casting {t_vis_rc * 1e3:.1f} ms "
          f"(x{t_vis_rc / t_vis:.1f}); the two sets agree on {agree * 100:.2f}% of faces "
          f"(goal <= 30 ms)")
    print(f"normals + masks + both body maps: {t_full:.3f} s (goal <= 0.3 s); body maps alone "
          f"{t_body:.3f} s")
    return out


if __name__ == "__main__":
    from common import timing_parser

    ap = timing_parser(__doc__)
    ap.add_argument("--size", type=int, default=256)
    main(**vars(ap.parse_args()))
