"""Small scenes built in code for the simulator tests and examples."""

import numpy as np
import trimesh

from conftest import grid_mesh


def capsule_arm(length=0.4, radius=0.05, count=(16, 8)):
    """A capsule along +X from the origin (the shoulder): (N, 3) vertices, (M, 3) faces."""
    body = trimesh.creation.capsule(height=length - 2 * radius, radius=radius, count=list(count))
    body.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    v = np.asarray(body.vertices) + [length / 2, 0.0, 0.0]
    return v, np.asarray(body.faces)


def tube(around, along, radius, x0, x1):
    """Open tube about the X axis from x0 to x1, outward faces."""
    theta = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    xs = np.linspace(x0, x1, along)
    xx, tt = np.meshgrid(xs, theta, indexing="ij")
    verts = np.stack([xx, radius * np.cos(tt), radius * np.sin(tt)], -1).reshape(-1, 3)
    faces = []
    for i in range(along - 1):
        for j in range(around):
            a, b = i * around + j, i * around + (j + 1) % around
            c, d = a + around, b + around
            faces += [[a, c, b], [b, c, d]]
    return verts, np.asarray(faces)


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def square_over_sphere(n=13, size=0.5, height=0.3):
    pos, faces = grid_mesh(n, size)
    return pos - pos.mean(0) + [0.0, height, 0.0], faces
