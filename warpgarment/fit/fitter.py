"""The two-stage fit of one image (paper Sec. 3.3): D's prediction, then stage A (fine-tune D's
point MLP on the image and physics losses), then stage B (refine the vertices directly), each
keeping its best iterate by loss and stopping early when the loss stops falling; then settling
with the simulator, so that the garment starts at rest.

Stage A's loss: lambda_C L_CD + lambda_n L_normal + lambda_o BCE(D's occupancy, ISP's panels) +
the physics energy (strain / 10, bending, gravity, collision) + the anchor. Stage B's: L_CD +
2 L_normal + collision + 5 bending + strain / 5 + gravity (the published weights) + the anchor.

Three deviations from the published schedule, all measured (docs/FIT.md). The *anchor* (mean
squared move [cm^2] of the vertices that are not visible this iteration, from D's prediction):
without it, fine-tuning D's small MLP on the visible faces moves the hidden ones freely (on an
unseen shirt with ground-truth normals their error to the truth grew from 4 to 16 mm in 100
iterations while the visible ones improved by 1 mm). Strain at 1/10 in stage A: at full weight
it pulls the garment toward the ISP rest pattern, which is D's fitted pattern rather than the
true one, and worsened the visible faces (5.5 -> 7.0 mm where strain / 10 gave 4.8). The
simulator's contact stiffness (1e6) in the collision term instead of the published 2,500: at
2,500 a vertex 8 mm inside the body costs 1e-3 J against a strain energy near 1 J, so fits kept
a quarter of their vertices inside the body, and the first simulated frame pushed them out
(up to 9 cm); with it, stage B improves on stage A. On jackets, four more (by category, each
measured on unseen and validation jackets): the image terms see the garment's front surface,
stage B runs at twice the rate, it runs from D's raw prediction as well as from stage A's
result, keeping the run that ends at the lower loss, and it draws the cloth near the body onto
it (:func:`contact_energy`). On skirts stage B adds a barrier against crushed triangles
(:func:`crush_energy`, measured on unseen and validation skirts).

Dimensions: V vertices, F faces, Q points.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from ..deform.predict import CLEARANCE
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
    collision_stiffness: float = 2500.0
    """kappa of the collision term kappa * relu(eps - d)^3 [J/m^3]: the published 2,500, or the
    simulator's 1e6 (:class:`sim.Simulator`), under which a fitted garment starts as the simulator
    will hold it."""
    margin: float = 2e-3
    """eps of the collision term [m]."""
    visibility: str = "two_layers"
    """Which faces the image terms see (:data:`VISIBILITY`): ``two_layers`` (the published
    test: the front two surfaces of garment and body together), ``front`` (the garment's front
    surface, in front of the body unless the body is more than ``visibility_tolerance`` nearer),
    ``front_mask`` (that, and the garment right behind the body's front surface where the
    input mask says garment; ``render.visible_faces``) or ``by_category``
    (:data:`CATEGORY_VISIBILITY`, the fitter's default)."""
    visibility_tolerance: float = 0.01
    """With ``front``: how far [m] inside the body a garment surface may lie and still be seen
    (D's prediction starts partly inside it)."""
    lr_by_category: tuple = ()
    """``(category, lr)`` pairs that replace :attr:`lr` for those categories (the fitter's
    default for stage B, :data:`CATEGORY_STAGE_B_LR`); empty: :attr:`lr` for every category.
    Setting a learning rate by hand (``eval --stage-b-lr``) clears it."""
    weights_by_category: tuple = ()
    """``(category, ((term, weight), ...))`` pairs whose weights are set over :attr:`weights`
    for those categories (the fitter's default for stage B, :data:`CATEGORY_STAGE_B_WEIGHTS`)."""
    start: str = "finetune"
    """Stage B only: where it starts (:data:`STAGE_B_STARTS`). ``finetune``: stage A's result
    (the published schedule); ``lower``: whichever of stage A's result and D's raw prediction has
    the lower stage-B loss; ``both``: stage B from each, keeping the one that ends at the lower
    loss (twice stage B's time); ``by_category``: :data:`CATEGORY_STAGE_B_START`'s (the
    fitter's default)."""


STAGE_B_STARTS = ("finetune", "lower", "both", "by_category")
"""Where stage B may start (:attr:`StageSettings.start`)."""
CATEGORY_STAGE_B_START = {"jacket": "both"}
"""The start ``by_category`` picks (the others: ``finetune``). Measured on unseen images
(docs/FIT.md, "Where stage B starts"): from both starts, the jackets' CD after both stages fell
by 6% and their IoU rose to 0.9525 (30, seed 1), and held on 10 validation jackets (seed 2);
skirts were even after both stages and a little worse settled, shirts and trousers a little
worse after both stages."""
VISIBILITY = ("two_layers", "front", "front_mask", "by_category")
"""The visibility rules of :attr:`StageSettings.visibility`."""
CATEGORY_VISIBILITY = {"jacket": "front"}
"""The rule ``by_category`` picks (the others: ``two_layers``). Measured on unseen images
(docs/FIT.md, "What the image terms see"): ``front`` lowered the jackets' CD by 11% (seed 1)
and 24% (seed 2, a validation set) after both stages and was even or worse on the others."""


CATEGORY_STAGE_B_LR = {"jacket": 2e-4}
"""Stage B's learning rate where it is not the default's 1e-4. Measured on unseen jackets
(docs/FIT.md, "Stage B on jackets"): twice the rate lowered the CD and raised the IoU after both
stages on 30 (seed 1) and on 10 validation jackets (seed 2); settled, the IoU rose on the 30 and
held on the 10."""


WEIGHT_TERMS = ("cd", "normal", "occupancy", "anchor", "crush", "contact", "strain", "bend",
                "gravity", "collision")
"""The loss terms a stage may weigh."""
CATEGORY_STAGE_B_WEIGHTS = {"skirt": {"crush": 10.0}, "jacket": {"contact": 0.1}}
"""Stage B's loss weights set over the default's by category. ``crush``
(:func:`crush_energy`): measured on unseen skirts (docs/FIT.md, "A barrier against crushed
triangles"); ``contact`` (:func:`contact_energy`): measured on unseen and validation jackets
(docs/FIT.md, "Cloth drawn onto the body")."""


def resolve_category(settings: StageSettings, category: str) -> StageSettings:
    """``settings`` for ``category``: ``by_category`` visibility and stage-B start replaced by
    that category's, the learning rate by that category's in
    :attr:`StageSettings.lr_by_category` and the weights updated by that category's in
    :attr:`StageSettings.weights_by_category`. Settings with none of these are returned as
    they are."""
    from dataclasses import replace

    changes = {}
    if settings.visibility == "by_category":
        changes["visibility"] = CATEGORY_VISIBILITY.get(category, "two_layers")
    if settings.lr_by_category:
        changes["lr"] = dict(settings.lr_by_category).get(category, settings.lr)
        changes["lr_by_category"] = ()
    if settings.start == "by_category":
        changes["start"] = CATEGORY_STAGE_B_START.get(category, "finetune")
    if settings.weights_by_category:
        changes["weights"] = {**settings.weights,
                              **dict(dict(settings.weights_by_category).get(category, ()))}
        changes["weights_by_category"] = ()
    return replace(settings, **changes) if changes else settings


def with_lr(settings: StageSettings, lr: float) -> StageSettings:
    """``settings`` at learning rate ``lr`` for every category."""
    from dataclasses import replace

    return replace(settings, lr=lr, lr_by_category=())


def with_weights(settings: StageSettings, weights: dict) -> StageSettings:
    """``settings`` with ``weights`` (term -> weight) set over its weights for every category
    (over :attr:`StageSettings.weights_by_category`'s too)."""
    from dataclasses import replace

    by = tuple((c, tuple((t, w) for t, w in terms if t not in weights))
               for c, terms in settings.weights_by_category)
    return replace(settings, weights={**settings.weights, **weights}, weights_by_category=by)


SIM_COLLISION = 1e6
"""The simulator's contact stiffness (:class:`sim.Simulator`), which both stages use."""
STAGE_A = StageSettings(300, 1e-4, {"cd": 1.0, "normal": 1.0, "occupancy": 1.0, "strain": 0.1,
                                    "bend": 1.0, "gravity": 1.0, "collision": 1.0,
                                    "anchor": 1.0}, collision_stiffness=SIM_COLLISION,
                        visibility="by_category")
STAGE_B = StageSettings(400, 1e-4, {"cd": 1.0, "normal": 2.0, "strain": 0.2, "bend": 5.0,
                                    "gravity": 1.0, "collision": 1.0, "anchor": 1.0},
                        collision_stiffness=SIM_COLLISION, visibility="by_category",
                        lr_by_category=tuple(CATEGORY_STAGE_B_LR.items()), start="by_category",
                        weights_by_category=tuple((c, tuple(w.items()))
                                                  for c, w in CATEGORY_STAGE_B_WEIGHTS.items()))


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


def _physics(x, cloth, collider, stiffness: float = 2500.0, margin: float = 2e-3):
    import sim

    return sim.physics_energy(x, cloth, collider, margin=margin, collision_stiffness=stiffness)


class _Problem:
    """What every iteration of both stages needs: the image target, the physics, visibility."""

    def __init__(self, obs: Observation, garment) -> None:
        self.obs = obs
        self.target = ImageTarget.from_maps(obs.normal_map, obs.mask)
        self.faces = torch.from_numpy(np.asarray(garment.faces, np.int64))
        self.cloth = garment.cloth()
        self.collider = obs.body.collider(query_radius=0.05)
        self.body_arrays = (np.asarray(obs.body.vertices), np.asarray(obs.body.faces))
        self.dm_inv = self.cloth.dm_inv.to(torch.float64)
        self.crush_scale = (self.cloth.rest_area.to(torch.float64)
                            * self.cloth.material.mu * self.cloth.material.thickness)
        """A_f mu h [J] of each face: what a fully crushed face costs in the ``crush`` term."""
        self.anchor: torch.Tensor | None = None
        """D's raw prediction (V, 3): where the ``anchor`` term holds the hidden vertices."""
        self.collision = (2500.0, 2e-3)
        """(kappa, eps) of the collision term; each stage sets its own."""
        self.visibility = ("two_layers", 0.0)
        """:attr:`StageSettings.visibility` and its tolerance; each stage sets its own."""

    def use(self, settings: StageSettings) -> None:
        """Take a stage's collision term and visibility rule."""
        self.collision = (settings.collision_stiffness, settings.margin)
        self.visibility = (settings.visibility, settings.visibility_tolerance)

    def loss(self, x: np.ndarray, settings: StageSettings) -> float:
        """``settings``' total loss at ``x`` (no gradient)."""
        self.use(settings)
        with torch.no_grad():
            return float(_total(self.terms(torch.from_numpy(np.asarray(x, np.float64))),
                                settings.weights))

    def terms(self, x: torch.Tensor) -> dict:
        from ..render import visible_faces

        xn = x.detach().numpy()
        rule, tolerance = self.visibility
        if rule not in ("two_layers", "front", "front_mask"):  # by_category resolved by fit
            raise ValueError(f"visibility: expected one of {VISIBILITY}, got {rule!r}")
        front = rule != "two_layers"
        visible = visible_faces((xn, self.faces.numpy()), self.body_arrays, self.obs.camera,
                                front=front, garment_offset=tolerance if front else 0.0,
                                mask=self.obs.mask if rule == "front_mask" else None)
        out = image_losses(x, self.faces, visible, self.obs.camera, self.target)
        if self.anchor is not None:
            hidden = torch.ones(len(xn), dtype=torch.bool)
            hidden[self.faces[torch.from_numpy(visible)].reshape(-1)] = False
            # mean squared move of the hidden vertices from D's prediction [cm^2]
            move = ((x - self.anchor)[hidden] * 100.0) ** 2
            out["anchor"] = move.sum(1).mean() if bool(hidden.any()) else x.sum() * 0
        out["crush"] = crush_energy(x, self.faces, self.dm_inv, self.crush_scale,
                                    stretch=CRUSH_STRETCH)
        out["contact"] = contact_energy(x, self.collider)
        phys = _physics(x, self.cloth, self.collider, *self.collision)
        out.update({k: phys[k] for k in ("strain", "bend", "gravity", "collision")})
        return out


CRUSH_STRETCH = 0.5
"""The ``crush`` term starts where a face is compressed below this fraction of its pattern
length in some direction (its smaller principal stretch)."""


def crush_energy(x: torch.Tensor, faces: torch.Tensor, dm_inv: torch.Tensor,
                 scale: torch.Tensor, stretch: float = CRUSH_STRETCH) -> torch.Tensor:
    """A barrier against crushed triangles [J]: sum_f scale_f (1 - l_f / s^2)^2 over the faces
    whose smaller squared principal stretch l_f (the smaller eigenvalue of F^T F, F = Ds Dm^-1)
    is under s^2, s = ``stretch``. It grows to ``scale_f`` as a face is crushed to a line (or
    to a point). StVK's membrane energy is bounded there (about mu h A / 3 a crushed direction)
    and falls again as a face inverts, so alone it lets stage B fold triangles flat."""
    p = x[faces]
    ds = torch.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], dim=2)  # (F, 3, 2)
    f = ds @ dm_inv
    c = f.transpose(1, 2) @ f  # (F, 2, 2)
    tr = c[:, 0, 0] + c[:, 1, 1]
    det = c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] * c[:, 1, 0]
    disc = torch.sqrt(torch.clamp(tr * tr - 4.0 * det, min=0.0) + 1e-20)
    smallest = 0.5 * (tr - disc)
    short = torch.relu(1.0 - smallest / stretch**2)
    return (scale * short * short).sum()


