"""The two-stage fit of one image (paper Sec. 3.3): D's prediction, then stage A (fine-tune D's
point MLP on the image and physics losses), then stage B (refine the vertices directly), each
keeping its best iterate by loss and stopping early when the loss stops falling.

Stage A's loss: lambda_C L_CD + lambda_n L_normal + lambda_o BCE(D's occupancy, ISP's panels) +
the physics energy (strain / 10, bending, gravity, collision) + the anchor. Stage B's: L_CD +
2 L_normal + collision + 5 bending + strain / 5 + gravity (the published weights) + the anchor.

Two deviations from the published schedule, both measured (README, Fitter): the *anchor* (mean
squared move [cm^2] of the vertices that are not visible this iteration, from D's prediction)
and strain at 1/10 in stage A. Without the anchor, fine-tuning D's small MLP on the visible
faces moves the hidden ones freely: on an unseen shirt with ground-truth normals their error to
the truth grew from 4 to 16 mm in 100 iterations while the visible ones improved by 1 mm. Strain
at full weight pulls the garment toward the ISP rest pattern, which is D's fitted pattern rather
than the true one, and worsened the visible faces (5.5 -> 7.0 mm where strain / 10 gave 4.8).
The measurements: docs/FIT.md.

Dimensions: V vertices, F faces, Q points.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from .losses import ImageTarget, image_losses


@dataclass(frozen=True)
class Observation:
    """One image: the garment's normal map (camera frame) and mask, the body and the camera."""

    normal_map: np.ndarray
    """(H, W, 3) float32, unit inside the mask."""
    mask: np.ndarray
    """(H, W) bool."""
    body: object
    camera: object


@dataclass(frozen=True)
class StageSettings:
    iterations: int
    lr: float
    weights: dict
    patience: int = 60
    """Stop when the best loss has not improved by ``tol`` (relative) for this many iterations."""
    tol: float = 1e-3


STAGE_A = StageSettings(300, 1e-4, {"cd": 1.0, "normal": 1.0, "occupancy": 1.0, "strain": 0.1,
                                    "bend": 1.0, "gravity": 1.0, "collision": 1.0,
                                    "anchor": 1.0})
STAGE_B = StageSettings(400, 1e-4, {"cd": 1.0, "normal": 2.0, "strain": 0.2, "bend": 5.0,
                                    "gravity": 1.0, "collision": 1.0, "anchor": 1.0})


@dataclass
class StageResult:
    name: str
    positions: np.ndarray
    """Best iterate's vertex positions [m, world], (V, 3)."""
    losses: list = field(default_factory=list)
    """Per iteration: each term and the total."""
    best_iteration: int = 0
    seconds: float = 0.0


@dataclass
class FitResult:
    garment: object
    """The fitted garment (rest state and pattern from ISP, positions fitted)."""
    stages: dict
    """``raw`` (D's prediction), ``finetune`` (stage A), ``vertex`` (stage B) and ``settle``
    (the simulator's equilibrium) -> StageResult."""
    prediction: object
    seconds: dict


def _physics(x, cloth, collider):
    import sim

    return sim.physics_energy(x, cloth, collider)


class _Problem:
    """What every iteration of both stages needs: the image target, the physics, visibility."""

    def __init__(self, obs: Observation, garment) -> None:
        self.obs = obs
        self.target = ImageTarget.from_maps(obs.normal_map, obs.mask)
        self.faces = torch.from_numpy(np.asarray(garment.faces, np.int64))
        self.cloth = garment.cloth()
        self.collider = obs.body.collider(query_radius=0.05)
        self.body_arrays = (np.asarray(obs.body.vertices), np.asarray(obs.body.faces))
        self.anchor: torch.Tensor | None = None
        """D's raw prediction (V, 3): where the ``anchor`` term holds the hidden vertices."""

    def terms(self, x: torch.Tensor) -> dict:
        from ..render import visible_faces

        xn = x.detach().numpy()
        visible = visible_faces((xn, self.faces.numpy()), self.body_arrays, self.obs.camera)
        out = image_losses(x, self.faces, visible, self.obs.camera, self.target)
        if self.anchor is not None:
            hidden = torch.ones(len(xn), dtype=torch.bool)
            hidden[self.faces[torch.from_numpy(visible)].reshape(-1)] = False
            # mean squared move of the hidden vertices from D's prediction [cm^2]
            move = ((x - self.anchor)[hidden] * 100.0) ** 2
            out["anchor"] = move.sum(1).mean() if bool(hidden.any()) else x.sum() * 0
        phys = _physics(x, self.cloth, self.collider)
        out.update({k: phys[k] for k in ("strain", "bend", "gravity", "collision")})
        return out


