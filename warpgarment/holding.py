"""Cloth in a body's hands: a motion's holds (:class:`~warpgarment.body.motion.Hold`) carried
out on a simulator, for the data factory and ``warpgarment simulate`` alike."""

from __future__ import annotations

import numpy as np

from .body.types import PART_NAMES
from .geometry import rigid_fit

HOLD_CLEARANCE = 0.004
"""Least distance [m] from the body of the cloth a hand takes: cloth pressed against the hand
(or caught between it and the thigh) is left free, the contact keeps it out."""


class Holding:
    """Steps a simulator through a motion's bodies, frame 0 being the motion's start: at a
    hold's frame the cloth within its radius of its body part's centre, and at least
    :data:`HOLD_CLEARANCE` clear of the body, is pinned, and moves rigidly with the part from
    then on (the simulator is made again with the pins, its state, velocity, frame length and
    precision kept, its other settings the defaults, as the factory's and ``simulate``'s are).
    Without holds it steps the simulator as it is."""

    def __init__(self, holds, parts: np.ndarray, fps: float) -> None:
        self.parts = np.asarray(parts)
        self.starts: dict[int, list] = {}
        for h in holds:
            self.starts.setdefault(int(round(h.time * fps)), []).append(h)
        self.held: dict = {}  # vertex -> (its position when taken, the part, the part then)

    def _part(self, vertices, part: str) -> np.ndarray:
        return vertices[self.parts == PART_NAMES.index(part)]

    def step(self, s, k: int, body):
        """Frame ``k`` of the motion on the simulator ``s`` with the body's vertices ``body``
        at its end: (the simulator, now with any new pins, and the frame's stats)."""
        import sim

        if k in self.starts:
            body_now, x = s.collider.vertices.numpy(), s.x.numpy()
            clear = s.collider.signed_distance(x).numpy() > HOLD_CLEARANCE
            for h in self.starts[k]:
                grip = self._part(body_now, h.part)
                near = clear & (np.linalg.norm(x - grip.mean(0), axis=1) < h.radius)
                for v in np.flatnonzero(near):
                    self.held.setdefault(int(v), (x[v].copy(), h.part, grip))
            if self.held:
                moving = sim.Simulator(s.cloth, x, s.collider, dt=s.dt, dtype=s.dtype,
                                       pinned=sorted(self.held))
                moving.v.copy_(s.v)
                s = moving
        targets = None
        if self.held:  # each held vertex moves rigidly with its part
            moves = {}
            for _, part, grip in self.held.values():
                if part not in moves:
                    moves[part] = rigid_fit(grip, self._part(body, part))[:2]
            targets = np.array([moves[part][0] @ x0 + moves[part][1]
                                for x0, part, _ in (self.held[v] for v in sorted(self.held))])
        return s, s.step(collider_vertices=body, pinned_positions=targets)
