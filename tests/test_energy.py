"""sim.physics_energy against an independent torch implementation, gradchecks and invariances."""

import numpy as np
import pytest
import torch
import trimesh
from conftest import grid_mesh, random_rotation

import reference_physics as ref
import sim


def bumpy(pos, rng, scale=0.02):
    return pos + rng.normal(scale=scale, size=pos.shape)


def curved_rest(n=5):
    pos, faces = grid_mesh(n, 0.4)
    pos = pos.copy()
    pos[:, 1] = 0.3 * (pos[:, 0] - 0.2) ** 2 + 0.2 * np.sin(3 * pos[:, 2])
    return pos, faces


@pytest.fixture(scope="module")
def sphere():
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.25)
    return np.asarray(s.vertices), np.asarray(s.faces)


def test_material_constants_match_snug():
    m = sim.Material.snug()
    assert m.area_density == pytest.approx(0.20022, rel=1e-4)
    assert m.plane_stress_modulus == pytest.approx(91530, rel=1e-4)
    assert m.mu == pytest.approx(23569, rel=1e-4)
    assert m.lam == pytest.approx(44392, rel=1e-4)
    assert m.bending_stiffness == pytest.approx(3.96e-5, rel=2e-3)
    for name in ("cotton", "denim", "silk"):
        assert sim.Material.preset(name).name == name


def test_hinges_match_naive_walk():
    pos, faces = curved_rest(6)
    cloth = sim.Cloth.from_mesh(pos, faces)
    ours = {tuple(h) for h in cloth.hinges.numpy().tolist()}
    naive = {tuple(h) for h in ref.hinges_naive(faces).tolist()}
    # each interior edge once, in either orientation
    canon = lambda s: {min(h, (h[3], h[2], h[1], h[0])) for h in s}  # noqa: E731
    assert canon(ours) == canon(naive)
    assert cloth.hinge_count == 3 * 5 * 5 - 2 * 5


@pytest.mark.parametrize("builder", ["mesh", "pattern"])
def test_terms_match_reference_float64(builder, rng, sphere):
    if builder == "mesh":
        rest, faces = curved_rest(6)
        cloth = sim.Cloth.from_mesh(rest, faces)
    else:
        rest3, faces = grid_mesh(6, 0.4)
        rest = rest3[:, [0, 2]] * 1.1
        cloth = sim.Cloth.from_pattern(rest, faces)
    body_v, body_f = sphere
    x0, _ = grid_mesh(6, 0.4)
    x0 = bumpy(x0 - [0.2, -0.23, 0.2], rng, 0.02)  # around the top of the sphere, some inside
    x = torch.tensor(x0, requires_grad=True)
    collider = sim.Collider.from_mesh(body_v, body_f, query_radius=0.1)
    margin, kappa = 0.01, 2500.0
    terms = sim.physics_energy(x, cloth, collider, margin=margin, collision_stiffness=kappa)

    m = sim.Material.snug()
    dm_inv, area = ref.rest_data(rest, faces, pattern=builder == "pattern")
    hinges = ref.hinges_naive(faces)
    masses = ref.vertex_masses(faces, area, len(x0), m.area_density)
    expected = {
        "strain": lambda y: ref.strain(y, faces, dm_inv, area, m.mu, m.lam, m.thickness),
        "bend": lambda y: ref.bend(y, hinges, rest, faces, m.bending_stiffness,
                                   flat=builder == "pattern"),
        "gravity": lambda y: ref.gravity(y, masses),
        "collision": lambda y: ref.collision_exact(y, body_v, body_f, margin, kappa),
    }
    assert float(terms["collision"]) > 0, "fixture should have contacts"
    for name, fn in expected.items():
        y = torch.tensor(x0, requires_grad=True)
        e_ref = fn(y)
        (g_ref,) = torch.autograd.grad(e_ref, y)
        (g,) = torch.autograd.grad(terms[name], x, retain_graph=True)
        assert float(terms[name]) == pytest.approx(float(e_ref), rel=1e-9, abs=1e-15), name
        torch.testing.assert_close(g, g_ref, rtol=1e-9, atol=1e-12 * float(g_ref.abs().max()),
                                   msg=name)
    total = sum(terms[k] for k in sim.TERMS)
    assert float(terms["total"]) == pytest.approx(float(total), rel=1e-12)


