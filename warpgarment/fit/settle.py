"""Settling a fitted garment to rest with the simulator, the body held still
(:func:`settle`), on a pattern re-flattened from the fit and corrected for the strain the
settled cloth carries (:func:`settle_fitted`), so that a simulation started from it does not
jump. Why each choice: docs/FIT.md.

Dimensions: V vertices, F faces.
"""

from __future__ import annotations

import numpy as np

from .flatten import carried_strain, collapsed_faces, flatten_pattern
from .observation import Observation
from .settings import SETTLE_DAMPING, SETTLE_FRAMES, STRAIN_CORRECTIONS

SETTLE_TOL = 1e-4
"""Settling stops once a frame moves no vertex more than this [m]."""

CHECK_FRAMES = 10
"""Frames of the at-rest check ending :func:`settle` (what ``simulate --motion still`` runs)."""
CHECK_TOL = 1e-3
"""What those frames may move a vertex [m]: half the goal of 2 mm."""


def settle(garment, x: np.ndarray, body, *, frames: int = SETTLE_FRAMES, fps: float = 30.0,
           tol: float = SETTLE_TOL, damping: float = SETTLE_DAMPING,
           first_tol: float | None = None, check_frames: int = CHECK_FRAMES,
           check_tol: float = CHECK_TOL):
    """Simulate the garment from ``x`` (V, 3) with the body held still, until a frame moves no
    vertex more than ``tol`` [m], a new simulator started from the result does not move it
    either (its first frame), and ``check_frames`` frames of a new simulator at its own damping
    (what ``warpgarment simulate --motion still`` runs) move no vertex more than ``check_tol``;
    or after ``frames`` frames in all (the check's frames count, and where it moves more, the
    settling goes on from where it got to). The result is the state that a simulation started
    from it keeps, so it does not jump.

    The simulator's static solve (:meth:`sim.Simulator.solve_static`) is not used: from a fit's
    state (vertices a few mm inside the body, faces stretched up to x2) it did not converge
    where a few simulated frames came to rest (docs/FIT.md). Returns (positions, stats): ``frames``
    simulated, ``passes`` (simulators started), ``last_frame_move_m``, ``largest_move_m`` from
    ``x``, ``check_move_m`` (the last check's largest move; None if none ran), ``at_rest``
    (whether the conditions ended it, not the frame cap). ``first_tol``:
    what a new simulator's first frame may move [m] (default ``tol / 2``)."""
    import sim

    cloth, collider = garment.cloth(), body.collider(query_radius=0.05)
    x = np.asarray(x, np.float64)
    now, move, k, passes, check, at_rest = x, float("inf"), 0, 0, None, False
    while k < frames:
        # each pass starts a new simulator, as a later simulation will: it resolves afresh what
        # the last one's tracked contacts let through (a vertex that slipped inside a thin part)
        s = sim.Simulator(cloth, now, collider, dt=1.0 / fps, damping=damping)
        passes += 1
        first = True
        while k < frames:
            s.step()
            k += 1
            after = s.x.numpy().astype(np.float64)
            move = float(np.linalg.norm(after - now, axis=1).max())
            now = after
            # a fresh start moves a vertex a dt^2 / 2 in its first frame, far less than in the
            # frames after it: it has to be stiller there to count as at rest (tol / 2: 10
            # frames of `still` then moved 0.6-0.8 mm on two fits; tol / 5 never stopped)
            if move < ((tol / 2 if first_tol is None else first_tol) if first else tol):
                break
            first = False
        if not first:
            continue
        if check_frames <= 0:
            at_rest = True
            break
        if k + check_frames > frames:
            break  # no room left for a whole check: not known to be at rest
        # a fresh simulator holds it: check it as a simulation at its own damping will run it
        s = sim.Simulator(cloth, now, collider, dt=1.0 / fps)
        passes += 1
        for _ in range(check_frames):
            s.step()
        k += check_frames
        after = s.x.numpy().astype(np.float64)
        check = float(np.linalg.norm(after - now, axis=1).max())
        if check <= check_tol:
            at_rest = True
            break
        now = after  # slow creep the damped frames hid: settle on from there
    return now.copy(), {"frames": k, "passes": passes, "last_frame_move_m": move,
                        "largest_move_m": float(np.linalg.norm(now - x, axis=1).max()),
                        "check_move_m": check, "at_rest": at_rest}




