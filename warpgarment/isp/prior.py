"""ShapePrior: a trained ISP model of one category, loaded from the package's weights.

Dimensions: S = 2 sides (front, back), R lattice resolution, G training garments, Z latent size.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from itertools import product
from pathlib import Path

import numpy as np
import torch

from ..garment import WAISTBAND_STIFFNESS as WAISTBAND
from ..pattern.pattern import FREE
from .data import SIDES, lattice, layout_offsets, to_layout
from .model import ISPConfig, ISPNet

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
SIDE_NAMES = ("front", "back")
"""The panel of each side of a one-panel-per-side prior."""
BEST_CODE_RESOLUTION = 40
"""Lattice on which fit_latent compares the maps with every training code's panels."""
TRACE_RESOLUTION = 128
"""The least lattice resolution a code's panels are traced on (:meth:`ShapePrior.pattern`)."""
TRACE_CELL = 0.011
"""The largest lattice cell [m] a code's panels are traced on: a prior whose domain is wider
than :data:`TRACE_RESOLUTION` such cells (a mixture's) is traced on a finer lattice, so that a
narrow slot (between a trouser's legs) stays open (docs/ISP.md)."""
PROJECTION_REACH = 4.0
"""The longest Newton step [lattice cells] that puts a traced outline point onto a code's zero
level: the traced points lie within a cell of it, and where a code's distance is nearly flat an
unbounded step throws a point metres away, outside the domain the atlas knows (docs/ISP.md)."""
MESH_SIMPLIFY = ((0.0015, 0.3), (0.003, 0.5), (0.006, 0.7))
"""The outline simplifications :meth:`ShapePrior.mesh` tries in turn: (tolerance [m], shortest
edge next to a corner as a share of the mesh spacing)."""
MESH_FALLBACKS = ((True, 0), (False, 0), (True, 3), (False, 3))
"""The tracings :meth:`ShapePrior.mesh` tries in turn, each with every :data:`MESH_SIMPLIFY`:
(projected onto the zero level, the occupancy's opening [cells]). The first meshes every
training code of the shipped priors; the others mesh predictions far from them (docs/ISP.md)."""
PRIOR_CACHE_ENV = "WARPGARMENT_PRIOR_CACHE"
"""The variable naming the folder where a prior's training-code panels are kept between runs
(:meth:`ShapePrior.training_occupancy`; default ``~/.cache/warpgarment/isp``)."""
SEAM_SHARE = 0.5
"""The shortest a seam of a prediction's panels may be, as a share of the same seam on the
training code it is blended toward (:meth:`ShapePrior.mesh_toward`, docs/ISP.md)."""


def seam_lengths(pattern) -> dict[str, float]:
    """Each seam label's length [m] along one of the panels it joins (the longest)."""
    out: dict[str, float] = {}
    for q in pattern.panels:
        seg = np.linalg.norm(np.roll(q.outline, -1, 0) - q.outline, axis=1)
        mine: dict[str, float] = {}
        for lab, length in zip(q.labels, seg):
            if lab not in FREE:
                mine[lab] = mine.get(lab, 0.0) + float(length)
        for lab, length in mine.items():
            out[lab] = max(out.get(lab, 0.0), length)
    return out


def seam_errors(pattern, truth) -> dict[str, float]:
    """Each seam of the true pattern ``truth`` against the same seam of ``pattern``
    (:func:`seam_lengths`): label -> (predicted - true) / true length (-1 where ``pattern``
    lacks it or is None)."""
    have = {} if pattern is None else seam_lengths(pattern)
    return {lab: (have.get(lab, 0.0) - length) / length
            for lab, length in seam_lengths(truth).items() if length > 0}


def _short_seams(pattern, shortest: dict) -> list[str]:
    """The labels of ``shortest`` (label -> [m]) that ``pattern`` lacks or has shorter."""
    have = seam_lengths(pattern) if shortest else {}
    return [lab for lab, least in shortest.items() if have.get(lab, 0.0) < least]


@dataclass(frozen=True)
class Panels:
    """A latent code's panels on a lattice."""

    lattice: np.ndarray
    """UV of each lattice cell [m], (R, R, 2) (row 0 at the top)."""
    sdf: np.ndarray
    """Signed distance to the panel outline [m], negative inside, (S, R, R)."""
    labels: np.ndarray
    """Arg-max seam label, index into ``names``, (S, R, R)."""
    names: tuple[str, ...]

    @property
    def occupancy(self) -> np.ndarray:
        """(S, R, R) bool."""
        return self.sdf < 0


