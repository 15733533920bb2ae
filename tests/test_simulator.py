"""The cloth simulator: resting contact, static equilibria, moving bodies, seams, energy."""

import numpy as np
import pytest
import torch
import trimesh
from conftest import grid_mesh
from sim_scenes import capsule_arm, rotation_z, square_over_sphere, tube

import sim


@pytest.fixture(scope="module")
def sphere():
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.2)
    return sim.Collider.from_mesh(s.vertices, s.faces)


def test_square_dropped_on_sphere_comes_to_rest(sphere):
    pos, faces = square_over_sphere()
    cloth = sim.Cloth.from_mesh(pos, faces)
    s = sim.Simulator(cloth, pos, sphere, dt=1 / 60, damping=1.0)
    for _ in range(150):
        stats = s.step()
        assert stats.max_penetration < 1e-3
    assert stats.energies["kinetic"] < 1e-5
    assert stats.max_speed < 0.05
    # it lies on the sphere: the centre vertex rests on the top, within the contact margin
    centre = s.x[len(pos) // 2]
    assert abs(float(centre.norm()) - 0.2) < 4e-3


def test_static_solve_matches_long_dynamics():
    pos, faces = grid_mesh(9, 0.3)
    pos = pos - pos.mean(0)
    cloth = sim.Cloth.from_mesh(pos, faces, material=sim.Material.denim())
    corners = [0, 8]
    static = sim.Simulator(cloth, pos, pinned=corners)
    static.solve_static(tol=1e-7, max_iters=3000)
    assert static.static_residual < 1e-7
    dynamic = sim.Simulator(cloth, pos, pinned=corners, damping=8.0, dt=1 / 30)
    for _ in range(400):
        dynamic.step()
    assert float((static.x - torch.tensor(pos)).norm(dim=1).max()) > 0.02  # it did sag
    assert float((static.x - dynamic.x).norm(dim=1).max()) < 1e-3


@pytest.mark.slow
def test_swinging_arm_keeps_the_sleeve_outside():
    arm_v, arm_f = capsule_arm()
    body = sim.Collider.from_mesh(arm_v, arm_f)
    sleeve, faces = tube(16, 9, 0.062, 0.12, 0.36)
    cloth = sim.Cloth.from_mesh(sleeve, faces, material=sim.Material.cotton())
    top = np.arange(16)  # the ring nearest the shoulder follows the arm
    s = sim.Simulator(cloth, sleeve, body, dt=1 / 30, pinned=top, damping=1.0, max_body_step=2e-3)
    frames = 300
    for f in range(1, frames + 1):
        rot = rotation_z(0.5 * np.sin(2 * np.pi * 0.5 * f / 30))
        stats = s.step(collider_vertices=arm_v @ rot.T, pinned_positions=sleeve[top] @ rot.T)
        d = body.signed_distance(s.x)
        assert float((d > -2e-3).double().mean()) >= 0.995, f"frame {f}"
        assert stats.max_speed < 20.0
    assert max(h.substeps for h in s.history) > 10  # the body's speed asked for more substeps
    assert bool(torch.isfinite(s.x).all())


def test_two_panels_sewn_around_a_cylinder():
    cyl = trimesh.creation.cylinder(radius=0.1, height=0.6, sections=48)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))  # along Y
    body = sim.Collider.from_mesh(cyl.vertices, cyl.faces)
    n = 11
    panel, pf = grid_mesh(n, 0.36)  # XZ grid -> stand it up in XY
    panel = panel[:, [0, 2, 1]] - [0.18, 0.18, 0.0]
    front = panel + [0.0, 0.0, 0.13]
    back = panel[:, [0, 1, 2]] * [1, 1, 1] - [0.0, 0.0, 0.13]
    x = np.concatenate([front, back])
    pf_front = pf[:, [0, 2, 1]]  # face +Z
    faces = np.concatenate([pf_front, pf + n * n])  # back faces -Z
    left = np.arange(n) * n * 0 + np.arange(n)  # vertices with x = -0.18: first row of the grid
    grid_i = np.arange(n * n).reshape(n, n)
    left, right = grid_i[0], grid_i[-1]
    seams = np.concatenate([np.stack([left, left + n * n], 1), np.stack([right, right + n * n], 1)])
    uv = np.concatenate([panel[:, :2], panel[:, :2] + [1.0, 0.0]])
    cloth = sim.Cloth.from_pattern(uv, faces)
    s = sim.Simulator(cloth, x, body, seams=seams, gravity=0.0)
    before = float(s.seam_gaps().max())
    stats = s.solve_static(max_iters=2000, tol=1e-6)
    assert before > 0.2
    assert stats.max_seam_gap < 1e-3
    assert stats.max_penetration < 1e-3


