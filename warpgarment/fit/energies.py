"""The fitter's loss at one state of the garment: the image terms (:mod:`.losses`), the physics
energy (Warp kernels, :func:`sim.physics_energy`), the anchor that holds the hidden vertices at
D's prediction, and two barriers of the fitter's own (:func:`crush_energy`,
:func:`contact_energy`). All in torch, float64, with exact gradients.

Dimensions: V vertices, F faces.
"""

from __future__ import annotations

import numpy as np
import torch

from .losses import ImageTarget, image_losses
from .observation import Observation
from .settings import VISIBILITY, StageSettings


def physics(x, cloth, collider, stiffness: float = 2500.0, margin: float = 2e-3):
    """:func:`sim.physics_energy`'s terms (strain, bend, gravity, collision) at ``x`` (V, 3)."""
    import sim

    return sim.physics_energy(x, cloth, collider, margin=margin, collision_stiffness=stiffness)


class Problem:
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
            return float(total(self.terms(torch.from_numpy(np.asarray(x, np.float64))),
                                settings.weights))

    def terms(self, x: torch.Tensor) -> dict:
        """Every loss term (:data:`~warpgarment.fit.settings.WEIGHT_TERMS`) at ``x`` (V, 3)
        [m], as scalars with gradients to ``x``; the visible faces under the stage's rule."""
        from ..render import visible_faces

        xn = x.detach().numpy()
        rule, tolerance = self.visibility
        if rule not in VISIBILITY:
            raise ValueError(f"visibility: expected one of {VISIBILITY}, got {rule!r}")
        front = rule == "front"
        visible = visible_faces((xn, self.faces.numpy()), self.body_arrays, self.obs.camera,
                                front=front, garment_offset=tolerance if front else 0.0)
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
        phys = physics(x, self.cloth, self.collider, *self.collision)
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


def total(terms: dict, weights: dict) -> torch.Tensor:
    """The weighted sum of ``terms`` (name -> scalar) by ``weights`` (name -> weight)."""
    return sum(terms[k] * w for k, w in weights.items() if k in terms)

