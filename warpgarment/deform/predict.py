"""DeformationModel: a trained D of one category with its shape prior, and what it predicts from
one image.

``predict`` runs the whole chain of the published method's initialisation: encode the images,
evaluate D over the prior's UV lattice at the skinned prototype, fit the ISP latent to the
predicted occupancy, mesh and sew those panels, and evaluate D again at the mesh's vertices for
the deformed garment (rest and deformed share the topology). The fitter fine-tunes ``net.head``
on the cached point features of :meth:`garment_points`.

Dimensions: S = 2 sides, R lattice resolution, Q points, V garment vertices.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from ..isp.data import SIDES, to_layout
from .data import GRID, bilinear_map, canonical_field, input_images, normalised_pixels
from .model import DeformConfig, DeformNet

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
CLEARANCE = 0.002
"""How far [m] ``predict`` moves the garment's vertices out of the body (the collision term's
margin): D puts cloth a few mm inside the body where it is tight, and the body then shows
through the garment (docs/DEFORM.md, "Clear of the body")."""


@dataclass
class Points:
    """UV points of a garment (or a lattice) ready for D: per point its vertex (or -1), its UV
    and side, its skinned prototype position in the camera frame and its projections."""

    vertex: np.ndarray          # (Q,) int64
    uvs: torch.Tensor           # (1, Q, 3): u, v [m], side +-1
    skin: torch.Tensor          # (1, Q, 3) [m], camera frame
    pix_front: torch.Tensor     # (1, Q, 2) normalised pixels
    pix_back: torch.Tensor      # (1, Q, 2)


@dataclass
class Prediction:
    """What D predicts from one image."""

    lattice: np.ndarray
    """UV of the lattice [m], (R, R, 2)."""
    occupancy: np.ndarray
    """Probability that the garment covers each lattice point, (S, R, R)."""
    positions: np.ndarray
    """Predicted 3D point at each lattice point, world frame [m], (S, R, R, 3)."""
    latent: np.ndarray
    """The ISP latent fitted to the occupancy, (Z,)."""
    garment: object
    """The sewn garment (:class:`warpgarment.garment.Garment`): rest state from ISP, deformed
    positions from D."""
    points: Points
    """The garment's points (for fine-tuning the head)."""
    features: torch.Tensor = field(repr=False)
    """Cached point features of ``points`` (1, Q, 3F), no gradient."""
    lattice_points: Points = field(repr=False)
    """Both sides' lattice points (the occupancy maps' points)."""
    lattice_features: torch.Tensor = field(repr=False)
    """Their cached features (1, 2 R^2, 3F)."""
    seconds: dict = field(default_factory=dict)
    cleared: int = 0
    """How many garment vertices were moved out of the body (``predict``'s ``clearance``)."""


@dataclass(frozen=True)
class Prototype:
    """The prototype map D's displacements start from (paper Eq. 5): per side and lattice point
    of ``domain`` a rest position on the canonical body."""

    maps: np.ndarray
    """(S, R, R, 3) [m]."""
    domain: np.ndarray
    """(2, 2): the lattice's UV box, low and high corners [m]."""

    @classmethod
    def of(cls, prior) -> Prototype:
        return cls(prior.prototype()[0], np.asarray(prior.domain, np.float64))

    def at(self, side: int, uv: np.ndarray) -> np.ndarray:
        """Rest positions (Q, 3) at UVs (Q, 2) of side index ``side``."""
        return bilinear_map(self.maps[side], self.domain, uv)