def test_no_pop_from_static_equilibrium(sphere):
    # a square draped over the sphere, its centre held at the top so that the drape cannot slide
    pos, faces = square_over_sphere(n=11, size=0.45, height=0.2025)
    cloth = sim.Cloth.from_mesh(pos, faces)
    s = sim.Simulator(cloth, pos, sphere, pinned=[len(pos) // 2])
    s.solve_static(tol=1e-7, max_iters=3000)
    assert s.static_residual < 1e-7
    assert float(s.x[:, 1].min()) < 0.1  # it draped
    rest = s.x.clone()
    for _ in range(30):
        s.step()
    assert float((s.x - rest).norm(dim=1).max()) < 2e-3


def test_swinging_cloth_does_not_gain_energy():
    pos, faces = grid_mesh(9, 0.3)
    cloth = sim.Cloth.from_mesh(pos, faces)
    edge = np.arange(9)  # one edge held, the cloth starts horizontal and swings down
    s = sim.Simulator(cloth, pos, pinned=edge, damping=0.0, friction=0.0, dt=1 / 60)

    def total(st):
        return st.energies["total"] + st.energies["kinetic"]

    e0 = total(s.stats())
    energies = [total(s.step()) for _ in range(200)]
    assert min(energies) < e0 - 1e-3  # it swung: potential became motion and was lost
    assert max(energies) <= e0 + 1e-6 * abs(e0)


def test_nan_state_stops_with_the_frame(sphere):
    pos, faces = square_over_sphere(n=5)
    s = sim.Simulator(sim.Cloth.from_mesh(pos, faces), pos, sphere)
    s.step()
    s.v[3, 1] = float("nan")
    with pytest.raises(sim.SimulationError, match="frame 2"):
        s.step()


def test_bad_simulator_input(sphere):
    pos, faces = square_over_sphere(n=5)
    cloth = sim.Cloth.from_mesh(pos, faces)
    with pytest.raises(ValueError, match="pinned: vertex index out of range"):
        sim.Simulator(cloth, pos, pinned=[0, 99])
    with pytest.raises(ValueError, match="seams: expected"):
        sim.Simulator(cloth, pos, seams=[0, 1, 2])
    with pytest.raises(ValueError, match="dt"):
        sim.Simulator(cloth, pos, dt=0.0)
    with pytest.raises(ValueError, match="x0: expected 25 vertices"):
        sim.Simulator(cloth, pos[:4])
    s = sim.Simulator(cloth, pos)
    with pytest.raises(ValueError, match="no collider"):
        s.step(collider_vertices=pos)


def test_solver_forces_are_the_physics_loss_gradient(sphere):
    """The simulator and the physics loss share energies: the solver's per-vertex force at rest
    equals minus the loss's gradient (collision with the simulator's stiffness and margin)."""
    rng = np.random.default_rng(3)
    pos, faces = square_over_sphere(n=9, size=0.4, height=0.2)
    x = pos / np.linalg.norm(pos, axis=1, keepdims=True)  # wrapped onto the sphere
    x = x * (0.2 + rng.uniform(-0.002, 0.006, size=(len(x), 1)))
    cloth = sim.Cloth.from_mesh(pos, faces)
    s = sim.Simulator(cloth, x, sphere, margin=0.004, collision_stiffness=1e5)
    force = s.residual_forces()
    gh = sim.physics_gradient_hessian(x, cloth, sphere, margin=0.004, collision_stiffness=1e5)
    assert int((gh.distance < 0.004).sum()) > 10
    torch.testing.assert_close(force, -gh.grad, rtol=1e-9, atol=1e-12 * float(gh.grad.abs().max()))


def test_partition_sets_share_no_element():
    pos, faces = grid_mesh(40, 0.6)
    cloth = sim.Cloth.from_mesh(pos, faces)
    seams = np.array([[0, 39], [5, 1000]])
    order, (a, b, n) = sim.solver.partition(pos, [faces, cloth.hinges.numpy(), seams])
    assert n == len(pos) and sorted(order.tolist()) == list(range(len(pos)))
    side = np.full(len(pos), 2)
    side[order[:a]], side[order[a:b]] = 0, 1
    for elements in (faces, cloth.hinges.numpy(), seams):
        sides = side[elements]
        assert not ((sides == 0).any(1) & (sides == 1).any(1)).any()
    # the separator is a thin line across the grid, and the two sets are alike
    assert n - b < 0.1 * n and abs(a - (b - a)) < 0.05 * n


@pytest.mark.parametrize("moving", [False, True])
def test_two_threads_give_the_one_threads_result(moving):
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.2)
    pos, faces = square_over_sphere(n=41)
    assert len(pos) >= sim.solver.PARALLEL_MIN_VERTICES
    cloth = sim.Cloth.from_mesh(pos, faces)
    runs = []
    for threads in (1, 2):
        body = sim.Collider.from_mesh(ball.vertices, ball.faces)
        s = sim.Simulator(cloth, pos, body, dt=1 / 30, threads=threads)
        assert bool(s._ranges) == (threads == 2)
        for k in range(1, 13):  # the body rises into the falling cloth, or stays
            s.step(collider_vertices=ball.vertices + [0.0, 0.004 * k, 0.0] if moving else None)
        s.solve_static(max_iters=3)
        runs.append(s.x.clone())
    assert float((runs[0] - torch.tensor(pos)).norm(dim=1).max()) > 0.05  # it fell
    assert torch.equal(runs[0], runs[1])