def _total(terms: dict, weights: dict) -> torch.Tensor:
    return sum(terms[k] * w for k, w in weights.items() if k in terms)


def _run_stage(name: str, params, positions_fn, problem: _Problem, settings: StageSettings,
               extra=None, progress: bool = True) -> StageResult:
    from tqdm import tqdm

    opt = torch.optim.Adam(params, lr=settings.lr)
    t0 = time.perf_counter()
    result = StageResult(name, np.zeros(0))
    best = float("inf")
    since = 0
    bar = tqdm(range(settings.iterations), desc=f"fit {name}", unit="it", disable=not progress)
    for it in bar:
        x = positions_fn()
        terms = problem.terms(x)
        if extra is not None:
            terms.update(extra())
        loss = _total(terms, settings.weights)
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


def settle(garment, x: np.ndarray, body, *, iterations: int = 200, tol: float = 1e-4):
    """The simulator's static equilibrium nearest ``x`` (V, 3) with the body fixed: what a
    simulation started from the result holds at frame 0. Returns (positions, solver stats)."""
    import sim

    s = sim.Simulator(garment.cloth(), x, body.collider(query_radius=0.05), dt=1.0 / 30.0)
    stats = s.solve_static(max_iters=iterations, tol=tol)
    return s.x.numpy().copy(), stats


def fit(obs: Observation, model, *, stage_a: StageSettings = STAGE_A,
        stage_b: StageSettings = STAGE_B, settle_iterations: int = 0,
        progress: bool = True) -> FitResult:
    """Fit one image with a :class:`warpgarment.deform.DeformationModel`.

    After stage B, ``settle_iterations`` of the simulator's static solve (default 0: off) move
    the garment toward an equilibrium of the simulator's own energies with the body fixed (stage
    ``settle``; its move is reported). Off by default: in 200 iterations it does not reach that
    equilibrium yet, and it gives back part of the image fit (README, Known limits)."""
    from dataclasses import replace

    t = {"start": time.perf_counter()}
    pred = model.predict(obs.normal_map, obs.mask, obs.body, obs.camera)
    t["predict"] = time.perf_counter()
    garment = pred.garment
    problem = _Problem(obs, garment)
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
        raw_x = from_head()
        raw_terms = problem.terms(raw_x)
    problem.anchor = raw_x
    raw = StageResult("raw", raw_x.numpy().copy(),
                      [{k: float(v) for k, v in raw_terms.items()}])
    a = _run_stage("finetune", list(head.parameters()), from_head, problem, stage_a,
                   occupancy_term, progress)
    t["finetune"] = time.perf_counter()
    x0 = torch.from_numpy(a.positions if len(a.positions) else raw.positions)
    offset = torch.zeros_like(x0, requires_grad=True)
    b = _run_stage("vertex", [offset], lambda: x0 + offset, problem, stage_b, None, progress)
    t["vertex"] = time.perf_counter()
    final = b.positions if len(b.positions) else x0.numpy()
    stages = {"raw": raw, "finetune": a, "vertex": b}
    if settle_iterations > 0:
        ts = time.perf_counter()
        settled, stats = settle(garment, final, obs.body, iterations=settle_iterations)
        with torch.no_grad():
            terms = problem.terms(torch.from_numpy(settled))
        move = float(np.linalg.norm(settled - final, axis=1).max())
        stages["settle"] = StageResult("settle", settled, [{
            **{k: float(v) for k, v in terms.items()}, "largest_move_m": move,
            "solver_iterations": int(stats.substeps)}], 0, time.perf_counter() - ts)
        final = settled
        t["settle"] = time.perf_counter()
    fitted = replace(garment, positions=final.copy())
    names = list(t)
    seconds = {names[k]: round(t[names[k]] - t[names[k - 1]], 3) for k in range(1, len(t))}
    seconds["total"] = round(t[names[-1]] - t["start"], 3)
    return FitResult(fitted, stages, pred, seconds)