class DeformationModel:
    """A trained D with its category's shape prior.

    D predicts displacements from the prototype it was trained with, which it carries in its
    weights (``prototype``): a shape prior trained again later (another prototype) meshes D's
    predicted occupancy without changing what D's positions mean. Weights written before D
    carried one take the prior's."""

    def __init__(self, category: str, net: DeformNet, prior, card: dict | None = None,
                 prototype: Prototype | None = None) -> None:
        self.category = category
        self.net = net.eval()
        self.prior = prior
        self.card = dict(card or {})
        self.prototype = prototype if prototype is not None else Prototype.of(prior)
        self._lattice_bindings: dict[int, object] = {}

    # -- weights ------------------------------------------------------------------------------

    @classmethod
    def load(cls, category: str, path=None, *, prior=None) -> DeformationModel:
        """The shipped D of ``category`` (or the weights at ``path``) with the category's shipped
        shape prior (or ``prior``)."""
        from ..io import read_weights
        from ..isp import ShapePrior

        tensors, meta, card = read_weights(path, weights_dir=WEIGHTS_DIR, category=category,
                                           kind="deform", what="D model", command="train-deform")
        net = DeformNet(DeformConfig(**meta["config"]))
        maps = tensors.pop(PROTOTYPE_KEY, None)
        prototype = None if maps is None else Prototype(
            maps.double().numpy(), np.asarray(meta["prototype_domain"], np.float64))
        net.load_state_dict({k: v.float() for k, v in tensors.items()})
        return cls(category, net, prior if prior is not None else ShapePrior.load(category), card,
                   prototype)

    def save(self, path) -> None:
        """The weights (half precision, safetensors, atomically) at ``path``, with the
        prototype."""
        save_weights(self.net, self.category, path, self.prototype)

    # -- points -------------------------------------------------------------------------------

    def lattice_points(self, body, camera, resolution: int = GRID) -> Points:
        """Both sides' lattice points of the prior's domain, at the skinned prototype."""
        if resolution not in self._lattice_bindings:
            from .data import prototype_binding

            self._lattice_bindings[resolution] = prototype_binding(self.prior, resolution,
                                                                   self.prototype)
        uv = self.prior.lattice(resolution).reshape(-1, 2)
        q = len(uv)
        uvs = np.concatenate([np.c_[uv, np.full(q, s)] for s in SIDES])
        posed = self._lattice_bindings[resolution].pose(body)
        return _points(np.full(2 * q, -1), uvs, posed, camera)

    def garment_points(self, garment, body, camera) -> Points:
        """One point per (vertex, side) of a garment's face corners: a seam vertex is on both
        sides and gets both sides' predictions averaged."""
        sides = np.array([SIDES[0] if n.startswith("front") else SIDES[1]
                          for n in garment.panel_names])
        corner_side = np.repeat(sides[garment.panel_ids], 3)
        corner_vertex = garment.faces.reshape(-1)
        corner_uv = to_layout(garment.face_uv, garment.panel_ids,
                              garment.panel_names).reshape(-1, 2)
        key = corner_vertex * 2 + (corner_side < 0)
        _, first = np.unique(key, return_index=True)
        vertex, side, uv = corner_vertex[first], corner_side[first], corner_uv[first]
        rest = np.zeros((len(first), 3))
        for s, sd in enumerate(SIDES):
            sel = side == sd
            rest[sel] = self.prototype.at(s, uv[sel])
        posed = canonical_field().bind(rest).pose(body)
        return _points(vertex, np.c_[uv, side], posed, camera)

    # -- prediction ---------------------------------------------------------------------------

    def encode(self, normal_map, mask, body, camera):
        """Feature pyramids of one image (no gradient)."""
        from ..render import body_maps

        maps = body_maps(body, camera).stacked()
        images = input_images(np.asarray(normal_map, np.float32), np.asarray(mask, bool), maps,
                              self.net.config.image_size)
        with torch.no_grad():
            return self.net.encode(torch.from_numpy(images)[None])

    def features(self, pyramids, points: Points) -> torch.Tensor:
        with torch.no_grad():
            return self.net.point_features(pyramids, points.pix_front, points.pix_back)

    def evaluate(self, features, points: Points):
        """(occupancy logit (Q,), position (Q, 3), camera frame) of points; differentiable in the
        head's parameters."""
        logit, disp = self.net.head(features, points.uvs, points.skin)
        return logit[0], (points.skin + disp)[0]

    def predict(self, normal_map, mask, body, camera, *, resolution: int = GRID,
                latent_iterations: int = 50, latent_points: int = 1024,
                clearance: float | None = CLEARANCE) -> Prediction:
        """D's prediction from one image: ``normal_map`` (H, W, 3) camera-frame normals,
        ``mask`` (H, W) bool, the posed ``body`` and the ``camera``. The garment's vertices are
        then moved out of the body to ``clearance`` [m] along its distance gradient (None: as D
        puts them)."""
        import time

        from ..render import Camera

        if not isinstance(camera, Camera):
            raise ValueError(f"camera: expected a Camera, got {type(camera).__name__}")
        n = np.asarray(normal_map)
        m = np.asarray(mask)
        if n.ndim != 3 or n.shape[2] != 3 or m.shape != n.shape[:2]:
            raise ValueError(f"normal_map {n.shape} and mask {m.shape}: expected (H, W, 3) and "
                             "(H, W)")
        if m.shape != (camera.height, camera.width):
            raise ValueError(f"mask {m.shape}: the camera is {camera.height} x {camera.width}")
        t = {"start": time.perf_counter()}
        pyramids = self.encode(n, m, body, camera)
        t["encode"] = time.perf_counter()
        lat = self.lattice_points(body, camera, resolution)
        lat_feats = self.features(pyramids, lat)
        with torch.no_grad():
            logit, pos = self.evaluate(lat_feats, lat)
        occ = torch.sigmoid(logit).numpy().reshape(len(SIDES), resolution, resolution)
        world = camera_to_world(camera, pos.numpy()).reshape(len(SIDES), resolution, resolution, 3)
        t["lattice"] = time.perf_counter()
        z = self.prior.fit_latent(occ[0], occ[1], iterations=latent_iterations,
                                  points=latent_points)
        t["latent"] = time.perf_counter()
        # a code fitted to a poor prediction may not sew: move it toward the training code
        # the occupancy agrees with best until it does
        garment, z = self.prior.mesh_toward(z, self.prior.best_training_code(occ[0], occ[1]))
        t["mesh"] = time.perf_counter()
        pts = self.garment_points(garment, body, camera)
        feats = self.features(pyramids, pts)
        with torch.no_grad():
            _, gpos = self.evaluate(feats, pts)
        positions = vertex_positions(pts, camera_to_world(camera, gpos.numpy()),
                                     garment.vertex_count)
        t["garment"] = time.perf_counter()
        cleared = 0
        if clearance is not None:
            from ..isp.prior import push_out

            positions, cleared = push_out(positions, body, clearance)
            t["clear"] = time.perf_counter()
        garment = replace(garment, positions=positions)
        names = list(t)
        seconds = {names[k]: round(t[names[k]] - t[names[k - 1]], 3) for k in range(1, len(t))}
        seconds["total"] = round(t[names[-1]] - t["start"], 3)
        return Prediction(self.prior.lattice(resolution), occ, world, z, garment, pts, feats,
                          lat, lat_feats, seconds, cleared)