CONTACT_GAP = 2.5e-3
"""Where the ``contact`` term pulls cloth near the body to [m]: just outside the simulator's
contact distance (2 mm), at which the simulated garments' resting vertices sit."""
CONTACT_BAND = (0.01, 0.02)
"""Cloth nearer the body than the first distance [m] is pulled with the full weight, the pull
falling to 0 at the second; farther cloth is not pulled."""


def contact_energy(x: torch.Tensor, collider, gap: float = CONTACT_GAP,
                   band: tuple = CONTACT_BAND) -> torch.Tensor:
    """Mean over the vertices of w_i (d_i - gap)^2 [cm^2] for those farther than ``gap`` from
    the body (signed distance d_i), w_i 1 within ``band[0]`` and falling linearly to 0 at
    ``band[1]``: cloth near the body is drawn onto it, where a draped garment rests (on 10
    unseen jackets 40% of the true garments' vertices lie within 5 mm of the body, most of them
    at the simulator's contact distance, and 32% of their fits'). d_i is linearised about the
    current positions along the distance's gradient (:meth:`sim.Collider.distance_and_normal`):
    the gradient is exact for a fixed nearest face; w_i carries none."""
    xd = x.detach().to(torch.float64)
    d, grad = collider.distance_and_normal(xd)
    near, far = band
    w = torch.clamp((far - d) / (far - near), 0.0, 1.0) * (d > gap)
    lin = d + ((x - xd) * grad).sum(1)
    gap_cm = torch.relu(lin - gap) * 100.0
    return (w * gap_cm * gap_cm).mean()


