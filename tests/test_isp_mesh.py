"""Tracing a prior's panels into outlines whose seams sew (warpgarment.isp.mesh, and the
lattice ``ShapePrior.mesh`` traces on)."""

import numpy as np

from warpgarment.isp.mesh import one_run_per_seam, outlines, runs
from warpgarment.isp.prior import ShapePrior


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


def test_a_wide_prior_is_traced_finer_and_on_the_coarse_lattice_where_that_does_not_sew(
        tracings):
    """A prior whose domain is wider than TRACE_RESOLUTION cells of TRACE_CELL (a mixture's)
    traces its codes on a finer lattice, so that a narrow slot stays open; the shipped priors
    trace at TRACE_RESOLUTION. Where no fine tracing sews, ``mesh`` traces on the coarse one."""
    from warpgarment.isp.prior import MESH_FALLBACKS, MESH_SIMPLIFY, TRACE_CELL, TRACE_RESOLUTION

    for category in ("shirt", "skirt", "trousers", "dress", "jacket"):
        assert ShapePrior.load(category).trace_resolution == TRACE_RESOLUTION
    prior = ShapePrior.load("trousers")
    prior.domain = prior.domain * 2.0             # the same panels inside a frame twice as wide
    fine = prior.trace_resolution
    assert fine == int(np.ceil(np.ptp(prior.domain, axis=0).max() / TRACE_CELL)) > 1.5 * 128
    tracings.sews = lambda t: t[0] == TRACE_RESOLUTION    # only the coarse tracing sews
    g = prior.mesh(prior.latents[3])
    resolutions = [t[0] for t in tracings.tried]
    assert resolutions == [fine] * (len(MESH_FALLBACKS) * len(MESH_SIMPLIFY)) + [TRACE_RESOLUTION]
    assert g.vertex_count > 100
    # the fine trace keeps the slot between the legs open higher up than the coarse one
    tops = []
    for resolution in (TRACE_RESOLUTION, fine):
        front = [q for q in prior.pattern(prior.latents[3], resolution, project=True,
                                          opening=0).panels if q.side == 1][0]
        ring = np.vstack([front.outline, front.outline[:1]])
        tops.append(max(ring[k:k + 2, 1].max() for k, lab in enumerate(front.labels)
                        if lab == "inseam_l"))
    assert tops[1] > tops[0] + 0.01
