"""The two-stage fit of one image (paper Sec. 3.3): D's prediction, then stage A (fine-tune D's
point MLP on the image and physics losses), then stage B (refine the vertices directly), each
keeping its best iterate by loss and stopping early when the loss stops falling; then settling
with the simulator, so that the garment starts at rest (:mod:`.settle`).

Stage A's loss: lambda_C L_CD + lambda_n L_normal + lambda_o BCE(D's occupancy, ISP's panels) +
the physics energy (strain / 10, bending, gravity, collision) + the anchor. Stage B's: L_CD +
2 L_normal + collision + 5 bending + strain / 5 + gravity (the published weights) + the anchor.
The terms are :mod:`.energies`'; the weights and the per-category overrides :mod:`.settings`'.

Three deviations from the published schedule, all measured (docs/FIT.md): the *anchor* (mean
squared move [cm^2] of the vertices that are not visible this iteration, from D's prediction),
which keeps fine-tuning D's small MLP on the visible faces from moving the hidden ones freely;
strain at 1/10 in stage A, since at full weight it pulls the garment toward ISP's rest pattern,
which is D's fitted pattern rather than the true one; and the simulator's contact stiffness
(1e6) in the collision term instead of the published 2,500, under which fits kept vertices
inside the body that the first simulated frame pushed out.

Dimensions: V vertices, F faces, Q points.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from .energies import Problem, total
from .observation import Observation
from .settings import FitSettings, StageSettings
from .settle import mask_score, settle_fitted


@dataclass
class StageResult:
    name: str
    positions: np.ndarray
    """Best iterate's vertex positions [m, world], (V, 3)."""
    losses: list = field(default_factory=list)
    """Per iteration: each term and the total."""
    best_iteration: int = 0
    seconds: float = 0.0
    settings: dict = field(default_factory=dict)
    """The stage's learning rate, visibility rule and loss weights as run (``lr``,
    ``visibility``, ``weights``; empty for ``raw`` and ``settle``)."""


@dataclass
class FitResult:
    garment: object
    """The fitted garment, as the image shows it: positions after both stages; its pattern and
    rest state are the ones it is settled on (ISP's, refined against the fitted state)."""
    stages: dict
    """``raw`` (D's prediction), ``finetune`` (stage A), ``vertex`` (stage B) and ``settle``
    (the simulator's equilibrium) -> StageResult."""
    prediction: object
    seconds: dict
    settled: object = None
    """The same garment at rest on the still body (positions of stage ``settle``); None when
    settling is off."""



def run_stage(name: str, params, positions_fn, problem: Problem, settings: StageSettings,
              extra=None, progress: bool = True) -> StageResult:
    """One stage: Adam on ``params`` for ``settings.iterations`` iterations, the positions
    (V, 3) made by ``positions_fn()`` each iteration, the loss ``problem``'s terms (and
    ``extra()``'s) weighted by ``settings.weights``; the best iterate by loss is kept, and the
    stage stops when the loss has not improved for ``settings.patience`` iterations."""
    from tqdm import tqdm

    opt = torch.optim.Adam(params, lr=settings.lr)
    problem.use(settings)
    t0 = time.perf_counter()
    result = StageResult(name, np.zeros(0), settings={"lr": settings.lr,
                                                      "visibility": settings.visibility,
                                                      "weights": dict(settings.weights)})
    best = float("inf")
    since = 0
    bar = tqdm(range(settings.iterations), desc=f"fit {name}", unit="it", disable=not progress)
    for it in bar:
        x = positions_fn()
        terms = problem.terms(x)
        if extra is not None:
            terms.update(extra())
        loss = total(terms, settings.weights)
        value = float(loss.detach())
        if not np.isfinite(value):
            break
        result.losses.append({**{k: float(v.detach()) for k, v in terms.items()},
                              "total": value})
        if value < best - settings.tol * abs(best):
            since = 0
        else:
            since += 1
        if value < best:
            best, result.best_iteration = value, it
            result.positions = x.detach().numpy().copy()
        if since >= settings.patience:
            break
        opt.zero_grad()
        loss.backward()
        opt.step()
        bar.set_postfix(loss=f"{value:.4g}", cd=f"{float(terms['cd'].detach()):.3g}")
    result.seconds = time.perf_counter() - t0
    return result



def run_stage_b(problem: Problem, settings: StageSettings, raw: StageResult, a: StageResult,
                stages: dict, progress: bool) -> tuple[StageResult, np.ndarray]:
    """Stage B from where ``settings.start`` says; the result (its settings name the start, and
    with ``both`` hold each start's loss) and its start. With ``both`` the two runs are recorded
    in ``stages`` as ``vertex_from_raw`` and ``vertex_from_finetune``, and the result is the one
    that ends at the lower loss."""

    def run(x0: np.ndarray) -> StageResult:
        x0 = torch.from_numpy(np.asarray(x0, np.float64))
        offset = torch.zeros_like(x0, requires_grad=True)
        return run_stage("vertex", [offset], lambda: x0 + offset, problem, settings, None,
                         progress)

    starts = {"finetune": a.positions} if len(a.positions) else {}
    starts["raw"] = raw.positions
    if settings.start == "finetune" or len(starts) == 1:
        key, x0 = next(iter(starts.items()))
        b = run(x0)
        b.settings["start"] = key
        return b, x0
    start_loss = {k: problem.loss(x, settings) for k, x in starts.items()}

    def end_loss(r: StageResult) -> float:
        return r.losses[r.best_iteration]["total"] if r.losses else float("inf")

    runs = {}
    for key, x0 in starts.items():
        runs[key] = run(x0)
        runs[key].settings["start_loss"] = start_loss[key]
        stages[f"vertex_from_{key}"] = runs[key]
    key = min(runs, key=lambda k: end_loss(runs[k]))
    b = copy.copy(runs[key])
    b.settings = {**b.settings, "start": key, "start_loss": start_loss,
                  "end_loss": {k: end_loss(r) for k, r in runs.items()}}
    return b, starts[key]