def _total(terms: dict, weights: dict) -> torch.Tensor:
    return sum(terms[k] * w for k, w in weights.items() if k in terms)


def _run_stage(name: str, params, positions_fn, problem: _Problem, settings: StageSettings,
               extra=None, progress: bool = True) -> StageResult:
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


SETTLE_FRAMES = 250
"""Most frames :func:`settle` simulates (150 until the at-rest check: then a swinging skirt's
fit reached 150 still moving 2.4 mm in 10 frames of ``still``, and came to rest in 250)."""
SETTLE_TOL = 1e-4
"""Settling stops once a frame moves no vertex more than this [m]."""
SETTLE_DAMPING = 10.0
"""Velocity damping [1/s] while settling (the simulator's default is 0.5): near critical for a
loose panel's swing, so it comes to rest in about 40 frames instead of 110 (docs/FIT.md). Damping
changes the path, not the equilibrium."""


RESCALE_RANGE = (0.8, 1.0)
"""Bounds of :func:`rescale_pattern`'s factors: it only shortens. A fit that stretches the
pattern is what cloth under tension does (the factory's true garments are stretched up to x1.16
at the median); widening the pattern to it made one shirt loose, slower to settle (102 frames)
and further from the truth (CD 0.080 -> 0.135)."""


def pattern_stretch(garment, x: np.ndarray) -> np.ndarray:
    """Area-weighted median stretch of the state ``x`` (V, 3) along the pattern's two axes:
    (2,), the lengths of the deformation gradient's columns (1: at the pattern's length)."""
    p = np.asarray(x, np.float64)[garment.faces]
    ds = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)
    c = np.asarray(garment.face_uv, np.float64)
    dm = np.stack([c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]], axis=2)
    f = ds @ np.linalg.inv(dm)
    area = 0.5 * np.abs(np.linalg.det(dm))
    out = []
    for col in range(2):
        s = np.linalg.norm(f[:, :, col], axis=1)
        order = np.argsort(s)
        cum = np.cumsum(area[order])
        out.append(s[order][min(np.searchsorted(cum, 0.5 * cum[-1]), len(s) - 1)])
    return np.asarray(out)


