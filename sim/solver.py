"""Cloth time stepping on the physics energies: implicit Euler solved by Vertex Block Descent.

Dimensions: V cloth vertices, P pinned vertices, S seams, N collider vertices.

The static model is a :class:`~sim.Cloth` (rest metric, masses, hinges); the time-varying state is
``Simulator.x`` / ``Simulator.v``; per-step inputs are the body's next vertices and the pinned
vertices' next positions. Each frame is split into substeps (more when the body moves fast, so
that it never moves more than ``max_body_step`` within one substep and cannot tunnel through the
cloth), and each substep runs ``iterations`` VBD sweeps (``sim/kernels_vbd.py``).

Convergence: a time step runs a fixed number of sweeps (as VBD does); :meth:`Simulator.solve_static`
repeats proximal steps until the largest vertex motion over a step falls below ``tol``.

Threads: a mesh of at least :data:`PARALLEL_MIN_VERTICES` vertices is swept in the order of
:func:`partition` (two sets that share no element, then the separator between them), so that the
two sets can be swept at once on two threads; one thread sweeps the same order, so the result does
not depend on the thread count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import warp as wp

from ._checks import as_positions
from ._warp import DEVICE, ensure_init, scalar_type, torch_single_thread, warp_view, worker_pool
from .cloth import Cloth
from .collider import Collider
from .energy import physics_energy
from .kernels_collision import collision_kernels
from .kernels_common import vec3_type
from .kernels_vbd import vbd_kernels
from .material import GRAVITY


PARALLEL_MIN_VERTICES = 1000
"""Meshes with at least this many vertices are swept in :func:`partition`'s order, and on two
threads when the simulator is given two."""


class SimulationError(RuntimeError):
    """The simulation produced NaN or inf; the message names the frame."""


@dataclass(frozen=True)
class FrameStats:
    """Diagnostics of one simulated frame."""

    frame: int
    """Index of the frame just completed (1 for the first)."""
    substeps: int
    """Substeps the frame was split into."""
    iterations: int
    """VBD sweeps run in the frame (substeps * iterations)."""
    energies: dict = field(default_factory=dict)
    """Potential terms [J] as :func:`sim.physics_energy` gives them, plus ``"kinetic"``."""
    max_penetration: float = 0.0
    """Deepest vertex inside the collider or below the ground [m] (0 when none)."""
    fraction_inside: float = 0.0
    """Share of the vertices inside the collider or below the ground."""
    max_speed: float = 0.0
    """Fastest vertex [m/s]."""
    max_seam_gap: float = 0.0
    """Largest distance between the two vertices of a seam [m] (0 without seams)."""
    last_sweep_move: float = 0.0
    """Largest vertex step in the frame's final sweep [m]: how far from converged it stopped."""


def partition(points, elements) -> tuple[np.ndarray, tuple[int, int, int]]:
    """An order of the vertices in which two Gauss-Seidel sets can be swept at once.

    Args:
        points: (V, 3) float positions, only to make the cut short (the cut is a plane across the
            mesh's longest extent).
        elements: the element index arrays whose vertices are coupled, each (E, k) int (faces,
            hinges, seams).

    Returns:
        ``order`` (V,) int32, a permutation, and ``(a, b, c)``: ``order[:a]`` and ``order[a:b]``
        share no element (no vertex of one is read by the update of a vertex of the other), and
        ``order[b:c]`` (c = V) is the separator, the vertices of the first side next to the
        second. Each set keeps the vertices' own order.
    """
    x = np.asarray(points, dtype=np.float64)
    n = len(x)
    pairs = [np.stack([e[:, i], e[:, j]], 1) for e in elements if len(e)
             for i in range(e.shape[1]) for j in range(e.shape[1]) if i != j]
    pairs = np.concatenate(pairs) if pairs else np.zeros((0, 2), np.int64)
    centred = x - x.mean(0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0] if n > 1 else np.zeros(3)
    rank = np.empty(n, np.int64)
    rank[np.argsort(centred @ axis, kind="stable")] = np.arange(n)
    share = 0.5
    for _ in range(3):  # move the cut so that the two sets, less the separator, are alike
        first = rank < int(round(share * n))
        near = np.zeros(n, bool)
        cross = first[pairs[:, 0]] & ~first[pairs[:, 1]]
        near[pairs[cross, 0]] = True
        share = 0.5 + 0.5 * near.sum() / max(n, 1)
    ids = np.arange(n)
    order = np.concatenate([ids[first & ~near], ids[~first], ids[near]]).astype(np.int32)
    a = int((first & ~near).sum())
    return order, (a, a + int((~first).sum()), n)