def mask_score(obs: Observation, faces):
    """A score of garment states (V, 3) [m] of ``faces`` for :func:`settle_fitted`, lower is
    better: 1 - IoU between the state's rendered mask (the body in front of it where it is) and
    the input mask. Chosen over the image loss (``cd`` + 2 ``normal``) and the mean distance
    from the fit by measurement (docs/FIT.md, "Strain corrections")."""
    from ..render import GARMENT_DEPTH_OFFSET, render

    target = np.asarray(obs.mask, bool)
    f = np.asarray(faces, np.int64)

    def score(x) -> float:
        r = render([(np.asarray(x, np.float64), f), obs.body], obs.camera,
                   depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
        m = r.mask(0)
        return 1.0 - float((m & target).sum() / max((m | target).sum(), 1))

    return score


def settle_fitted(garment, x: np.ndarray, body, *, frames: int = SETTLE_FRAMES,
                  damping: float = SETTLE_DAMPING, corrections: int = STRAIN_CORRECTIONS,
                  score=None, prestress: np.ndarray | None = None):
    """The pattern re-flattened from the fitted state ``x`` (:func:`flatten_pattern`), then
    :func:`settle` on it: (garment with that pattern, settled positions, stats). Stats add
    ``pattern_scale`` (the median stretch of ``x`` against the garment's pattern along its two
    axes), ``mean_move_m`` (the settled state's mean distance from ``x``), ``score``,
    ``corrections`` (those kept) and ``kept_faces``.

    A pattern flattened from ``x`` holds ``x`` without tension, so the cloth stretches under its
    weight as it settles and hangs lower than the fit. Up to ``corrections`` times, the strain
    the settled state carries (:func:`carried_strain`) is taken out of the fitted triangles
    before flattening again (``prestress``), and the garment settled again from ``x``; a
    correction is kept while it lowers ``score`` (a settled state (V, 3) -> a number;
    :func:`warpgarment.fit.fit` passes :func:`mask_score`; by default the mean distance from
    ``x``) and comes to rest where the one before did; one that comes to rest where the one
    before did not is kept whatever its score. ``frames`` and the other stats of :func:`settle`
    are the kept settling's. ``prestress`` (F, 2, 2): the first flattening's (None: none).

    If the kept settling did not come to rest and ``x`` has crushed triangles
    (:func:`collapsed_faces`), it is done again with those and their neighbours flattened to
    their pattern shapes (``flatten_pattern(keep=)``), and that one is kept if it is better as
    above (``kept_faces``: how many faces it kept so, 0 if none); only then (docs/FIT.md,
    "Crushed triangles")."""
    if score is None:
        def score(state):
            return float(np.linalg.norm(state - x, axis=1).mean())
    best = _settle_on(garment, x, body, frames, damping, corrections, score, prestress)
    best[2]["kept_faces"] = 0
    keep = collapsed_faces(garment, x)
    if not best[2]["at_rest"] and keep.any():
        # slivers flattened from crushed triangles can keep the simulator from coming to rest:
        # again with those triangles (and their neighbours) at their pattern shapes
        out = _settle_on(garment, x, body, frames, damping, corrections, score, prestress, keep)
        if better(out[2], out[2]["score"], best[2], best[2]["score"]):
            out[2]["kept_faces"] = int(keep.sum())
            best = out
    return best


def better(stats: dict, score: float, than: dict, than_score: float) -> bool:
    """Whether a settling (its :func:`settle` stats and score) is to be kept over another: one
    that came to rest over one that did not, else the lower score."""
    if stats["at_rest"] != than["at_rest"]:
        return bool(stats["at_rest"])
    return score < than_score


def _settle_on(garment, x, body, frames, damping, corrections, score, pre, keep=None):
    """:func:`settle_fitted` for one starting ``prestress`` ``pre`` (None: none); ``keep``:
    :func:`flatten_pattern`'s."""
    base = garment
    garment, scale = flatten_pattern(base, x, prestress=pre, keep=keep)
    settled, stats = settle(garment, x, body, frames=frames, damping=damping)
    value = score(settled)
    kept = 0
    for _ in range(corrections):
        step = carried_strain(garment, x, settled, power=-1.0)
        pre = step if pre is None else step @ pre
        pre = 0.5 * (pre + np.swapaxes(pre, 1, 2))
        g, _ = flatten_pattern(base, x, prestress=pre, keep=keep)
        s, st = settle(g, x, body, frames=frames, damping=damping)
        v = score(s)
        if not better(st, v, stats, value):
            break
        garment, settled, stats, value, kept = g, s, st, v, kept + 1
    stats["pattern_scale"] = [round(float(v), 4) for v in scale]
    stats["mean_move_m"] = float(np.linalg.norm(settled - x, axis=1).mean())
    stats["score"] = float(value)
    stats["corrections"] = kept
    return garment, settled, stats