def rescale_pattern(garment, x: np.ndarray):
    """The garment with its pattern scaled along both axes by the fit's median stretch
    (:func:`pattern_stretch`, clipped to :data:`RESCALE_RANGE`), so that the fitted state ``x``
    is at the pattern's length on average; and the factors (2,).

    ISP's pattern comes from the latent fitted to D's occupancy and is never refined against the
    image; on unseen shirts it was 4-8 cm too long, the fit squeezed it into the image and
    settling let it hang below it (docs/FIT.md)."""
    from dataclasses import replace

    from ..pattern.pattern import Panel

    k = np.clip(pattern_stretch(garment, x), *RESCALE_RANGE)
    pattern = garment.pattern
    panels = tuple(Panel(q.name, q.outline * k, q.labels, q.side) for q in pattern.panels)
    return replace(garment, uv=garment.uv * k, face_uv=garment.face_uv * k,
                   pattern=replace(pattern, panels=panels)), k


FLATTEN_ITERATIONS = 30
"""Local-global iterations of :func:`flatten_pattern`."""
WAISTBAND_GRIP = 0.97
"""A re-flattened waistband's faces are shrunk to this fraction of the fitted size (each about
its centre), so that the band grips the body as the factory's bands, cut to the body's girth,
do: at the fitted length a skirt's band has no tension and the skirt slid 1-2 cm down while
settling (the demo's scene: settled IoU 0.859 at 1, 0.902 at 0.97, 0.906 at 0.94; docs/FIT.md)."""