def _csr(rows: np.ndarray, entries: np.ndarray, count: int):
    """Group ``entries`` (E, k) by ``rows`` (E,) into CSR: start (count + 1,), list (E, k)."""
    order = np.argsort(rows, kind="stable")
    start = np.zeros(count + 1, dtype=np.int32)
    np.add.at(start, rows + 1, 1)
    return np.cumsum(start).astype(np.int32), np.ascontiguousarray(entries[order], dtype=np.int32)


class Simulator:
    """Implicit-Euler cloth simulator sharing the physics loss's energies.

    Args:
        cloth: rest data.
        x0: (V, 3) float initial positions [m].
        collider: body surface, or None.
        ground_height: height of a ground plane y = ground_height [m], or None for no ground.
        dt: frame length [s].
        substeps: substeps per frame (at least; more when the body moves fast).
        pinned: (P,) int vertex indices held at prescribed positions (initially their x0).
        seams: (S, 2) int vertex pairs pulled together by zero-length springs.
        friction: Coulomb coefficient against body and ground; the cloth material's by default.
        damping: velocity damping rate [1/s]: v <- v exp(-damping h) each substep.
        iterations: VBD sweeps per substep.
        margin: contact distance [m] to the body and the ground.
        collision_stiffness: kappa of the cubic contact penalty [J/m^3].
        seam_stiffness: spring constant of a seam [N/m].
        max_body_step: largest body motion per substep [m] before substeps are added.
        gravity: gravitational acceleration along -Y [m/s^2].
        friction_velocity: sliding speed below which friction is smoothed (IPC's epsilon_v)
            [m/s]; a resting garment creeps at most at about this speed.
        dtype: precision of the state, torch.float64 (default) or torch.float32.
        threads: 1 or 2 threads for the sweeps; None: 2 when the mesh has at least
            :data:`PARALLEL_MIN_VERTICES` vertices and torch may use more than one thread
            (``torch.get_num_threads()``). The result is the same either way.
    """

    def __init__(self, cloth: Cloth, x0, collider: Collider | None = None, *,
                 ground_height: float | None = None, dt: float = 1.0 / 60.0, substeps: int = 10,
                 pinned=None, seams=None, friction: float | None = None, damping: float = 0.5,
                 iterations: int = 5, margin: float = 2e-3, collision_stiffness: float = 1e6,
                 seam_stiffness: float = 1e3, max_body_step: float = 5e-3,
                 gravity: float = GRAVITY, friction_velocity: float = 1e-3,
                 dtype: torch.dtype = torch.float64, threads: int | None = None) -> None:
        ensure_init()
        for name, value, ok in (("dt", dt, dt > 0), ("substeps", substeps, substeps >= 1),
                                ("iterations", iterations, iterations >= 1),
                                ("damping", damping, damping >= 0),
                                ("margin", margin, margin >= 0),
                                ("collision_stiffness", collision_stiffness,
                                 collision_stiffness >= 0),
                                ("seam_stiffness", seam_stiffness, seam_stiffness >= 0),
                                ("max_body_step", max_body_step, max_body_step > 0),
                                ("gravity", gravity, True)):
            if not ok or not math.isfinite(value):
                raise ValueError(f"{name}: got {value!r}, which is out of range")
        if collider is not None and not isinstance(collider, Collider):
            raise ValueError(f"collider: expected a sim.Collider or None, got {type(collider).__name__}")
        self.cloth, self.collider, self.dtype = cloth, collider, dtype
        self.dt, self.substeps, self.iterations = float(dt), int(substeps), int(iterations)
        self.damping, self.margin = float(damping), float(margin)
        self.collision_stiffness, self.seam_stiffness = float(collision_stiffness), float(seam_stiffness)
        self.friction = float(cloth.material.friction if friction is None else friction)
        self.ground_height = None if ground_height is None else float(ground_height)
        self.max_body_step = float(max_body_step)
        self.gravity = float(gravity)
        if not friction_velocity > 0:
            raise ValueError(f"friction_velocity: expected a positive speed, got {friction_velocity!r}")
        self.friction_velocity = float(friction_velocity)
        if threads not in (None, 1, 2):
            raise ValueError(f"threads: expected 1, 2 or None, got {threads!r}")
        self.threads = threads
        n = cloth.vertex_count
        self.x = as_positions(x0, "x0", vertex_count=n).detach().to(dtype).clone()
        """Positions [m], (V, 3)."""
        self.v = torch.zeros_like(self.x)
        """Velocities [m/s], (V, 3)."""
        self.frame = 0
        self.history: list[FrameStats] = []
        self.pinned = self._index_array(pinned, "pinned")
        self.pin_targets = self.x[self.pinned.long()].clone()
        self.seams = self._seam_array(seams)
        self._build()

    # --- set-up ------------------------------------------------------------------------------
    def _index_array(self, pinned, name) -> torch.Tensor:
        if pinned is None:
            return torch.zeros(0, dtype=torch.int32)
        idx = np.asarray(pinned.detach().cpu() if isinstance(pinned, torch.Tensor) else pinned)
        if idx.ndim != 1 or (idx.size and not np.issubdtype(idx.dtype, np.integer)):
            raise ValueError(f"{name}: expected a 1-D array of vertex indices, got shape "
                             f"{idx.shape} dtype {idx.dtype}")
        if idx.size and (idx.min() < 0 or idx.max() >= self.cloth.vertex_count):
            raise ValueError(f"{name}: vertex index out of range [0, {self.cloth.vertex_count})")
        return torch.from_numpy(np.unique(idx).astype(np.int32))

    def _seam_array(self, seams) -> torch.Tensor:
        if seams is None:
            return torch.zeros((0, 2), dtype=torch.int32)
        s = np.asarray(seams.detach().cpu() if isinstance(seams, torch.Tensor) else seams)
        if s.size == 0:
            return torch.zeros((0, 2), dtype=torch.int32)
        if s.ndim != 2 or s.shape[1] != 2 or not np.issubdtype(s.dtype, np.integer):
            raise ValueError(f"seams: expected (S, 2) integer vertex pairs, got shape {s.shape}")
        if s.min() < 0 or s.max() >= self.cloth.vertex_count:
            raise ValueError(f"seams: vertex index out of range [0, {self.cloth.vertex_count})")
        if (s[:, 0] == s[:, 1]).any():
            raise ValueError("seams: a seam joins a vertex to itself")
        return torch.from_numpy(s.astype(np.int32))

    def _build(self) -> None:
        cloth, dtype = self.cloth, self.dtype
        s = self.scalar = scalar_type(dtype)
        vec3 = self.vec3 = vec3_type(s)
        n = cloth.vertex_count
        faces = cloth.faces.numpy()
        face_start, face_list = _csr(faces.reshape(-1), np.stack(
            [np.repeat(np.arange(len(faces)), 3), np.tile(np.arange(3), len(faces))], 1), n)
        hinges = cloth.hinges.numpy()
        hinge_start, hinge_list = _csr(hinges.reshape(-1), np.stack(
            [np.repeat(np.arange(len(hinges)), 4), np.tile(np.arange(4), len(hinges))], 1), n)
        seams = self.seams.numpy()
        both = np.concatenate([seams, seams[:, ::-1]]) if len(seams) else np.zeros((0, 2), int)
        seam_start, seam_list = _csr(both[:, 0], both[:, 1:2], n)
        fixed = np.zeros(n, dtype=np.int32)
        fixed[self.pinned.numpy()] = 1
        m = cloth.material
        t = self._t = {
            "fixed": torch.from_numpy(fixed), "y": torch.zeros_like(self.x),
            "x_start": torch.zeros_like(self.x), "mass": cloth.vertex_mass.to(dtype),
            "faces": cloth.faces.contiguous(), "dm_inv": cloth.dm_inv.to(dtype).contiguous(),
            "rest_area": cloth.strain_area.to(dtype).contiguous(),
            "face_start": torch.from_numpy(face_start), "face_list": torch.from_numpy(face_list),
            "hinges": cloth.hinges.contiguous(),
            "rest_angle": cloth.hinge_rest_angle.to(dtype).contiguous(),
            "hinge_k": cloth.hinge_stiffness.to(dtype).contiguous(),
            "hinge_start": torch.from_numpy(hinge_start),
            "hinge_list": torch.from_numpy(hinge_list),
            "seam_start": torch.from_numpy(seam_start),
            "seam_list": torch.from_numpy(seam_list.reshape(-1).copy()),
            "contact_face": torch.full((n,), -1, dtype=torch.int32),
            "contact_sign": torch.ones(n, dtype=dtype), "last_move": torch.zeros(1, dtype=dtype),
            "known_x": torch.zeros((n, 3), dtype=torch.float32),
            "known_distance": torch.full((n,), -float("inf")),
            "known_drift": torch.zeros(n, dtype=torch.float32),
            "known_face": torch.full((n,), -1, dtype=torch.int32),
        }
        if self.collider is not None:
            t["body_motion"] = torch.zeros((self.collider.vertex_count, 3), dtype=dtype)
            body_points, body_faces = self.collider.points(dtype)[0], self.collider.faces_wp
        else:
            t["body_motion"] = torch.zeros((1, 3), dtype=dtype)
            t["dummy_body"] = torch.zeros((1, 3), dtype=dtype)
            t["dummy_faces"] = torch.zeros((1, 3), dtype=torch.int32)
            body_points = warp_view(t["dummy_body"], vec3)
            body_faces = warp_view(t["dummy_faces"], wp.int32)
        w = {k: warp_view(v, vec3) for k, v in (("y", t["y"]), ("x_start", t["x_start"]),
                                                  ("body_motion", t["body_motion"]))}
        i32 = lambda k: warp_view(t[k], wp.int32)  # noqa: E731
        sc = lambda k: warp_view(t[k], s)  # noqa: E731
        self._x_wp = warp_view(self.x, vec3)
        mat22 = wp.types.matrix((2, 2), s)
        kernels = vbd_kernels(s)
        cl = self._cloth_arrays = kernels.ClothArrays()
        cl.mass, cl.gravity = sc("mass"), vec3(0.0, -self.gravity, 0.0)
        cl.faces, cl.dm_inv, cl.rest_area = (i32("faces"), warp_view(t["dm_inv"], mat22),
                                             sc("rest_area"))
        cl.mu, cl.lam, cl.thickness = s(m.mu), s(m.lam), s(m.thickness)
        cl.face_start, cl.face_list = i32("face_start"), i32("face_list")
        cl.hinges, cl.rest_angle, cl.hinge_k = i32("hinges"), sc("rest_angle"), sc("hinge_k")
        cl.hinge_start, cl.hinge_list = i32("hinge_start"), i32("hinge_list")
        cl.seam_start, cl.seam_list, cl.seam_k = (i32("seam_start"), i32("seam_list"),
                                                  s(self.seam_stiffness))
        co = self._contact_arrays = kernels.ContactArrays()
        co.body, co.body_motion, co.body_faces = body_points, w["body_motion"], body_faces
        co.contact_face, co.contact_sign = i32("contact_face"), sc("contact_sign")
        co.margin, co.kappa, co.friction = (s(self.margin), s(self.collision_stiffness),
                                            s(self.friction))
        co.ground = s(self.ground_height if self.ground_height is not None else 0.0)
        co.use_ground = int(self.ground_height is not None)
        self._y_wp, self._x_start_wp = w["y"], w["x_start"]
        self._fixed_wp = i32("fixed")
        if n >= PARALLEL_MIN_VERTICES:
            order, cuts = partition(self.x.numpy(), [faces, hinges, seams])
        else:
            order, cuts = np.arange(n, dtype=np.int32), (n, n, n)
        t["order"], t["moves"] = torch.from_numpy(order), torch.zeros(4, dtype=dtype)
        two = self.threads == 2 or (self.threads is None and n >= PARALLEL_MIN_VERTICES
                                    and torch.get_num_threads() > 1)
        self._ranges = [(0, cuts[0]), (cuts[0], cuts[1]), (cuts[1], cuts[2])] \
            if two and 0 < cuts[0] < cuts[1] else []
        self._record_sweeps()

    def _record_sweeps(self) -> None:
        """Record the sweep launches: the whole order (one thread), and each of the three ranges
        (two threads); :meth:`_sweep` sets their step-dependent parameters and replays them."""
        t, s, kernel = self._t, self.scalar, vbd_kernels(self.scalar).vbd_sweeps
        order = warp_view(t["order"], wp.int32)
        names = [a.label for a in kernel.adj.args]
        self._param = {k: names.index(k) for k in ("iterations", "inertia", "eps_u", "drift")}
        known = [warp_view(t["known_x"], wp.vec3f), warp_view(t["known_distance"], wp.float32),
                 warp_view(t["known_drift"], wp.float32), 0.0]
        ranges = [(0, self.cloth.vertex_count)] + self._ranges
        self._launches = []
        for k, (begin, end) in enumerate(ranges):
            moves = warp_view(t["moves"][k:k + 1], s)  # each launch its own largest step
            self._launches.append(wp.launch(
                kernel, 1, inputs=[1, order, begin, end, self._fixed_wp, self._x_wp, self._y_wp,
                                   self._x_start_wp, s(0.0), s(0.0), self._cloth_arrays,
                                   self._contact_arrays, s(0.02), moves, *known],
                device=DEVICE, record_cmd=True))

    # --- stepping ----------------------------------------------------------------------------
    def _query_contacts(self) -> None:
        if self.collider is None:
            return
        t, col = self._t, self.collider
        k = collision_kernels(self.scalar).closest_face
        n = self.cloth.vertex_count
        rest = [col.mesh_id, col.points(torch.float32)[0], col.faces_wp, col.query_radius,
                self.margin + self.max_body_step * 2, col.drift,
                warp_view(t["known_x"], wp.vec3f), warp_view(t["known_distance"], wp.float32),
                warp_view(t["known_drift"], wp.float32), warp_view(t["known_face"], wp.int32)]
        out = [warp_view(t["contact_face"], wp.int32), warp_view(t["contact_sign"], self.scalar)]

        def query(begin: int, end: int) -> None:  # each vertex's query writes its own entries
            wp.launch(k, end - begin, inputs=[self._x_wp, begin, *rest], outputs=out,
                      device=DEVICE)

        if not self._ranges:
            query(0, n)
            return
        pending = worker_pool().submit(query, n // 2, n)
        query(0, n // 2)
        pending.result()

    def _force_args(self, inertia: float, friction_eps: float) -> list:
        """Arguments of ``vertex_forces``: inertia = 1/h^2 [1/s^2], friction_eps [m] (the
        tangential motion below which friction is smoothed)."""
        return [self.cloth.vertex_count, self._fixed_wp, self._x_wp, self._y_wp,
                self._x_start_wp, self.scalar(inertia), self.scalar(friction_eps),
                self._cloth_arrays, self._contact_arrays]

    def _sweep(self, h: float, iterations: int, friction_eps: float) -> float:
        """``iterations`` sweeps of one substep of length ``h`` [s]; the largest vertex step of
        the last sweep [m]."""
        drift = self.collider.drift if self.collider is not None else 0.0
        p, s = self._param, self.scalar
        whole, *parts = self._launches
        for launch in self._launches:
            launch.set_param_at_index(p["inertia"], s(1.0 / (h * h)))
            launch.set_param_at_index(p["eps_u"], s(friction_eps))
            launch.set_param_at_index(p["drift"], float(drift))
        moves = self._t["moves"]
        if not parts:
            whole.set_param_at_index(p["iterations"], int(iterations))
            whole.launch()
            return float(moves[0])
        pool = worker_pool()
        for _ in range(iterations):
            pending = pool.submit(parts[1].launch)
            parts[0].launch()
            pending.result()
            parts[2].launch()
        return float(moves[1:].max())

    def step(self, collider_vertices=None, pinned_positions=None) -> FrameStats:
        """Advance one frame of length ``dt``.

        Args:
            collider_vertices: (N, 3) float, the body's vertices at the end of the frame [m]; the
                body moves linearly through the frame's substeps. None: the body stays.
            pinned_positions: (P, 3) float, the pinned vertices' positions at the end of the frame
                (in the order of sorted ``pinned`` indices). None: they stay.

        Returns:
            The frame's :class:`FrameStats` (also appended to ``history``).

        Raises:
            SimulationError: the state became NaN or inf.
        """
        col = self.collider
        start_body = end_body = None
        body_travel = 0.0
        if collider_vertices is not None:
            if col is None:
                raise ValueError("collider_vertices: this simulator has no collider")
            end_body = as_positions(collider_vertices, "collider_vertices",
                                    vertex_count=col.vertex_count).detach().to(torch.float64)
            start_body = col.vertices.clone()
            body_travel = float((end_body - start_body).norm(dim=1).max())
        pin_start, pin_end = self.pin_targets.clone(), self.pin_targets
        if pinned_positions is not None:
            pin_end = as_positions(pinned_positions, "pinned_positions",
                                   vertex_count=len(self.pinned)).detach().to(self.dtype)
        n_sub = max(self.substeps, math.ceil(body_travel / self.max_body_step))
        with torch_single_thread(bool(self._ranges)):
            last = self._substeps(n_sub, start_body, end_body, pin_start, pin_end)
        self.frame += 1
        if not bool(torch.isfinite(self.x).all()) or not bool(torch.isfinite(self.v).all()):
            raise SimulationError(f"frame {self.frame}: the cloth state became NaN or inf")
        stats = self.stats(substeps=n_sub, iterations=n_sub * self.iterations, last_move=last)
        self.history.append(stats)
        return stats

    def _substeps(self, n_sub, start_body, end_body, pin_start, pin_end) -> float:
        col, t = self.collider, self._t
        h = self.dt / n_sub
        pin = self.pinned.long()
        decay = math.exp(-self.damping * h)
        last = 0.0
        for k in range(1, n_sub + 1):
            a = k / n_sub
            if end_body is not None:
                before = col.vertices.clone()
                col.update(start_body + (end_body - start_body) * a)
                t["body_motion"].copy_(col.vertices - before)
            if len(pin):
                self.pin_targets = pin_start + (pin_end - pin_start) * a
            t["x_start"].copy_(self.x)
            torch.add(self.x, self.v, alpha=h, out=t["y"])
            self.x.copy_(t["y"])
            if len(pin):
                self.x[pin] = self.pin_targets
            self._query_contacts()
            last = self._sweep(h, self.iterations, self.friction_velocity * h)
            self.v.copy_((self.x - t["x_start"]) * (decay / h))
            if end_body is not None:
                t["body_motion"].zero_()
        return last

    def set_gravity(self, gravity: float) -> None:
        """Change the gravitational acceleration along -Y [m/s^2] (e.g. 0 while sewing)."""
        if not math.isfinite(gravity):
            raise ValueError(f"gravity: got {gravity!r}")
        self.gravity = float(gravity)
        self._cloth_arrays.gravity = self.vec3(0.0, -self.gravity, 0.0)
        self._record_sweeps()

    def solve_static(self, *, max_iters: int = 500, tol: float = 1e-5, step: float = 0.05,
                     sweeps: int = 10) -> FrameStats:
        """Minimise the potential (no inertia): draping and equilibrium. Velocities become 0.

        Each iteration is a proximal step of pseudo-time ``step`` [s] with ``sweeps`` VBD sweeps
        and zero velocity; it stops when the largest vertex motion over an iteration is below
        ``tol`` [m], or after ``max_iters`` iterations.

        Friction is measured from the positions at the call (not from each iteration's start):
        the iterations minimise one potential, the energies plus the friction dissipation of the
        motion since the call, so a vertex that friction can hold stays within about
        ``friction_velocity * step`` of where it was and the iterations converge, instead of
        creeping a little further at every iteration.
        """
        t = self._t
        t["x_start"].copy_(self.x)
        before = self.x.clone()
        moved, k = float("inf"), 0
        with torch_single_thread(bool(self._ranges)):
            for k in range(1, max_iters + 1):
                before.copy_(self.x)
                t["y"].copy_(self.x)
                self._query_contacts()
                self._sweep(step, sweeps, self.friction_velocity * step)
                moved = float((self.x - before).norm(dim=1).max())
                if not math.isfinite(moved):
                    raise SimulationError("solve_static: the cloth state became NaN or inf")
                if moved < tol:
                    break
        self.v.zero_()
        self.static_iterations, self.static_residual = k, moved
        return self.stats(substeps=k, iterations=k * sweeps, last_move=moved)

    # --- diagnostics -------------------------------------------------------------------------
    def residual_forces(self) -> torch.Tensor:
        """Net static force on every vertex at the current state [N], (V, 3): minus the gradient of
        strain, bending, gravity, body/ground contact and seam energies (0 at an equilibrium;
        pinned vertices included)."""
        t = self._t
        t["x_start"].copy_(self.x)
        t["y"].copy_(self.x)
        self._query_contacts()
        out = torch.zeros_like(self.x)
        wp.launch(vbd_kernels(self.scalar).vertex_forces, self.cloth.vertex_count,
                  inputs=self._force_args(0.0, 1e-6), outputs=[warp_view(out, self.vec3)],
                  device=DEVICE)
        return out

    def seam_gaps(self) -> torch.Tensor:
        """Distance between the two vertices of each seam [m], (S,)."""
        s = self.seams.long()
        return (self.x[s[:, 0]] - self.x[s[:, 1]]).norm(dim=1)

    def penetration(self) -> torch.Tensor:
        """Depth of each vertex inside the body or below the ground [m] (0 outside), (V,)."""
        depth = torch.zeros(self.cloth.vertex_count, dtype=self.dtype)
        if self.collider is not None:
            depth = torch.clamp(-self.collider.signed_distance(self.x), min=0.0)
        if self.ground_height is not None:
            depth = torch.maximum(depth, torch.clamp(self.ground_height - self.x[:, 1], min=0.0))
        return depth

    def stats(self, *, substeps: int = 0, iterations: int = 0, last_move: float = 0.0) -> FrameStats:
        """Diagnostics of the current state."""
        terms = physics_energy(self.x, self.cloth, self.collider, margin=self.margin,
                               collision_stiffness=self.collision_stiffness,
                               weights={"gravity": self.gravity / GRAVITY})
        energies = {k: float(v) for k, v in terms.items()}
        speed = self.v.norm(dim=1)
        energies["kinetic"] = float(0.5 * (self.cloth.vertex_mass.to(self.dtype) * speed**2).sum())
        gaps = self.seam_gaps()
        depth = self.penetration()
        return FrameStats(frame=self.frame, substeps=substeps, iterations=iterations,
                          energies=energies, max_penetration=float(depth.max()),
                          fraction_inside=float((depth > 0).double().mean()),
                          max_speed=float(speed.max()) if len(speed) else 0.0,
                          max_seam_gap=float(gaps.max()) if len(gaps) else 0.0,
                          last_sweep_move=last_move)
