"""Analytic per-vertex gradients and Hessian blocks (the solver's kernels) against autodiff and
finite differences."""

import numpy as np
import pytest
import torch
import trimesh
from conftest import grid_mesh

import sim

ONLY = {name: {other: float(other == name) for other in sim.TERMS} for name in sim.TERMS}


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(7)
    rest, faces = grid_mesh(4, 0.2)
    rest = rest.copy()
    rest[:, 1] = 0.2 * np.sin(5 * rest[:, 0]) * np.cos(4 * rest[:, 2])
    cloth = sim.Cloth.from_mesh(rest, faces)
    body = trimesh.creation.icosphere(subdivisions=1, radius=0.2)  # coarse: edge and vertex regions
    collider = sim.Collider.from_mesh(body.vertices, body.faces)
    # stretched in x, compressed in z (indefinite StVK blocks), folded, draped over the top of the
    # sphere within a centimetre of its surface
    x = rest * [1.2, 1.0, 0.8] - [0.12, 0.0, 0.08] + rng.normal(scale=0.01, size=rest.shape)
    x[:, 1] += 0.2
    direction = x / np.linalg.norm(x, axis=1, keepdims=True)
    x = direction * (0.185 + 0.01 * rng.random((len(x), 1)))
    return cloth, collider, x


def kwargs_for(term):
    return dict(margin=0.02, collision_stiffness=2500.0, weights=ONLY[term])


@pytest.mark.parametrize("term", sim.TERMS)
def test_analytic_gradient_matches_autodiff(term, scene):
    cloth, collider, x0 = scene
    x = torch.tensor(x0, requires_grad=True)
    e = sim.physics_energy(x, cloth, collider, **kwargs_for(term))["total"]
    (g_auto,) = torch.autograd.grad(e, x)
    gh = sim.physics_gradient_hessian(x0, cloth, collider, **kwargs_for(term))
    assert float(g_auto.abs().max()) > 0
    torch.testing.assert_close(gh.grad, g_auto, rtol=1e-9, atol=1e-12 * float(g_auto.abs().max()))


@pytest.mark.parametrize("term", ["strain", "bend", "collision"])
def test_hessian_blocks_match_finite_differences(term, scene):
    cloth, collider, x0 = scene
    kw = kwargs_for(term)
    h = sim.physics_gradient_hessian(x0, cloth, collider, project=False, **kw).hess
    eps = 1e-6
    fd = torch.zeros_like(h)
    for v in range(cloth.vertex_count):
        for k in range(3):
            xp, xm = x0.copy(), x0.copy()
            xp[v, k] += eps
            xm[v, k] -= eps
            gp = sim.physics_gradient_hessian(xp, cloth, collider, **kw).grad[v]
            gm = sim.physics_gradient_hessian(xm, cloth, collider, **kw).grad[v]
            fd[v, :, k] = (gp - gm) / (2 * eps)
    assert float(h.abs().max()) > 0
    torch.testing.assert_close(h, fd, rtol=1e-5, atol=1e-6 * float(fd.abs().max()))
    torch.testing.assert_close(h, h.transpose(1, 2), rtol=1e-9, atol=1e-9 * float(h.abs().max()))


@pytest.mark.parametrize("term", ["strain", "bend", "collision"])
def test_projected_blocks_are_psd(term, scene):
    cloth, collider, x0 = scene
    kw = kwargs_for(term)
    raw = sim.physics_gradient_hessian(x0, cloth, collider, project=False, **kw).hess
    proj = sim.physics_gradient_hessian(x0, cloth, collider, project=True, **kw).hess
    scale = float(raw.abs().max())
    assert float(torch.linalg.eigvalsh(proj).min()) > -1e-9 * scale
    if term != "collision":  # the fixture bends and compresses: some true blocks are indefinite
        assert float(torch.linalg.eigvalsh(raw).min()) < -1e-6 * scale


def test_signed_distance_reported(scene):
    cloth, collider, x0 = scene
    gh = sim.physics_gradient_hessian(x0, cloth, collider, margin=0.02)
    r = np.linalg.norm(x0, axis=1)
    # the icosphere's faces lie within the sphere: the distance is at most |x| - inscribed radius
    assert gh.distance.shape == (cloth.vertex_count,)
    assert bool((gh.distance.numpy() <= r - 0.2 * 0.79 + 1e-9).all())
    assert bool((gh.distance.numpy() >= r - 0.2 - 1e-9).all())
