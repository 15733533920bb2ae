"""The skinning field on the walk's widest stride: a knee-length skirt (0.55 m, flare 0.5) skinned
from the canonical body with kernel widths s = max(2 cm, g d) for several growths g, against
nearest-vertex weights; edge length ratios, the deepest vertex inside the body, and pose / unpose
times.

    python bench/skinning.py
"""

from __future__ import annotations

import time

import numpy as np
import torch


def main() -> None:
    torch.set_num_threads(2)
    from scipy.spatial import cKDTree

    from warpgarment.body import body_model, builtin_motion
    from warpgarment.garment import make_garment
    from warpgarment.isp import SkinningField

    model = body_model("anny")
    canonical = model.body()
    skirt = make_garment("skirt", canonical, seed=1, spacing=0.035, length=0.55, flare=0.5,
                         waistline=0.01)
    motion = builtin_motion("walk")
    rot, _ = motion.sample(30)
    k = int(np.argmax(np.abs(rot[:, list(motion.joints).index("hip_l"), 0])))
    stride = model.body(pose={j: rot[k, i] for i, j in enumerate(motion.joints)})
    x = skirt.rest_positions
    e = np.concatenate([skirt.faces[:, [0, 1]], skirt.faces[:, [1, 2]], skirt.faces[:, [2, 0]]])
    e = np.unique(np.sort(e, 1), axis=0)
    rest = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    collider = stride.collider(query_radius=0.1)

    def report(name, y, extra=""):
        ratio = np.linalg.norm(y[e[:, 0]] - y[e[:, 1]], axis=1) / rest
        depth = -float(collider.signed_distance(y).min())
        print(f"{name:24s} ratio p1 {np.percentile(ratio, 1):.3f}  p99 "
              f"{np.percentile(ratio, 99):.3f}  max {ratio.max():.2f}  deepest "
              f"{depth * 100:+.2f} cm {extra}")

    print(f"skirt: {skirt.vertex_count} vertices, {len(e)} edges; stride at frame {k} "
          f"(hip {abs(rot[k, list(motion.joints).index('hip_l'), 0]):.2f} rad)")
    _, i = cKDTree(canonical.vertices).query(x)
    shift = np.tile(np.eye(4), (len(i), 1, 1))
    shift[:, :3, 3] = stride.rest_vertices[i] - canonical.rest_vertices[i]
    t = stride.vertex_transforms[i] @ shift @ np.linalg.inv(canonical.vertex_transforms[i])
    report("nearest vertex", np.einsum("pij,pj->pi", t[:, :3, :3], x) + t[:, :3, 3])
    for growth in (1.0, 2.0, 3.0, 4.0):
        field = SkinningField(canonical, growth=growth)
        t0 = time.perf_counter()
        y = field.pose(x, stride)
        t_pose = time.perf_counter() - t0
        extra = ""
        if growth == 2.0:
            t0 = time.perf_counter()
            back = field.unpose(y, stride)
            t_unpose = time.perf_counter() - t0
            err = float(np.abs(field.pose(back, stride) - y).max())
            extra = (f"(pose {t_pose:.2f} s, unpose {t_unpose:.2f} s, |pose(unpose(y)) - y| "
                     f"{err:.1e} m)")
        report(f"field, growth {growth:g}" + (" (default)" if growth == 2.0 else ""), y, extra)


if __name__ == "__main__":
    main()