def test_per_face_multipliers_match_reference_and_gradcheck(rng, sphere):
    """Face stiffness and density multipliers (a waistband) weigh each face's strain, its
    hinges' bending (the mean of their two faces'), its mass and its weight."""
    rest, faces = curved_rest(5)
    stiff = rng.uniform(0.5, 20.0, len(faces))
    dense = rng.uniform(0.5, 3.0, len(faces))
    cloth = sim.Cloth.from_mesh(rest, faces, face_stiffness=stiff, face_density=dense)
    m = sim.Material.snug()
    dm_inv, area = ref.rest_data(rest, faces)
    hinges = cloth.hinges.numpy()
    pair = ref.hinge_faces(hinges, faces)
    masses = ref.vertex_masses(faces, area * torch.tensor(dense), len(rest), m.area_density)
    torch.testing.assert_close(cloth.vertex_mass, masses)
    x0 = bumpy(rest, rng, 0.02)
    x = torch.tensor(x0, requires_grad=True)
    terms = sim.physics_energy(x, cloth)
    expected = {
        "strain": lambda y: ref.strain(y, faces, dm_inv, area * torch.tensor(stiff), m.mu, m.lam,
                                       m.thickness),
        "bend": lambda y: ref.bend(y, hinges, rest, faces, m.bending_stiffness,
                                   scale=stiff[pair].mean(1)),
        "gravity": lambda y: ref.gravity(y, masses),
    }
    for name, fn in expected.items():
        y = torch.tensor(x0, requires_grad=True)
        e_ref = fn(y)
        (g_ref,) = torch.autograd.grad(e_ref, y)
        (g,) = torch.autograd.grad(terms[name], x, retain_graph=True)
        assert float(terms[name]) == pytest.approx(float(e_ref), rel=1e-9), name
        torch.testing.assert_close(g, g_ref, rtol=1e-9, atol=1e-12 * float(g_ref.abs().max()),
                                   msg=name)
    plain = sim.physics_energy(torch.tensor(x0), sim.Cloth.from_mesh(rest, faces))
    assert float(terms["strain"]) > 2 * float(plain["strain"])  # the multipliers matter
    for term in ("strain", "bend", "gravity"):
        assert torch.autograd.gradcheck(lambda y: sim.physics_energy(y, cloth)[term],
                                        (torch.tensor(x0, requires_grad=True),), eps=1e-7,
                                        atol=1e-6, rtol=1e-5), term
    with pytest.raises(ValueError, match="face_stiffness"):
        sim.Cloth.from_mesh(rest, faces, face_stiffness=np.zeros(len(faces)))
    with pytest.raises(ValueError, match="face_density"):
        sim.Cloth.from_mesh(rest, faces, face_density=np.ones(3))


def test_stiffer_faces_stretch_less_in_the_simulator():
    """A hanging strip pinned at its top: with its faces 20x stiffer it sags less, and with them
    3x denser it sags more (the simulator reads the same multipliers)."""
    pos, faces = grid_mesh(6, 0.3)
    pattern = pos[:, [0, 2]]
    x0 = np.c_[pattern[:, 0], -pattern[:, 1], np.zeros(len(pos))]  # hanging in the xy plane
    top = np.flatnonzero(np.isclose(x0[:, 1], 0.0))

    def sag(**kw):
        cloth = sim.Cloth.from_pattern(pattern, faces, **kw)
        s = sim.Simulator(cloth, x0, pinned=top, dt=1 / 30)
        for _ in range(40):
            s.step()
        return float(-(s.x.numpy()[:, 1].min() - x0[:, 1].min()))

    base = sag()
    assert base > 1e-4
    assert sag(face_stiffness=np.full(len(faces), 20.0)) < 0.3 * base
    assert sag(face_density=np.full(len(faces), 3.0)) > 1.5 * base