class ShapePrior:
    """The shape prior of a category: panels, rest shape, latent fitting, prototype."""

    def __init__(self, category: str, net: ISPNet, latents: torch.Tensor, labels, domain,
                 prototype: np.ndarray, coverage: np.ndarray, card: dict | None = None) -> None:
        self.category = category
        # a prior is used, not trained: its parameters take no gradient, so fitting a code
        # differentiates the code alone (x0.57-0.64 the time: bench/predict.py)
        self.net = net.eval().requires_grad_(False)
        self._latents = latents.detach().clone()
        self.labels = tuple(labels)
        self.domain = np.asarray(domain, np.float64)
        self._prototype = np.asarray(prototype, np.float32)
        self.coverage = np.asarray(coverage)
        self.card = dict(card or {})
        self._code_occupancy = None

    # -- weights ------------------------------------------------------------------------------

    @classmethod
    def load(cls, category: str, path=None) -> ShapePrior:
        """The shipped prior of ``category`` (or the weights file at ``path``)."""
        from ..io import read_weights

        tensors, meta, card = read_weights(path, weights_dir=WEIGHTS_DIR, category=category,
                                           kind="isp", what="ISP prior", command="train-isp")
        net = ISPNet(ISPConfig(**meta["config"]), len(meta["labels"]))
        net.load_state_dict({k[4:]: v.float() for k, v in tensors.items() if k.startswith("net.")})
        return cls(category, net, tensors["latents"].float(), meta["labels"], meta["domain"],
                   tensors["prototype"].float().numpy(), tensors["coverage"].numpy(), card)

    def save(self, path) -> None:
        """Write the weights (safetensors, atomically) to ``path``."""
        from safetensors.torch import save_file

        from ..io import atomic_path

        tensors = {f"net.{k}": v.detach().contiguous() for k, v in self.net.state_dict().items()}
        tensors["latents"] = self._latents.contiguous()
        tensors["prototype"] = torch.from_numpy(np.ascontiguousarray(self._prototype))
        tensors["coverage"] = torch.from_numpy(np.ascontiguousarray(self.coverage))
        meta = {"category": self.category, "config": self.net.config.to_dict(),
                "labels": list(self.labels), "domain": self.domain.tolist()}
        with atomic_path(Path(path)) as tmp:
            save_file(tensors, str(tmp), metadata={"isp": json.dumps(meta)})

    # -- the model ------------------------------------------------------------------------------

    @property
    def latents(self) -> np.ndarray:
        """The training garments' codes, (G, Z)."""
        return self._latents.numpy().copy()

    @property
    def latent_size(self) -> int:
        return int(self._latents.shape[1])

    def lattice(self, resolution: int) -> np.ndarray:
        """UV of a resolution x resolution lattice over the prior's domain, (R, R, 2)."""
        return lattice(self.domain, resolution)

    def _z(self, z) -> torch.Tensor:
        z = torch.as_tensor(np.asarray(z, np.float32) if not torch.is_tensor(z) else z).float()
        if z.shape != (self.latent_size,):
            raise ValueError(f"z: expected a ({self.latent_size},) latent code, got "
                             f"{tuple(z.shape)}")
        return z

    def sdf(self, side: int, uv: torch.Tensor, z: torch.Tensor):
        """Signed distance (Q,) [m] and label logits (Q, L) of UV points (Q, 2) on a side (0
        front, 1 back); differentiable in z."""
        s, logits = self.net.pattern[side](uv[None], z[None])
        return s[0], logits[0]

    def signed_distance(self, side: int, uv: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Signed distance (Q,) [m] of UV points (Q, 2) on a side, without the labels;
        differentiable in z and uv."""
        return self.net.pattern[side](uv[None], z[None], labels=False)[0][0]

    def atlas(self, side: int, uv: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Rest positions (Q, 3) [m] of UV points (Q, 2) on a side."""
        return self.net.atlas[side](uv[None], z[None])[0]

    def panels(self, z, resolution: int = 256) -> Panels:
        """Signed distance and labels of both sides on a lattice."""
        z = self._z(z)
        grid = self.lattice(resolution)
        uv = torch.from_numpy(grid.reshape(-1, 2)).float()
        sdf, lab = [], []
        with torch.no_grad():
            for side in range(len(SIDES)):
                s, logits = zip(*[self.sdf(side, chunk, z) for chunk in torch.split(uv, 16384)])
                sdf.append(torch.cat(s).numpy().reshape(resolution, resolution))
                lab.append(torch.cat(logits).argmax(-1).numpy().reshape(resolution, resolution))
        return Panels(grid, np.stack(sdf), np.stack(lab), self.labels)

    @property
    def open_front(self) -> bool:
        """Whether the category's front is two halves with an opening between them (the
        jacket: :data:`warpgarment.isp.data.OPEN_FRONT`)."""
        return all(f"opening_{h}" in self.labels for h in "lr")

    @property
    def trace_resolution(self) -> int:
        """The lattice resolution :meth:`pattern` and :meth:`mesh` trace on by default: at least
        :data:`TRACE_RESOLUTION`, with cells of at most :data:`TRACE_CELL`."""
        extent = float(np.ptp(self.domain, axis=0).max())
        return max(TRACE_RESOLUTION, int(np.ceil(extent / TRACE_CELL)))

    def pattern(self, z, resolution: int | None = None, *, tolerance: float = 0.0015,
                min_edge: float = 0.01, project: bool = True, opening: int = 0):
        """The sewing pattern (front and back panels with seam labels, in pattern coordinates)
        of a latent code: outlines simplified to within ``tolerance`` [m], with edges of at
        least ``min_edge`` [m] next to the corners. An open front's two regions become the
        panels ``front_l`` and ``front_r``, moved back from the layout to meet at u = 0. The
        traced outline is moved onto the zero level (:meth:`_project`; ``project=False``: the
        trace at the inside cells' centres as it is); ``opening``: of :func:`~.mesh.trace`;
        ``resolution``: the lattice's (default :attr:`trace_resolution`)."""
        from .mesh import outlines, pattern_from_outlines, trace

        z = self._z(z)
        resolution = resolution or self.trace_resolution
        p = self.panels(z, resolution)
        reach = PROJECTION_REACH * float(np.ptp(self.domain, axis=0).max()) / resolution
        contours, point_labels, sides, names = [], [], [], []
        for side in range(len(SIDES)):
            halves = self.open_front and SIDES[side] == 1
            found = trace(p.occupancy[side], p.lattice, 2, opening) if halves else \
                [trace(p.occupancy[side], p.lattice, opening=opening)]
            if halves:   # front_l lies at u > 0, front_r at u < 0
                found = sorted(found, key=lambda c: -c[:, 0].mean())
            for k, pts in enumerate(found):
                pts = self._project(side, pts, z, reach) if project else \
                    np.asarray(pts, np.float64)
                with torch.no_grad():
                    _, logits = self.sdf(side, torch.from_numpy(pts).float(), z)
                name = ("front_l", "front_r")[k] if halves else SIDE_NAMES[side]
                contours.append(pts - layout_offsets([name])[0])
                point_labels.append(logits.argmax(-1).numpy())
                sides.append(side)
                names.append(name)
        free = "hem" if "hem" in self.labels else \
            next(lab for lab in self.labels if lab.startswith("hem"))
        return pattern_from_outlines(
            self.category, outlines(contours, point_labels, self.labels, free, sides=sides,
                                    tolerance=tolerance, min_edge=min_edge),
            names=names, sides=[SIDES[s] for s in sides])

    def _project(self, side: int, pts: np.ndarray, z: torch.Tensor, reach: float,
                 steps: int = 4) -> np.ndarray:
        """Newton steps of points (C, 2) onto the zero level of a side's signed distance, each
        step at most ``reach`` [m] long (:data:`PROJECTION_REACH`)."""
        x = torch.from_numpy(pts).float()
        for _ in range(steps):
            x = x.detach().requires_grad_(True)
            s = self.signed_distance(side, x, z)
            (g,) = torch.autograd.grad(s.sum(), x)
            step = (s / (g * g).sum(1).clamp_min(1e-6))[:, None] * g
            length = step.norm(dim=1, keepdim=True)
            x = x - torch.where(length > reach, step * (reach / length), step)
        return x.detach().double().numpy()

    def mesh(self, z, resolution: int | None = None, spacing: float = 0.035, *, clear_of=None,
             clearance: float = 0.002, waistband: float | None = WAISTBAND,
             seams: dict | None = None):
        """The sewn garment of a latent code: panels traced at ``resolution`` (default
        :attr:`trace_resolution`), meshed at ``spacing`` [m], sewn by their labels, rest
        positions from the atlas (a seam vertex takes the mean of its two sides'). A
        :class:`warpgarment.garment.Garment`.

        ``clear_of``: a body (the canonical one) the rest positions are pushed out of, to
        ``clearance`` [m] along the body's distance gradient (the atlas is a few mm off where
        the garment touches the body, so without this some vertices start inside it).

        ``waistband``: the stiffness multiplier of the faces along a skirt's or trousers' waist
        edge (:func:`warpgarment.garment.waistband_faces`), as the factory drapes them (None:
        none).

        ``seams``: label -> the shortest length [m] that seam may have (:func:`seam_lengths`);
        panels that lack one of these seams or have it shorter are refused (ValueError): a code
        far from the training codes can label most of a shirt's shoulder line open, and such a
        shirt falls off the body when it settles."""
        from ..garment import Garment, waistband_faces
        from ..pattern.mesh import triangle_angles
        from ..sewing import sew, weld

        z = self._z(z)
        problems = []
        # a traced outline can hold a kink that the mesher cannot mesh within 130 degrees:
        # simplify more coarsely until it sews; then the same without the projection onto the
        # zero level, whose steps can fold an outline onto itself, and with the panels' slivers
        # opened away (both where a code lies far from the training garments); last, a wide
        # prior's code on the coarsest lattice, whose outline holds fewer kinks
        resolutions = ([resolution] if resolution else
                       list(dict.fromkeys((self.trace_resolution, TRACE_RESOLUTION))))
        for res, (project, opening), (tolerance, min_edge) in product(
                resolutions, MESH_FALLBACKS, MESH_SIMPLIFY):
            pattern = self.pattern(z, res, tolerance=tolerance, min_edge=min_edge * spacing,
                                   project=project, opening=opening)
            short = _short_seams(pattern, seams or {})
            if short:   # the labels are the code's: another tracing keeps them
                raise ValueError(f"ISP {self.category}: the predicted panels' "
                                 f"{' and '.join(short)} seam(s) missing or shorter than required")
            try:
                sewing = sew(pattern, spacing)
                break
            except ValueError as exc:
                problems.append(str(exc))
        else:
            raise ValueError(f"ISP {self.category}: the predicted panels could not be sewn: "
                             f"{problems[-1]}")
        x = np.zeros((len(sewing.points), 3))
        point_panel = np.zeros(len(sewing.points), np.int64)
        point_panel[sewing.faces] = sewing.panel_ids[:, None]
        names = tuple(q.name for q in pattern.panels)
        layout = to_layout(sewing.points, point_panel, names)
        vertex_sides = np.array([q.side for q in pattern.panels])[sewing.vertex_panels]
        with torch.no_grad():
            for s, side in enumerate(SIDES):
                sel = vertex_sides == side
                x[sel] = self.atlas(s, torch.from_numpy(layout[sel]).float(), z).numpy()
        pos, faces, face_uv, uv, seam_edges = weld(sewing, x)
        pushed = 0
        if clear_of is not None:
            pos, pushed = push_out(pos, clear_of, clearance)
        report = {"source": "isp", "vertices": len(pos), "faces": len(faces),
                  "pushed_out_of_body": pushed,
                  "largest_angle_pattern_deg": float(triangle_angles(
                      face_uv.reshape(-1, 2), np.arange(3 * len(faces)).reshape(-1, 3)).max())}
        stiffness = None
        if waistband is not None:
            band = waistband_faces(pattern, face_uv, sewing.panel_ids)
            if band.any():
                stiffness = np.where(band, float(waistband), 1.0)
                report["waistband_faces"] = int(band.sum())
        return Garment(category=self.category, faces=faces, uv=uv, face_uv=face_uv,
                       panel_ids=sewing.panel_ids, panel_names=names,
                       seam_edges=seam_edges, rest_positions=pos, positions=pos.copy(),
                       pattern=pattern, report=report, face_stiffness=stiffness)

    # -- fitting and the prototype --------------------------------------------------------------

    def fit_latent(self, occupancy_front, occupancy_back, *, iterations: int = 100,
                   lr: float = 1e-2, points: int = 2048, seed: int = 0,
                   start=None) -> np.ndarray:
        """The latent code whose panels match occupancy maps (paper Eq. 9).

        Args:
            occupancy_front, occupancy_back: (R, R) bool (or probabilities) on
                :meth:`lattice` (R) of this prior.

        Starts from ``start`` (a code, (L,)) where given, else from the training code whose
        panels agree best with the maps, then minimises a hinge on the signed distance's sign
        (inside cells pushed below -1 mm, outside cells above +1 mm) plus a small norm penalty,
        with Adam, on ``points`` cells per side and iteration (half of them within 2 cells of
        the maps' outlines). A code whose panel comes out empty
        on a side (maps with almost no inside there: a weak or failed prediction) cannot be
        meshed; the starting code is returned then.
        """
        occ = [np.asarray(o, np.float32) for o in (occupancy_front, occupancy_back)]
        if occ[0].ndim != 2 or occ[0].shape[0] != occ[0].shape[1] or occ[0].shape != occ[1].shape:
            raise ValueError(f"occupancy: expected two (R, R) maps, got {occ[0].shape} and "
                             f"{occ[1].shape}")
        res = occ[0].shape[0]
        grid = torch.from_numpy(self.lattice(res).reshape(-1, 2)).float()
        target = [torch.from_numpy(o.reshape(-1) > 0.5) for o in occ]
        start = self._best_training_code(occ) if start is None else self._z(start)
        z = start.clone().requires_grad_(True)
        opt = torch.optim.Adam([z], lr=lr)
        gen = torch.Generator().manual_seed(seed)
        bands = [torch.from_numpy(np.flatnonzero(_band(o > 0.5, 2).reshape(-1))) for o in occ]
        margin = 1e-3
        for _ in range(iterations):
            loss = 1e-4 * (z * z).sum()
            for side in range(len(SIDES)):
                idx = torch.randint(len(grid), (points // 2,), generator=gen)
                if len(bands[side]):
                    idx = torch.cat([idx, bands[side][torch.randint(len(bands[side]),
                                                                    (points // 2,),
                                                                    generator=gen)]])
                s = self.signed_distance(side, grid[idx], z)
                sign = torch.where(target[side][idx], 1.0, -1.0)
                loss = loss + torch.relu(sign * s + margin).mean() * 10
            opt.zero_grad()
            loss.backward()
            opt.step()
        coarse = torch.from_numpy(self.lattice(BEST_CODE_RESOLUTION).reshape(-1, 2)).float()
        with torch.no_grad():
            empty = any(not bool((self.signed_distance(side, coarse, z) < 0).any())
                        for side in range(len(SIDES)))
        return (start if empty else z).detach().numpy().copy()

    def mesh_toward(self, z, anchor, steps=(1.0, 0.75, 0.5, 0.25, 0.0), **kwargs):
        """:meth:`mesh` of ``z``, or where its panels cannot be sewn with every seam of the
        anchor at least :data:`SEAM_SHARE` of the anchor's length (a code far from the training
        codes, fitted to a poor prediction, can trace a spike or a reversed corner that no
        simplification removes, or label most of a shoulder line open), of the first code
        ``anchor + t (z - anchor)``, t in ``steps``, that can: (garment, the code meshed).
        ``anchor`` is a training code (:meth:`best_training_code`); the garment's report
        records t as ``latent_blend`` where it is below 1. Where no step has the seams, the
        first that sews at all, its report naming the ``short_seams``. Raises the last failure
        when none sews."""
        z, anchor = self._z(z), self._z(anchor)
        shortest = {lab: SEAM_SHARE * length
                    for lab, length in seam_lengths(self.pattern(anchor)).items()}
        error = None
        for seams in (shortest, None):
            for t in steps:
                code = anchor + float(t) * (z - anchor)
                try:
                    garment = self.mesh(code, seams=seams, **kwargs)
                except ValueError as exc:
                    error = exc
                    continue
                if t < 1:
                    garment.report["latent_blend"] = float(t)
                if seams is None:
                    garment.report["short_seams"] = _short_seams(garment.pattern, shortest)
                return garment, code.detach().numpy().copy()
        raise error

    def best_training_code(self, occupancy_front, occupancy_back) -> np.ndarray:
        """The training code whose panels agree best (IoU on a coarse lattice) with occupancy
        maps (R, R) on :meth:`lattice`: :meth:`fit_latent`'s start."""
        occ = [np.asarray(o, np.float32) for o in (occupancy_front, occupancy_back)]
        return self._best_training_code(occ).detach().numpy().copy()

    def _best_training_code(self, occ) -> torch.Tensor:
        """The training code whose panels (on a coarse lattice) agree best with the maps."""
        res = BEST_CODE_RESOLUTION
        small = np.stack([cv2_resize(o, res).reshape(-1) > 0.5 for o in occ])   # (S, res^2)
        codes = self.training_occupancy()                                       # (G, S, res^2)
        inter = (codes & small[None]).sum((1, 2))
        union = (codes | small[None]).sum((1, 2))
        return self._latents[int(np.argmax(inter / np.maximum(union, 1)))]

    def training_occupancy(self) -> np.ndarray:
        """Every training code's panels on the :data:`BEST_CODE_RESOLUTION` lattice: (G, S,
        R^2) bool, the start of :meth:`fit_latent`. Made once (every code through the network)
        and kept in :func:`prior_cache_dir` under a hash of the weights, so that the next
        process reads it back (docs/ISP.md)."""
        if self._code_occupancy is not None:
            return self._code_occupancy
        res = BEST_CODE_RESOLUTION
        shape = (len(self._latents), len(SIDES), res * res)
        digest = hashlib.sha256(repr((res, shape, self.domain.tolist())).encode())
        for name, value in sorted(self.net.state_dict().items()):
            digest.update(name.encode())
            digest.update(value.detach().contiguous().numpy().tobytes())
        digest.update(self._latents.contiguous().numpy().tobytes())
        path = prior_cache_dir() / f"{self.category}-codes-{digest.hexdigest()[:24]}.npy"
        table = _read_bits(path, shape)
        if table is None:
            grid = torch.from_numpy(self.lattice(res).reshape(-1, 2)).float()
            with torch.no_grad():
                table = np.stack([
                    np.stack([(self.signed_distance(side, grid, z) < 0).numpy()
                              for side in range(len(SIDES))]) for z in self._latents])
            _write_bits(path, table)
        self._code_occupancy = table
        return table

    def prototype(self) -> tuple[np.ndarray, np.ndarray]:
        """The maximum-coverage map (paper Eq. 5): per lattice point and side, the mean rest
        position over the training garments whose panels cover it, (S, R, R, 3) [m], with the
        lattice (R, R, 2). Points no garment covers take the nearest covered point's value."""
        return self._prototype.copy(), self.lattice(self._prototype.shape[1])


def prior_cache_dir() -> Path:
    """Where priors keep their training codes' panels: ``$WARPGARMENT_PRIOR_CACHE``, else
    ``~/.cache/warpgarment/isp``."""
    env = os.environ.get(PRIOR_CACHE_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "warpgarment" / "isp"


def _read_bits(path: Path, shape: tuple) -> np.ndarray | None:
    """A bool array of ``shape`` packed in an ``.npy`` file (no pickles), or None where the
    file is missing or is not such an array (it is then made again)."""
    try:
        packed = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    size = int(np.prod(shape))
    if not isinstance(packed, np.ndarray) or packed.dtype != np.uint8 or \
            packed.shape != ((size + 7) // 8,):
        return None
    return np.unpackbits(packed, count=size).astype(bool).reshape(shape)


def _write_bits(path: Path, table: np.ndarray) -> None:
    """Keep a bool array packed in ``path``, written to a temporary name and moved into
    place; a folder that cannot be written only costs the next process the work again."""
    from ..io import atomic_path

    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.save(f, np.packbits(table.reshape(-1)))
    except OSError:
        pass


def push_out(points: np.ndarray, body, clearance: float = 0.002, steps: int = 3):
    """Points (P, 3) moved out of a body to ``clearance`` [m] along the gradient of its signed
    distance (central differences, 1 mm): (points, how many moved)."""
    collider = body.collider(query_radius=0.1)
    x = np.asarray(points, np.float64).copy()
    moved = np.zeros(len(x), bool)
    h = 1e-3
    for _ in range(steps):
        d = np.asarray(collider.signed_distance(x), np.float64)
        near = np.flatnonzero(d < clearance - 1e-5)
        if len(near) == 0:
            break
        grad = np.zeros((len(near), 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            grad[:, k] = (np.asarray(collider.signed_distance(x[near] + e)) -
                          np.asarray(collider.signed_distance(x[near] - e))) / (2 * h)
        grad /= np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-9)
        x[near] += (clearance - d[near])[:, None] * grad
        moved[near] = True
    return x, int(moved.sum())


def _band(mask: np.ndarray, width: int) -> np.ndarray:
    """Cells within ``width`` cells of a mask's outline."""
    import cv2

    m = mask.astype(np.uint8)
    k = np.ones((2 * width + 1, 2 * width + 1), np.uint8)
    return cv2.dilate(m, k).astype(bool) & ~cv2.erode(m, k).astype(bool)


def cv2_resize(image: np.ndarray, size: int) -> np.ndarray:
    import cv2

    return cv2.resize(np.asarray(image, np.float32), (size, size), interpolation=cv2.INTER_AREA)