def fit(obs: Observation, model, settings: FitSettings | None = None, *,
        progress: bool = True) -> FitResult:
    """Fit one image with a :class:`warpgarment.deform.DeformationModel`, by ``settings``
    (default: :meth:`FitSettings.for_category` of the model's category).

    The result's ``garment`` is the fitted one (after stage B, as the image shows it). After
    stage B the garment is also settled (:func:`~warpgarment.fit.settle.settle_fitted`, at most
    ``settings.settle.frames`` frames; 0: off) with the simulator and the body held still, on a
    pattern re-flattened from the fit, so that a simulation started from it does not jump: the
    result's ``settled``, recorded as stage ``settle``; the returned garment keeps that
    pattern. Stage B starts where ``settings.stage_b.start`` says. D's prediction is moved
    ``settings.clearance`` [m] out of the body (``DeformationModel.predict``; None: as D puts
    it)."""
    settings = (FitSettings.for_category(model.category) if settings is None
                else settings).check()
    stage_a, stage_b, st = settings.stage_a, settings.stage_b, settings.settle
    t = {"start": time.perf_counter()}
    pred = model.predict(obs.normal_map, obs.mask, obs.body, obs.camera,
                         clearance=settings.clearance or None)
    t["predict"] = time.perf_counter()
    garment = pred.garment
    problem = Problem(obs, garment)
    cam = obs.camera
    rot = torch.as_tensor(cam.rotation, dtype=torch.float64)
    origin = torch.as_tensor(np.asarray(cam.target), dtype=torch.float64)
    pts = pred.points
    vertex = torch.from_numpy(pts.vertex)
    count = torch.zeros(garment.vertex_count, dtype=torch.float64).index_add_(
        0, vertex, torch.ones(len(vertex), dtype=torch.float64)).clamp_min(1)[:, None]
    head = copy.deepcopy(model.net.head).train()
    feats = pred.features

    def from_head():
        _, disp = head(feats, pts.uvs, pts.skin)
        cam_x = (pts.skin + disp)[0].double()
        world = cam_x @ rot.T + origin
        return torch.zeros(garment.vertex_count, 3, dtype=torch.float64).index_add_(
            0, vertex, world) / count

    # D's occupancy at the lattice kept on the ISP panels it was fitted to
    lat, lat_feats = pred.lattice_points, pred.lattice_features
    panels = model.prior.panels(pred.latent, int(round(np.sqrt(lat.uvs.shape[1] // 2))))
    isp_occ = torch.from_numpy(panels.occupancy.reshape(-1).astype(np.float32))
    gen = torch.Generator().manual_seed(0)

    def occupancy_term():
        idx = torch.randint(lat.uvs.shape[1], (1024,), generator=gen)
        logit, _ = head(lat_feats[:, idx], lat.uvs[:, idx], lat.skin[:, idx])
        return {"occupancy": torch.nn.functional.binary_cross_entropy_with_logits(
            logit[0], isp_occ[idx])}

    with torch.no_grad():
        # the raw prediction is ``predict``'s, moved out of the body; stage A fine-tunes the
        # head from D's own positions, and the anchor holds the hidden vertices there (starting
        # stage A from the moved positions, the move kept as a fixed offset, raised the IoU but
        # ended further from the truth on unseen jackets and skirts: docs/FIT.md)
        raw_x = torch.from_numpy(np.asarray(garment.positions, np.float64))
        raw_terms = problem.terms(raw_x)
        problem.anchor = from_head()
    raw = StageResult("raw", raw_x.numpy().copy(),
                      [{k: float(v) for k, v in raw_terms.items()}])
    a = run_stage("finetune", list(head.parameters()), from_head, problem, stage_a,
                  occupancy_term, progress)
    t["finetune"] = time.perf_counter()
    stages = {"raw": raw, "finetune": a}
    b, x0 = run_stage_b(problem, stage_b, raw, a, stages, progress)
    t["vertex"] = time.perf_counter()
    fitted = b.positions if len(b.positions) else x0
    stages["vertex"] = b
    if st.frames > 0:
        ts = time.perf_counter()
        garment, settled, stats = settle_fitted(
            garment, fitted, obs.body, frames=st.frames, damping=st.damping,
            corrections=st.corrections, score=mask_score(obs, garment.faces))
        problem.cloth = garment.cloth()
        with torch.no_grad():
            terms = problem.terms(torch.from_numpy(settled))
        stages["settle"] = StageResult("settle", settled, [{
            **{k: float(v) for k, v in terms.items()}, **stats}], 0, time.perf_counter() - ts)
        t["settle"] = time.perf_counter()
    names = list(t)
    seconds = {names[k]: round(t[names[k]] - t[names[k - 1]], 3) for k in range(1, len(t))}
    seconds["total"] = round(t[names[-1]] - t["start"], 3)
    settled = (replace(garment, positions=stages["settle"].positions.copy())
               if "settle" in stages else None)
    return FitResult(replace(garment, positions=np.array(fitted, copy=True)), stages, pred,
                     seconds, settled)