def test_masses_and_areas_match_reference():
    rest, faces = curved_rest(5)
    cloth = sim.Cloth.from_mesh(rest, faces)
    _, area = ref.rest_data(rest, faces)
    torch.testing.assert_close(cloth.rest_area, area)
    masses = ref.vertex_masses(faces, area, len(rest), cloth.material.area_density)
    torch.testing.assert_close(cloth.vertex_mass, masses)
    assert float(cloth.vertex_mass.sum()) == pytest.approx(
        float(area.sum()) * cloth.material.area_density)


@pytest.mark.parametrize("term", sim.TERMS)
def test_gradcheck_float64(term, rng, sphere):
    rest, faces = curved_rest(4)
    cloth = sim.Cloth.from_mesh(rest, faces)
    body_v, body_f = sphere
    collider = sim.Collider.from_mesh(body_v, body_f)
    x0, _ = grid_mesh(4, 0.3)
    x0 = bumpy(x0 - [0.15, -0.24, 0.15], rng, 0.02)
    x = torch.tensor(x0, requires_grad=True)

    def f(y):
        return sim.physics_energy(y, cloth, collider, margin=0.02)[term]

    if term == "collision":
        assert float(f(x)) > 0
    assert torch.autograd.gradcheck(f, (x,), eps=1e-7, atol=1e-6, rtol=1e-5)


def test_weights_scale_total(rng):
    rest, faces = curved_rest(4)
    cloth = sim.Cloth.from_mesh(rest, faces)
    x = torch.tensor(bumpy(rest, rng))
    terms = sim.physics_energy(x, cloth, weights={"strain": 0.2, "bend": 5.0})
    expected = 0.2 * terms["strain"] + 5.0 * terms["bend"] + terms["gravity"]
    assert float(terms["total"]) == pytest.approx(float(expected), rel=1e-12)


def test_float32_follows_float64(rng):
    rest, faces = curved_rest(5)
    cloth = sim.Cloth.from_mesh(rest, faces)
    x64 = torch.tensor(bumpy(rest, rng), requires_grad=True)
    x32 = x64.detach().float().requires_grad_()
    t64 = sim.physics_energy(x64, cloth)
    t32 = sim.physics_energy(x32, cloth)
    assert t32["total"].dtype == torch.float32
    assert float(t32["total"]) == pytest.approx(float(t64["total"]), rel=1e-4)
    t32["total"].backward()
    t64["total"].backward()
    torch.testing.assert_close(x32.grad.double(), x64.grad, rtol=1e-3,
                               atol=1e-4 * float(x64.grad.abs().max()))


def test_numpy_and_integer_inputs_work():
    rest, faces = grid_mesh(3, 2.0)
    cloth = sim.Cloth.from_mesh(rest, faces.astype(np.int32))
    terms = sim.physics_energy(rest.astype(np.int64), cloth)  # integer positions -> float32
    assert terms["total"].dtype == torch.float32
    assert float(terms["strain"]) == pytest.approx(0.0, abs=1e-6)


def test_rest_state_has_no_strain_or_bend_and_rigid_motion_keeps_it(rng):
    rest, faces = curved_rest(6)
    cloth = sim.Cloth.from_mesh(rest, faces)
    x = torch.tensor(bumpy(rest, rng, 0.01))
    rot, shift = random_rotation(rng), rng.normal(size=3)
    moved = x @ torch.tensor(rot).T + torch.tensor(shift)
    at_rest = sim.physics_energy(torch.tensor(rest), cloth)
    assert abs(float(at_rest["strain"])) < 1e-20
    assert abs(float(at_rest["bend"])) < 1e-20
    t0, t1 = sim.physics_energy(x, cloth), sim.physics_energy(moved, cloth)
    assert float(t0["strain"]) > 0 and float(t0["bend"]) > 0
    for name in ("strain", "bend"):
        assert float(t1[name]) == pytest.approx(float(t0[name]), rel=1e-9)