def vertex_positions(points: Points, positions: np.ndarray, vertex_count: int) -> np.ndarray:
    """Per-vertex mean of the points' positions (Q, 3) -> (V, 3)."""
    out = np.zeros((vertex_count, 3))
    count = np.zeros(vertex_count)
    np.add.at(out, points.vertex, positions)
    np.add.at(count, points.vertex, 1)
    return out / np.maximum(count, 1)[:, None]


def camera_to_world(camera, x_cam: np.ndarray) -> np.ndarray:
    """Points in ``camera``'s frame [m], (..., 3), in the world frame [m]."""
    return np.asarray(x_cam, np.float64) @ camera.rotation.T + np.asarray(camera.target)


def _points(vertex, uvs, posed, camera) -> Points:
    back = camera.turned()

    def f(a):
        return torch.from_numpy(np.asarray(a, np.float32))[None]

    return Points(np.asarray(vertex, np.int64), f(uvs), f(camera.to_camera(posed)),
                  f(normalised_pixels(camera, posed)), f(normalised_pixels(back, posed)))


PROTOTYPE_KEY = "prototype"
"""The weights file's tensor holding the prototype (float32, (S, R, R, 3))."""


def save_weights(net: DeformNet, category: str, path, prototype: Prototype | None = None) -> None:
    """D's weights in half precision and the prototype it was trained with in single precision
    (safetensors, written atomically)."""
    from safetensors.torch import save_file

    from ..io import atomic_path

    tensors = {k: v.detach().half().contiguous() for k, v in net.state_dict().items()}
    meta = {"category": category, "config": net.config.to_dict()}
    if prototype is not None:
        tensors[PROTOTYPE_KEY] = torch.from_numpy(
            np.ascontiguousarray(prototype.maps, np.float32))
        meta["prototype_domain"] = np.asarray(prototype.domain, np.float64).tolist()
    with atomic_path(Path(path)) as tmp:
        save_file(tensors, str(tmp), metadata={"deform": json.dumps(meta)})