def _local_frames(p: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Each 3D triangle of ``p`` (F, 3, 3) laid flat by an isometry, (F, 3, 2): corner 0 at
    the origin, corner 1 on +x, corner 2 on the side of ``sign`` (F,) (+1: counter-clockwise)."""
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    l1 = np.maximum(np.linalg.norm(e1, axis=1), 1e-12)
    x2 = np.einsum("fi,fi->f", e2, e1) / l1
    y2 = np.linalg.norm(np.cross(e1, e2), axis=1) / l1
    out = np.zeros(p.shape[:2] + (2,))
    out[:, 1, 0] = l1
    out[:, 2, 0], out[:, 2, 1] = x2, sign * y2
    return out


def triangle_frames(garment, x: np.ndarray) -> np.ndarray:
    """Each triangle of the state ``x`` (V, 3) laid flat (:func:`_local_frames`, turning as its
    pattern face does): (F, 2, 2), its two edges from corner 0 as columns."""
    d = np.asarray(garment.face_uv, np.float64)
    signed = ((d[:, 1, 0] - d[:, 0, 0]) * (d[:, 2, 1] - d[:, 0, 1])
              - (d[:, 2, 0] - d[:, 0, 0]) * (d[:, 1, 1] - d[:, 0, 1]))
    q = _local_frames(np.asarray(x, np.float64)[garment.faces], np.where(signed < 0, -1.0, 1.0))
    return np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)


def carried_strain(garment, x: np.ndarray, moved: np.ndarray, power: float = 1.0) -> np.ndarray:
    """How each triangle of ``x`` (V, 3) is stretched in ``moved`` (V, 3): (F, 2, 2), the right
    stretch tensor of the map between their flat frames (:func:`triangle_frames`) raised to
    ``power`` (symmetric, in ``x``'s frames; -1: its inverse). A triangle that ``x`` has
    crushed to a line carries none (the identity)."""
    fx = triangle_frames(garment, x)
    line = np.abs(np.linalg.det(fx)) < 1e-14  # twice the area [m^2]: a crushed triangle
    fx[line] = np.eye(2)
    a = triangle_frames(garment, moved) @ np.linalg.inv(fx)
    a[line] = np.eye(2)
    w, v = np.linalg.eigh(np.swapaxes(a, 1, 2) @ a)
    return np.einsum("fik,fk,fjk->fij", v, np.maximum(w, 1e-12) ** (0.5 * power), v)


def hem_prestress(garment, x: np.ndarray, amount: float) -> np.ndarray:
    """A ``prestress`` for :func:`flatten_pattern` (F, 2, 2) that gives the pattern more cloth
    along the hem: each triangle of the fitted state ``x`` (V, 3) stretched by ``1 + amount h``
    along its horizontal tangent (the in-plane direction across world up, +y), ``h`` from 0 at
    the garment's top to 1 at its bottom (the 2nd and 98th percentiles of ``x``'s height), scaled
    by the squared sine of the triangle's tilt from horizontal (a level triangle has no
    horizontal tangent of its own and is left as it is).

    A flared skirt's fitted hem is smooth where the true one is folded, 12-22% shorter along its
    edge: a pattern flattened from it has too little cloth to stand out as far at rest, and the
    settled hem falls inward (docs/FIT.md, "Where the settled skirts lose")."""
    x = np.asarray(x, np.float64)
    faces = np.asarray(garment.faces)
    d = np.asarray(garment.face_uv, np.float64)
    signed = ((d[:, 1, 0] - d[:, 0, 0]) * (d[:, 2, 1] - d[:, 0, 1])
              - (d[:, 2, 0] - d[:, 0, 0]) * (d[:, 1, 1] - d[:, 0, 1]))
    sign = np.where(signed < 0, -1.0, 1.0)
    p = x[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    ax = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-12)
    ay = e2 - np.einsum("fi,fi->f", e2, ax)[:, None] * ax
    ay = sign[:, None] * ay / np.maximum(np.linalg.norm(ay, axis=1, keepdims=True), 1e-12)
    # world up in each triangle's flat frame (:func:`_local_frames`), and across it
    up = np.stack([ax[:, 1], ay[:, 1]], axis=1)
    across = np.stack([-up[:, 1], up[:, 0]], axis=1)
    top, bottom = np.percentile(x[:, 1], [98.0, 2.0])
    h = np.clip((top - p[:, :, 1].mean(axis=1)) / max(top - bottom, 1e-9), 0.0, 1.0)
    return (np.eye(2)[None] + (amount * h)[:, None, None]
            * np.einsum("fa,fb->fab", across, across))


COLLAPSED_AREA = 0.2
"""A fitted triangle with less than this fraction of its pattern area is collapsed
(:func:`collapsed_faces`)."""
COLLAPSED_ANGLE = 10.0
"""... or one with a corner under this many degrees (the priors' meshes: 20 or more)."""


def collapsed_faces(garment, x: np.ndarray, ring: bool = True) -> np.ndarray:
    """The faces (F,) bool that the state ``x`` (V, 3) has collapsed: under
    :data:`COLLAPSED_AREA` of their pattern area or with a corner under :data:`COLLAPSED_ANGLE`;
    with ``ring``, and every face sharing a corner with one (a crushed triangle's corner has
    moved its neighbours too).

    Stage B moves vertices freely, and the membrane energy (StVK) costs little when a triangle
    is crushed, so a fit can fold a few triangles flat (on 11 of 14 unseen skirts, 2-21 of about
    1,400 faces; the thinnest 0.2% of its area). Flattened from such a triangle, the pattern
    gets a sliver that the simulator may not integrate stably at its time step: on one skirt its
    corners jittered 10-50 mm a frame and the garment never came to rest (docs/FIT.md)."""
    p = np.asarray(x, np.float64)[np.asarray(garment.faces)]
    d = np.asarray(garment.face_uv, np.float64)
    area3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    area2 = 0.5 * np.abs((d[:, 1, 0] - d[:, 0, 0]) * (d[:, 2, 1] - d[:, 0, 1])
                         - (d[:, 2, 0] - d[:, 0, 0]) * (d[:, 1, 1] - d[:, 0, 1]))
    cos_max = np.full(len(p), -1.0)
    for k in range(3):
        a, b = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        c = np.einsum("fi,fi->f", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-18)
        cos_max = np.maximum(cos_max, c)
    out = (area3 < COLLAPSED_AREA * area2) | (cos_max > np.cos(np.radians(COLLAPSED_ANGLE)))
    if ring and out.any():
        f = np.asarray(garment.faces)
        out = np.isin(f, f[out]).any(axis=1)
    return out


def flatten_pattern(garment, x: np.ndarray, iterations: int = FLATTEN_ITERATIONS,
                    grip: float = WAISTBAND_GRIP, prestress: np.ndarray | None = None,
                    keep: np.ndarray | None = None):
    """The garment with each panel re-flattened from the fitted state ``x`` (V, 3): new pattern
    coordinates that keep the lengths and angles of ``x``'s triangles as far as a flat panel can
    (as-rigid-as-possible parameterisation: cotangent-weighted local-global iterations started at
    the panel's current coordinates, each panel on its own, its orientation kept), so that the
    fitted shape is close to the simulator's rest; and (2,) the area-weighted median stretch of
    ``x`` against the old pattern (:func:`pattern_stretch`), for the record.

    ISP's pattern comes from the latent fitted to D's occupancy and is never refined against the
    image; settled on its own pattern, a fitted shirt hangs below the image (docs/FIT.md). The
    outlines are carried over by the piecewise-linear map from the old to the new coordinates.
    The faces of a waistband (``face_stiffness`` above 1) are then shrunk by ``grip`` each
    (:data:`WAISTBAND_GRIP`); the outlines keep the flattened band. ``prestress`` (F, 2, 2):
    a linear map applied to each fitted triangle in its own flat frame (:func:`triangle_frames`)
    before the flattening, e.g. :func:`carried_strain`'s inverse: the pattern then comes out
    shorter where the cloth has to be stretched to carry its weight. ``keep`` (F,) bool: faces
    whose target is their current pattern triangle instead of the fitted one (no prestress),
    e.g. :func:`collapsed_faces`: the fit says nothing of their rest metric. A fitted triangle
    crushed to a line (under a millionth of its pattern area) always is one: it has no shape to
    flatten."""
    from dataclasses import replace

    x = np.asarray(x, np.float64)
    faces = np.asarray(garment.faces)
    old = np.asarray(garment.face_uv, np.float64)
    new = old.copy()
    pid = np.asarray(garment.panel_ids)
    p3 = x[faces]
    line = 0.5 * np.linalg.norm(np.cross(p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0]), axis=1) < (
        0.5e-6 * np.abs((old[:, 1, 0] - old[:, 0, 0]) * (old[:, 2, 1] - old[:, 0, 1])
                        - (old[:, 2, 0] - old[:, 0, 0]) * (old[:, 1, 1] - old[:, 0, 1])))
    pattern_shape = line if keep is None else line | np.asarray(keep, bool)
    for p in np.unique(pid):
        sel = np.flatnonzero(pid == p)
        verts, local = np.unique(faces[sel], return_inverse=True)
        tri = local.reshape(-1, 3)
        n = len(verts)
        # the panel's coordinates per vertex (a vertex has one value within a panel)
        u = np.zeros((n, 2))
        u[tri.reshape(-1)] = old[sel].reshape(-1, 2)
        d = old[sel]
        signed = 0.5 * ((d[:, 1, 0] - d[:, 0, 0]) * (d[:, 2, 1] - d[:, 0, 1])
                        - (d[:, 2, 0] - d[:, 0, 0]) * (d[:, 1, 1] - d[:, 0, 1]))
        q = _local_frames(x[faces[sel]], np.where(signed < 0, -1.0, 1.0))
        if prestress is not None:
            # the target triangle: the fitted one mapped by ``prestress`` (F, 2, 2) in its frame
            q = np.einsum("fab,fkb->fka", prestress[sel], q)
        own = pattern_shape[sel]
        q[own] = d[own] - d[own, :1]  # kept at (a translate of) its pattern triangle
        # cotangent weight of each corner's opposite edge (clamped: obtuse corners)
        cot = np.zeros((len(sel), 3))
        for k in range(3):
            a, b = q[:, (k + 1) % 3] - q[:, k], q[:, (k + 2) % 3] - q[:, k]
            cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
            cot[:, k] = np.clip(np.einsum("fi,fi->f", a, b) / np.maximum(cross, 1e-12),
                                1e-3, 1e3)
        lap = np.zeros((n, n))
        for k in range(3):
            i, j, w = tri[:, (k + 1) % 3], tri[:, (k + 2) % 3], 0.5 * cot[:, k]
            np.add.at(lap, (i, j), -w)
            np.add.at(lap, (j, i), -w)
            np.add.at(lap, (i, i), w)
            np.add.at(lap, (j, j), w)
        # vertex 0 held in place by a stiff spring (the panel keeps its place)
        hold = 1e3 * float(np.mean(np.diag(lap)))
        lap[0, 0] += hold
        # and every vertex, very weakly, at its start (a panel in pieces stays solvable)
        weak = 1e-9 * hold
        lap[np.diag_indices(n)] += weak
        chol = np.linalg.cholesky(lap)
        pin = weak * u
        pin[0] += hold * u[0]
        for _ in range(iterations):
            # local: the rotation closest to each triangle's map from its flat 3D shape to u
            du = np.stack([u[tri[:, 1]] - u[tri[:, 0]], u[tri[:, 2]] - u[tri[:, 0]]], axis=2)
            dq = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)
            jac = du @ np.linalg.inv(dq)
            w_, _, vt = np.linalg.svd(jac)
            r = w_ @ vt
            flip = np.linalg.det(r) < 0
            w_[flip, :, 1] *= -1
            r[flip] = w_[flip] @ vt[flip]
            # global: the coordinates whose edges best match the rotated 3D edges
            rhs = np.zeros((n, 2))
            for k in range(3):
                i, j, w = tri[:, (k + 1) % 3], tri[:, (k + 2) % 3], 0.5 * cot[:, k]
                e = np.einsum("fab,fb->fa", r, q[:, (k + 1) % 3] - q[:, (k + 2) % 3])
                np.add.at(rhs, i, w[:, None] * e)
                np.add.at(rhs, j, -w[:, None] * e)
            rhs += pin
            u = np.linalg.solve(chol.T, np.linalg.solve(chol, rhs))
        new[sel] = u[tri]
    uv = np.asarray(garment.uv, np.float64).copy()
    # a vertex's own coordinates come from the corner that held them
    corner = np.linalg.norm(old - uv[faces], axis=2) < 1e-9
    fi, ki = np.nonzero(corner)
    uv[faces[fi, ki]] = new[fi, ki]

    def carry(points: np.ndarray, sel: np.ndarray) -> np.ndarray:
        """Points of the old coordinates of panel faces ``sel`` mapped to the new ones."""
        a = old[sel]
        t = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
        inv = np.linalg.inv(t + 1e-15 * np.eye(2))
        lam = np.einsum("fab,pfb->pfa", inv, points[:, None, :] - a[None, :, 0])
        bary = np.concatenate([1 - lam.sum(2, keepdims=True), lam], axis=2)
        best = np.argmax(bary.min(axis=2), axis=1)
        b = np.clip(bary[np.arange(len(points)), best], 0, None)
        b /= b.sum(1, keepdims=True)
        return np.einsum("pk,pkd->pd", b, new[sel][best])

    panels = []
    for k, q_ in enumerate(garment.pattern.panels):
        name = q_.name
        idx = garment.panel_names.index(name) if name in garment.panel_names else k
        sel = np.flatnonzero(pid == idx)
        if not len(sel):
            panels.append(q_)
        elif q_.curves is not None:
            curves = tuple(carry(c, sel) for c in q_.curves)
            panels.append(replace(q_, outline=np.concatenate([c[:-1] for c in curves]),
                                  curves=curves))
        else:
            outline, labels = _carry_outline(q_, old[sel].reshape(-1, 2),
                                             new[sel].reshape(-1, 2), lambda pts: carry(pts, sel))
            panels.append(replace(q_, outline=outline, labels=labels))
    if garment.face_stiffness is not None and grip != 1.0:
        band = np.asarray(garment.face_stiffness) > 1.0
        centre = new[band].mean(axis=1, keepdims=True)
        new[band] = centre + (new[band] - centre) * grip
    stretch = pattern_stretch(garment, x)
    return replace(garment, uv=uv, face_uv=new,
                   pattern=replace(garment.pattern, panels=tuple(panels))), stretch


