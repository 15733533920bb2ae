"""Ways of refining the pattern before settling that the fitter measured and did not adopt
(docs/FIT.md, "The pattern settling starts from", "More cloth along the hem"), kept for the
experiments of ``bench/settle_rest.py``: ISP's pattern as it is (``pattern``), shortened to the
fit's median stretch (``rescale``), and more cloth along the hem (:func:`hem_prestress`); and
the image loss as a score of settled states (:func:`image_score`)."""

from __future__ import annotations

import numpy as np
import torch

from warpgarment.fit.flatten import pattern_stretch
from warpgarment.fit.settings import STAGE_B, STRAIN_CORRECTIONS
from warpgarment.fit.settle import better, settle, settle_fitted
from warpgarment.geometry import signed_areas

REST_MODES = ("flatten", "rescale", "pattern")
"""How :func:`settle_with` refines the pattern (``flatten``: the fitter's)."""


RESCALE_RANGE = (0.8, 1.0)
"""Bounds of :func:`rescale_pattern`'s factors: it only shortens. A fit that stretches the
pattern is what cloth under tension does (the factory's true garments are stretched up to x1.16
at the median); widening the pattern to it made one shirt loose, slower to settle (102 frames)
and further from the truth (CD 0.080 -> 0.135)."""


def rescale_pattern(garment, x: np.ndarray):
    """The garment with its pattern scaled along both axes by the fit's median stretch
    (:func:`pattern_stretch`, clipped to :data:`RESCALE_RANGE`), so that the fitted state ``x``
    is at the pattern's length on average; and the factors (2,).

    ISP's pattern comes from the latent fitted to D's occupancy and is never refined against the
    image; on unseen shirts it was 4-8 cm too long, the fit squeezed it into the image and
    settling let it hang below it (docs/FIT.md)."""
    from dataclasses import replace

    from warpgarment.pattern.pattern import Panel

    k = np.clip(pattern_stretch(garment, x), *RESCALE_RANGE)
    pattern = garment.pattern
    panels = tuple(Panel(q.name, q.outline * k, q.labels, q.side) for q in pattern.panels)
    return replace(garment, uv=garment.uv * k, face_uv=garment.face_uv * k,
                   pattern=replace(pattern, panels=panels)), k


def hem_prestress(garment, x: np.ndarray, amount: float) -> np.ndarray:
    """A ``prestress`` for :func:`warpgarment.fit.flatten.flatten_pattern` (F, 2, 2) that gives
    the pattern more cloth along the hem: each triangle of the fitted state ``x`` (V, 3)
    stretched by ``1 + amount h``
    along its horizontal tangent (the in-plane direction across world up, +y), ``h`` from 0 at
    the garment's top to 1 at its bottom (the 2nd and 98th percentiles of ``x``'s height), scaled
    by the squared sine of the triangle's tilt from horizontal (a level triangle has no
    horizontal tangent of its own and is left as it is).

    A flared skirt's fitted hem is smooth where the true one is folded, 12-22% shorter along its
    edge: a pattern flattened from it has too little cloth to stand out as far at rest, and the
    settled hem falls inward (docs/FIT.md, "Where the settled skirts lose")."""
    x = np.asarray(x, np.float64)
    faces = np.asarray(garment.faces)
    sign = np.where(signed_areas(np.asarray(garment.face_uv, np.float64)) < 0, -1.0, 1.0)
    p = x[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    ax = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-12)
    ay = e2 - np.einsum("fi,fi->f", e2, ax)[:, None] * ax
    ay = sign[:, None] * ay / np.maximum(np.linalg.norm(ay, axis=1, keepdims=True), 1e-12)
    # world up in each triangle's flat frame (warpgarment.geometry.flat_triangles), and across
    up = np.stack([ax[:, 1], ay[:, 1]], axis=1)
    across = np.stack([-up[:, 1], up[:, 0]], axis=1)
    top, bottom = np.percentile(x[:, 1], [98.0, 2.0])
    h = np.clip((top - p[:, :, 1].mean(axis=1)) / max(top - bottom, 1e-9), 0.0, 1.0)
    return (np.eye(2)[None] + (amount * h)[:, None, None]
            * np.einsum("fa,fb->fab", across, across))


def image_score(obs, faces, weights: dict | None = None):
    """A score of garment states (V, 3) [m] of ``faces``, lower is better: the image terms
    (``cd``, ``normal``) of a stage's loss ``weights`` (stage B's by default), visibility
    recomputed for each state (compared with :func:`warpgarment.fit.settle.mask_score`)."""
    from warpgarment.fit.losses import ImageTarget, image_losses
    from warpgarment.render import visible_faces

    weights = STAGE_B.weights if weights is None else weights
    target = ImageTarget.from_maps(obs.normal_map, obs.mask)
    f = torch.from_numpy(np.asarray(faces, np.int64))
    body = (np.asarray(obs.body.vertices), np.asarray(obs.body.faces))

    def score(x) -> float:
        x = np.asarray(x, np.float64)
        visible = visible_faces((x, f.numpy()), body, obs.camera)
        with torch.no_grad():
            terms = image_losses(torch.from_numpy(x), f, visible, obs.camera, target)
        return float(sum(weights.get(k, 0.0) * float(v) for k, v in terms.items()))

    return score


def settle_with(garment, x: np.ndarray, body, *, rest: str = "flatten",
                corrections: int = STRAIN_CORRECTIONS, score=None, hem_cloth: tuple = (0.0,)):
    """:func:`warpgarment.fit.settle.settle_fitted` with the pattern refined by ``rest``
    (:data:`REST_MODES`): (garment, settled positions, stats with ``rest`` and, with
    ``flatten``, ``hem_cloth``: the amount of :func:`hem_prestress` kept of ``hem_cloth``'s,
    each settled with its corrections, the one at rest over one not, else the lower score)."""
    if rest not in REST_MODES:
        raise ValueError(f"rest {rest!r}: expected one of {', '.join(REST_MODES)}")
    if score is None:
        def score(state):
            return float(np.linalg.norm(state - x, axis=1).mean())
    if rest != "flatten":
        g, scale = (rescale_pattern(garment, x) if rest == "rescale"
                    else (garment, pattern_stretch(garment, x)))
        settled, stats = settle(g, x, body)
        stats.update(pattern_scale=[round(float(v), 4) for v in scale], rest=rest,
                     mean_move_m=float(np.linalg.norm(settled - x, axis=1).mean()),
                     score=float(score(settled)), corrections=0, kept_faces=0)
        return g, settled, stats
    best = None
    for amount in hem_cloth:
        pre = hem_prestress(garment, x, amount) if amount else None
        out = settle_fitted(garment, x, body, corrections=corrections, score=score,
                            prestress=pre)
        out[2].update(rest=rest, hem_cloth=float(amount))
        if best is None or better(out[2], out[2]["score"], best[2], best[2]["score"]):
            best = out
    return best