def test_flat_pattern_rest_state_after_rigid_motion(rng):
    pos, faces = grid_mesh(5, 0.5)
    uv = pos[:, [0, 2]]
    cloth = sim.Cloth.from_pattern(uv, faces)
    placed = pos @ random_rotation(rng).T + rng.normal(size=3)
    terms = sim.physics_energy(placed, cloth)
    assert float(terms["strain"]) < 1e-20 and float(terms["bend"]) < 1e-20


def test_gravity_is_linear_in_height(rng):
    rest, faces = curved_rest(4)
    cloth = sim.Cloth.from_mesh(rest, faces)
    x = torch.tensor(bumpy(rest, rng))
    g = [float(sim.physics_energy(x + torch.tensor([0.0, h, 0.0]), cloth)["gravity"])
         for h in (0.0, 1.0, 2.5)]
    mass = float(cloth.vertex_mass.sum())
    assert g[1] - g[0] == pytest.approx(sim.GRAVITY * mass, rel=1e-12)
    assert g[2] - g[0] == pytest.approx(2.5 * sim.GRAVITY * mass, rel=1e-12)
    # sideways motion changes nothing
    side = float(sim.physics_energy(x + torch.tensor([3.0, 0.0, -1.0]), cloth)["gravity"])
    assert side == pytest.approx(g[0], rel=1e-12)


def test_collision_zero_when_far_and_pushes_out_when_inside(sphere):
    body_v, body_f = sphere
    collider = sim.Collider.from_mesh(body_v, body_f)
    pos, faces = grid_mesh(4, 0.1)
    cloth = sim.Cloth.from_mesh(pos, faces)
    far = pos - pos.mean(0) + [0.0, 0.25 + 0.03, 0.0]  # 3 cm above the top
    assert float(sim.physics_energy(far, cloth, collider, margin=0.01)["collision"]) == 0.0
    inside = torch.tensor(pos - pos.mean(0) + [0.0, 0.235, 0.0], requires_grad=True)
    e = sim.physics_energy(inside, cloth, collider, margin=0.002)["collision"]
    assert float(e) > 0
    e.backward()
    force = -inside.grad
    outward = torch.nn.functional.normalize(inside.detach(), dim=1)
    assert bool(((force * outward).sum(1) > 0).all())


def test_collision_reaches_only_within_query_radius(sphere):
    body_v, body_f = sphere
    pos, faces = grid_mesh(3, 0.02)
    cloth = sim.Cloth.from_mesh(pos, faces)
    deep = pos - pos.mean(0) + [0.0, 0.25 - 0.04, 0.0]  # 4 cm inside
    wide = sim.Collider.from_mesh(body_v, body_f, query_radius=0.06)
    narrow = sim.Collider.from_mesh(body_v, body_f, query_radius=0.02)
    assert float(sim.physics_energy(deep, cloth, wide)["collision"]) > 0
    assert float(sim.physics_energy(deep, cloth, narrow)["collision"]) == 0.0


def test_collider_update_moves_contacts(sphere):
    body_v, body_f = sphere
    collider = sim.Collider.from_mesh(body_v, body_f)
    pos, faces = grid_mesh(3, 0.05)
    cloth = sim.Cloth.from_mesh(pos, faces)
    x = pos - pos.mean(0) + [0.0, 0.26, 0.0]
    assert float(sim.physics_energy(x, cloth, collider, margin=0.005)["collision"]) == 0.0
    collider.update(body_v + [0.0, 0.02, 0.0])
    assert float(sim.physics_energy(x, cloth, collider, margin=0.005)["collision"]) > 0
    n = collider.vertex_normals()
    radial = torch.nn.functional.normalize(collider.vertices - collider.vertices.mean(0), dim=1)
    assert float((n * radial).sum(1).min()) > 0.9


