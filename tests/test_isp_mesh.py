"""Tracing a prior's panels into outlines whose seams sew (warpgarment.isp.mesh)."""

import numpy as np

from warpgarment.isp.mesh import one_run_per_seam, outlines, runs


def test_a_seam_drawn_in_pieces_becomes_one_run_and_is_sewn():
    """A label field whose inseam hand flips back and forth near the crotch still gives each
    inseam one run per side (else neither would be a seam), the short pieces to their longer
    neighbours."""
    names = ("hem_l", "hem_r", "inseam_l", "inseam_r", "waist")
    ids = {n: k for k, n in enumerate(names)}
    seq = ["waist"] * 20 + ["hem_r"] * 10 + ["inseam_r"] * 30 + ["inseam_l"] * 8 + \
        ["inseam_r"] * 8 + ["inseam_l"] * 30 + ["hem_l"] * 10
    lab = np.array([ids[n] for n in seq])
    rs = one_run_per_seam(runs(lab), {ids["inseam_l"], ids["inseam_r"]})
    assert [names[r[0]] for r in rs] == ["waist", "hem_r", "inseam_r", "inseam_l", "hem_l"]
    assert sum(r[2] - r[1] for r in rs) == len(seq)
    assert [r[2] - r[1] for r in rs][2:4] == [46, 30]
    # free labels may repeat; a seam found once stays as it was
    assert one_run_per_seam(runs(lab), set()) == runs(lab)
    t = np.linspace(0, 2 * np.pi, len(seq), endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t)], 1) * 0.3
    panels = outlines([ring, ring.copy()], [lab, lab.copy()], names, "hem_l")
    for _, segs in panels:
        assert {"inseam_l", "inseam_r"} <= set(segs)
