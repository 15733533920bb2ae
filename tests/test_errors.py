"""Bad input gets a ValueError that names the input and the problem."""

import numpy as np
import pytest
import torch
from conftest import grid_mesh

import sim


@pytest.fixture(scope="module")
def cloth():
    pos, faces = grid_mesh(3, 0.2)
    return sim.Cloth.from_mesh(pos, faces)


def test_faces_not_triangles():
    pos, faces = grid_mesh(3)
    with pytest.raises(ValueError, match=r"faces: expected triangles of shape \(F, 3\)"):
        sim.Cloth.from_mesh(pos, np.zeros((4, 4), dtype=int))


def test_face_index_out_of_range():
    pos, faces = grid_mesh(3)
    faces = faces.copy()
    faces[2, 1] = 99
    with pytest.raises(ValueError, match="vertex index out of range"):
        sim.Cloth.from_mesh(pos, faces)


def test_float_faces_rejected():
    pos, faces = grid_mesh(3)
    with pytest.raises(ValueError, match="integer vertex indices"):
        sim.Cloth.from_mesh(pos, faces + 0.5)


def test_degenerate_rest_triangle():
    pos, faces = grid_mesh(3)
    pos = pos.copy()
    pos[4] = (pos[3] + pos[5]) / 2  # collinear with two neighbours
    pos[4, 1] = 0.0
    pos[1], pos[7] = pos[1], pos[7]
    faces = np.vstack([faces, [[3, 4, 5]]])
    with pytest.raises(ValueError, match="degenerate"):
        sim.Cloth.from_pattern(pos[:, [0, 2]], np.array([[3, 4, 5]]))


def test_repeated_vertex_in_face():
    pos, _ = grid_mesh(3)
    with pytest.raises(ValueError, match="repeats a vertex"):
        sim.Cloth.from_mesh(pos, np.array([[0, 1, 1]]))


def test_non_manifold_edge():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -1, 0]], float)
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(ValueError, match="more than two faces"):
        sim.Cloth.from_mesh(pos, faces)


def test_inconsistent_orientation():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    with pytest.raises(ValueError, match="not consistently oriented"):
        sim.Cloth.from_mesh(pos, np.array([[0, 1, 2], [1, 2, 3]]))


def test_nan_positions(cloth):
    x = torch.zeros(cloth.vertex_count, 3)
    x[4, 1] = float("nan")
    with pytest.raises(ValueError, match=r"x: contains NaN or inf \(first at vertex 4\)"):
        sim.physics_energy(x, cloth)


def test_nan_rest_positions():
    pos, faces = grid_mesh(3)
    pos = pos.copy()
    pos[2, 0] = np.inf
    with pytest.raises(ValueError, match="rest_positions: contains NaN or inf"):
        sim.Cloth.from_mesh(pos, faces)


def test_mismatched_shapes(cloth):
    with pytest.raises(ValueError, match=f"expected {cloth.vertex_count} vertices"):
        sim.physics_energy(torch.zeros(cloth.vertex_count + 1, 3), cloth)
    with pytest.raises(ValueError, match=r"x: expected shape"):
        sim.physics_energy(torch.zeros(cloth.vertex_count, 2), cloth)


def test_collider_without_faces():
    with pytest.raises(ValueError, match="collider faces: the collider has no faces"):
        sim.Collider.from_mesh(np.zeros((3, 3)), np.zeros((0, 3), dtype=int))


def test_collider_update_with_wrong_count():
    pos, faces = grid_mesh(3)
    col = sim.Collider.from_mesh(pos, faces)
    with pytest.raises(ValueError, match="expected 9 vertices"):
        col.update(pos[:5])


def test_unknown_weight_and_bad_margin(cloth):
    x = torch.zeros(cloth.vertex_count, 3)
    with pytest.raises(ValueError, match="weights: unknown term"):
        sim.physics_energy(x, cloth, weights={"stretch": 1.0})
    with pytest.raises(ValueError, match="margin"):
        sim.physics_energy(x, cloth, margin=-1.0)


def test_bad_material():
    with pytest.raises(ValueError, match="Material.poisson_ratio"):
        sim.Material(poisson_ratio=0.5)
    with pytest.raises(ValueError, match="material preset"):
        sim.Material.preset("wool")