def test_warm_started_contact_query_matches_a_cold_one(rng, sphere):
    body_v, body_f = sphere
    pos, faces = grid_mesh(6, 0.3)
    x1 = pos - pos.mean(0) + [0.0, 0.24, 0.0] + rng.normal(scale=0.01, size=pos.shape)
    x2 = x1 + rng.normal(scale=0.01, size=pos.shape) + [0.03, -0.01, 0.0]
    collider = sim.Collider.from_mesh(body_v, body_f)
    warm_cloth, cold_cloth = sim.Cloth.from_mesh(pos, faces), sim.Cloth.from_mesh(pos, faces)
    sim.physics_energy(x1, warm_cloth, collider, margin=0.01)  # leaves faces found for x1
    warm = sim.physics_gradient_hessian(x2, warm_cloth, collider, margin=0.01)
    cold = sim.physics_gradient_hessian(x2, cold_cloth, collider, margin=0.01)
    assert float((cold.distance < 0.01).sum()) > 5
    near = cold.distance < 0.01  # farther vertices may report only a bound
    torch.testing.assert_close(warm.distance[near], cold.distance[near], rtol=0, atol=0)
    assert bool((warm.distance[~near] >= 0.01).all())
    torch.testing.assert_close(warm.grad, cold.grad, rtol=0, atol=0)
    # the body moves towards the cloth: what the warm workspace knew must not hide new contacts
    collider.update(body_v * 1.03)
    warm = sim.physics_gradient_hessian(x2, warm_cloth, collider, margin=0.01)
    fresh = sim.physics_gradient_hessian(x2, sim.Cloth.from_mesh(pos, faces), collider, margin=0.01)
    assert int((fresh.distance < 0.01).sum()) > int((cold.distance < 0.01).sum())
    near = fresh.distance < 0.01
    torch.testing.assert_close(warm.distance[near], fresh.distance[near], rtol=0, atol=0)
    assert bool((warm.distance[~near] >= 0.01).all())
    torch.testing.assert_close(warm.grad, fresh.grad, rtol=0, atol=0)


def test_distance_and_normal_match_signed_distance_and_its_finite_difference(rng, sphere):
    body_v, body_f = sphere
    collider = sim.Collider.from_mesh(body_v, body_f, query_radius=0.05)
    # points around the sphere, inside and outside it, and some beyond the query radius
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    x = torch.from_numpy(dirs * rng.uniform(0.21, 0.32, size=(200, 1)))
    d, n = collider.distance_and_normal(x)
    assert d.dtype == torch.float64 and n.shape == (200, 3)
    torch.testing.assert_close(d, collider.signed_distance(x), rtol=0, atol=0)
    found = d < 0.05 - 1e-9
    assert bool(found.any()) and bool((~found).any())
    assert float(n[~found].abs().max()) == 0.0
    torch.testing.assert_close(n[found].norm(dim=1), torch.ones(int(found.sum()),
                                                                 dtype=torch.float64))
    # the gradient of the distance: central differences agree away from the facets' edges
    h = 1e-6
    fd = torch.stack([(collider.signed_distance(x + h * e) - collider.signed_distance(x - h * e))
                      / (2 * h) for e in torch.eye(3, dtype=torch.float64)], dim=1)
    cos = (fd[found] * n[found]).sum(1) / fd[found].norm(dim=1)
    assert float(torch.quantile(cos, 0.9)) > 1 - 1e-6 and float(cos.min()) > 0.9
    # and it points out of the body: along the radius, outside and inside alike
    radial = torch.nn.functional.normalize(x, dim=1)
    assert float((n[found] * radial[found]).sum(1).min()) > 0.8