def _carry_outline(panel, old: np.ndarray, new: np.ndarray, carry):
    """A panel's outline in new coordinates: each outline segment becomes the new positions of
    the mesh corners that lay on it (``old`` -> ``new``, (N, 2) each), so that the outline stays
    the boundary of the re-flattened faces; labels repeat over a segment's pieces."""
    o = np.asarray(panel.outline, np.float64)
    scale = float(np.ptp(o, axis=0).max())
    points, labels = [], []
    for i in range(len(o)):
        a, b = o[i], o[(i + 1) % len(o)]
        d = b - a
        t = (old - a) @ d / max(float(d @ d), 1e-24)
        off = np.linalg.norm(old - (a + np.clip(t, 0, 1)[:, None] * d), axis=1)
        on = (off < 1e-7 * scale) & (t > 1e-9) & (t < 1 - 1e-9)
        tt, idx = np.unique(np.round(t[on], 12), return_index=True)
        start = np.linalg.norm(old - a, axis=1) < 1e-7 * scale
        points.append(new[np.argmax(start)] if start.any() else carry(a[None])[0])
        points.extend(new[np.flatnonzero(on)[idx]])
        labels.extend([panel.labels[i]] * (1 + len(tt)))
    return np.asarray(points), tuple(labels)


CHECK_FRAMES = 10
"""Frames of the at-rest check ending :func:`settle` (the issue's ``simulate --motion still``)."""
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
    (31 mm per iteration after 1,000 iterations on an unseen shirt) where 15 simulated frames
    came to rest (0.1 mm a frame; docs/FIT.md). Returns (positions, stats): ``frames``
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


REST_MODES = ("flatten", "rescale", "pattern")
"""How :func:`fit` refines the pattern against the fitted state before settling."""


STRAIN_CORRECTIONS = 2
"""Most strain corrections :func:`settle_fitted` tries after settling on a re-flattened pattern."""


def image_score(obs: Observation, faces, weights: dict | None = None):
    """A score of garment states (V, 3) [m] of ``faces``, lower is better: the image terms
    (``cd``, ``normal``) of a stage's loss ``weights`` (stage B's by default), visibility
    recomputed for each state (compared with :func:`mask_score` in ``bench/settle_rest.py``)."""
    from ..render import visible_faces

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


def mask_score(obs: Observation, faces):
    """A score of garment states (V, 3) [m] of ``faces`` for :func:`settle_fitted`, lower is
    better: 1 - IoU between the state's rendered mask (the body in front of it where it is) and
    the input mask. Chosen over the image loss (``cd`` + 2 ``normal``) and the mean distance
    from the fit by measurement (docs/FIT.md, "Strain corrections")."""
    from ..render import render
    from ..synth.factory import GARMENT_DEPTH_OFFSET

    target = np.asarray(obs.mask, bool)
    f = np.asarray(faces, np.int64)

    def score(x) -> float:
        r = render([(np.asarray(x, np.float64), f), obs.body], obs.camera,
                   depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
        m = r.mask(0)
        return 1.0 - float((m & target).sum() / max((m | target).sum(), 1))

    return score


def settle_fitted(garment, x: np.ndarray, body, *, rest: str = "flatten",
                  frames: int = SETTLE_FRAMES, damping: float = SETTLE_DAMPING,
                  corrections: int = STRAIN_CORRECTIONS, score=None,
                  hem_cloth: tuple = (0.0,)):
    """The pattern refined against the fitted state ``x`` by ``rest`` (:data:`REST_MODES`),
    then :func:`settle` on it: (garment with that pattern, settled positions, stats). Stats
    add ``pattern_scale`` (the median stretch of ``x`` against ISP's pattern along its two axes;
    with ``"rescale"``, the factors applied), ``rest``, ``mean_move_m`` (the settled state's mean
    distance from ``x``) and ``corrections`` (those kept).

    A pattern flattened from ``x`` holds ``x`` without tension, so the cloth stretches under its
    weight as it settles and hangs lower than the fit. With ``"flatten"``, up to ``corrections``
    times: the strain the settled state carries (:func:`carried_strain`) is taken out of the
    fitted triangles before flattening again (``prestress``), and the garment settled again from
    ``x``; a correction is kept while it lowers ``score`` (a settled state (V, 3) -> a number;
    :func:`fit` passes :func:`mask_score`; by default the mean distance from ``x``) and comes to
    rest where the one before did; one that comes to rest where the one before did not is kept
    whatever its score. ``frames`` and the other stats of :func:`settle` are the kept
    settling's; ``score`` is the kept state's.

    ``hem_cloth``: with ``"flatten"``, each amount of :func:`hem_prestress` is tried (0: none),
    each with its corrections, and the one whose settled state scores lowest is kept (one that
    comes to rest over one that does not; stats ``hem_cloth``; ``hem_scores``, each amount's).

    If the kept settling did not come to rest and ``x`` has crushed triangles
    (:func:`collapsed_faces`), it is done again with those and their neighbours flattened to
    their pattern shapes (``flatten_pattern(keep=)``), and that one is kept if it is better as
    above (stats ``kept_faces``: how many faces it kept so, 0 if none). Only then: done always,
    on unseen skirts it was about even on average where it changed anything, and left one that
    had come to rest still moving (docs/FIT.md, "Crushed triangles")."""
    if score is None:
        def score(state):
            return float(np.linalg.norm(state - x, axis=1).mean())
    amounts = tuple(float(a) for a in hem_cloth) if rest == "flatten" else (0.0,)
    if not amounts:
        raise ValueError("hem_cloth: expected one or more amounts")
    best, scores = None, []
    for amount in amounts:
        pre = hem_prestress(garment, x, amount) if amount else None
        out = _settle_on(garment, x, body, rest, frames, damping, corrections, score, pre)
        out[2]["hem_cloth"] = float(amount)
        scores.append(round(out[2]["score"], 5))
        if best is None or _better(out[2], out[2]["score"], best[2], best[2]["score"]):
            best = out
    best[2]["hem_scores"] = scores
    best[2]["kept_faces"] = 0
    keep = collapsed_faces(garment, x) if rest == "flatten" else None
    if not best[2]["at_rest"] and keep is not None and keep.any():
        # slivers flattened from crushed triangles can keep the simulator from coming to rest:
        # again with those triangles (and their neighbours) at their pattern shapes
        out = _settle_on(garment, x, body, rest, frames, damping, corrections, score,
                         hem_prestress(garment, x, best[2]["hem_cloth"])
                         if best[2]["hem_cloth"] else None, keep)
        if _better(out[2], out[2]["score"], best[2], best[2]["score"]):
            out[2].update(hem_cloth=best[2]["hem_cloth"], hem_scores=scores,
                          kept_faces=int(keep.sum()))
            best = out
    return best


def _better(stats: dict, score: float, than: dict, than_score: float) -> bool:
    """Whether a settling (its :func:`settle` stats and score) is to be kept over another: one
    that came to rest over one that did not, else the lower score."""
    if stats["at_rest"] != than["at_rest"]:
        return bool(stats["at_rest"])
    return score < than_score


def _settle_on(garment, x, body, rest, frames, damping, corrections, score, pre, keep=None):
    """:func:`settle_fitted` for one starting ``prestress`` ``pre`` (None: none); ``keep``:
    :func:`flatten_pattern`'s."""
    if rest == "flatten":
        base = garment
        garment, scale = flatten_pattern(base, x, prestress=pre, keep=keep)
    elif rest == "rescale":
        garment, scale = rescale_pattern(garment, x)
    elif rest == "pattern":
        scale = pattern_stretch(garment, x)
    else:
        raise ValueError(f"rest {rest!r}: expected one of {', '.join(REST_MODES)}")
    settled, stats = settle(garment, x, body, frames=frames, damping=damping)
    value = score(settled)
    kept = 0
    for _ in range(corrections if rest == "flatten" else 0):
        step = carried_strain(garment, x, settled, power=-1.0)
        pre = step if pre is None else step @ pre
        pre = 0.5 * (pre + np.swapaxes(pre, 1, 2))
        g, _ = flatten_pattern(base, x, prestress=pre, keep=keep)
        s, st = settle(g, x, body, frames=frames, damping=damping)
        v = score(s)
        if not _better(st, v, stats, value):
            break
        garment, settled, stats, value, kept = g, s, st, v, kept + 1
    stats["pattern_scale"] = [round(float(v), 4) for v in scale]
    stats["rest"] = rest
    stats["mean_move_m"] = float(np.linalg.norm(settled - x, axis=1).mean())
    stats["score"] = float(value)
    stats["corrections"] = kept
    return garment, settled, stats


def _stage_b(problem: _Problem, settings: StageSettings, raw: StageResult, a: StageResult,
             stages: dict, progress: bool) -> tuple[StageResult, np.ndarray]:
    """Stage B from where ``settings.start`` says (resolved: not ``by_category``); the result
    (its settings name the start, and with ``lower`` or ``both`` hold each start's loss) and its
    start. With ``both`` the two runs are recorded in ``stages`` as ``vertex_from_raw`` and
    ``vertex_from_finetune``, and the result is the one that ends at the lower loss."""

    def run(x0: np.ndarray) -> StageResult:
        x0 = torch.from_numpy(np.asarray(x0, np.float64))
        offset = torch.zeros_like(x0, requires_grad=True)
        return _run_stage("vertex", [offset], lambda: x0 + offset, problem, settings, None,
                          progress)

    starts = {"finetune": a.positions} if len(a.positions) else {}
    starts["raw"] = raw.positions
    if settings.start == "finetune" or len(starts) == 1:
        key, x0 = next(iter(starts.items()))
        b = run(x0)
        b.settings["start"] = key
        return b, x0
    start_loss = {k: problem.loss(x, settings) for k, x in starts.items()}
    if settings.start == "lower":
        key = min(start_loss, key=start_loss.get)
        b = run(starts[key])
        b.settings.update(start=key, start_loss=start_loss)
        return b, starts[key]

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


def fit(obs: Observation, model, *, stage_a: StageSettings = STAGE_A,
        stage_b: StageSettings = STAGE_B, settle_frames: int = SETTLE_FRAMES,
        settle_damping: float = SETTLE_DAMPING, rest: str = "flatten",
        corrections: int = STRAIN_CORRECTIONS, clearance: float | None = CLEARANCE,
        progress: bool = True) -> FitResult:
    """Fit one image with a :class:`warpgarment.deform.DeformationModel`.

    The result's ``garment`` is the fitted one (after stage B, as the image shows it). After
    stage B the garment is also settled (:func:`settle`, at most ``settle_frames`` frames; 0:
    off) with the simulator and the body held still, so that a simulation started from it does
    not jump: the result's ``settled``, recorded as stage ``settle``. Before settling the pattern is refined
    against the fitted state (``rest``, :data:`REST_MODES`: ``"flatten"`` re-flattens each panel
    from it, :func:`flatten_pattern`; ``"rescale"`` only shortens the pattern to its median
    stretch, :func:`rescale_pattern`; ``"pattern"`` keeps ISP's; :func:`settle_fitted`, with up
    to ``corrections`` strain corrections), and the returned garment keeps that pattern. Stage
    B starts where ``stage_b.start`` says (:attr:`StageSettings.start`; by default from stage
    A's result, and on jackets from it and from the raw prediction both). D's
    prediction is moved ``clearance`` [m] out of the body (``DeformationModel.predict``; None:
    as D puts it)."""
    if rest not in REST_MODES:
        raise ValueError(f"rest {rest!r}: expected one of {', '.join(REST_MODES)}")
    from dataclasses import replace

    stage_a = resolve_category(stage_a, model.category)
    stage_b = resolve_category(stage_b, model.category)
    if stage_b.start not in STAGE_B_STARTS or stage_b.start == "by_category":
        raise ValueError(f"stage B start {stage_b.start!r}: expected one of "
                         f"{', '.join(STAGE_B_STARTS)}")
    t = {"start": time.perf_counter()}
    pred = model.predict(obs.normal_map, obs.mask, obs.body, obs.camera, clearance=clearance)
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
        # the raw prediction is ``predict``'s, moved out of the body; stage A fine-tunes the
        # head from D's own positions, and the anchor holds the hidden vertices there (starting
        # stage A from the moved positions, the move kept as a fixed offset, raised the IoU but
        # ended further from the truth on unseen jackets and skirts: docs/FIT.md)
        raw_x = torch.from_numpy(np.asarray(garment.positions, np.float64))
        raw_terms = problem.terms(raw_x)
        problem.anchor = from_head()
    raw = StageResult("raw", raw_x.numpy().copy(),
                      [{k: float(v) for k, v in raw_terms.items()}])
    a = _run_stage("finetune", list(head.parameters()), from_head, problem, stage_a,
                   occupancy_term, progress)
    t["finetune"] = time.perf_counter()
    stages = {"raw": raw, "finetune": a}
    b, x0 = _stage_b(problem, stage_b, raw, a, stages, progress)
    t["vertex"] = time.perf_counter()
    fitted = b.positions if len(b.positions) else x0
    stages["vertex"] = b
    if settle_frames > 0:
        ts = time.perf_counter()
        garment, settled, stats = settle_fitted(
            garment, fitted, obs.body, rest=rest, frames=settle_frames, damping=settle_damping,
            corrections=corrections, score=mask_score(obs, garment.faces))
        problem.cloth = garment.cloth()
        with torch.no_grad():
            terms = problem.terms(torch.from_numpy(settled))
        stages["settle"] = StageResult("settle", settled, [{
            **{k: float(v) for k, v in terms.items()}, **stats}], 0, time.perf_counter() - ts)
        t["settle"] = time.perf_counter()
    names = list(t)
    seconds = {names[k]: round(t[names[k]] - t[names[k - 1]], 3) for k in range(1, len(t))}
    seconds["total"] = round(t[names[-1]] - t["start"], 3)
    settled = replace(garment, positions=stages["settle"].positions.copy()) \
        if "settle" in stages else None
    return FitResult(replace(garment, positions=np.array(fitted, copy=True)), stages, pred,
                     seconds, settled)
