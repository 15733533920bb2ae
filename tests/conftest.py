import os
from pathlib import Path

import numpy as np
import pytest
import torch

os.environ.setdefault("WARPGARMENT_KERNEL_CACHE",
                      str(Path(__file__).resolve().parents[1] / ".cache" / "warp"))
torch.set_num_threads(2)


def grid_mesh(n: int = 5, size: float = 0.4, height: float = 0.0):
    """A flat n x n vertex grid in the XZ plane at y = height, faces facing +Y. (V,3), (F,3)."""
    u, v = np.meshgrid(np.linspace(0.0, size, n), np.linspace(0.0, size, n), indexing="ij")
    pos = np.stack([u.ravel(), np.full(n * n, height), v.ravel()], axis=1)
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [[a, b, c], [b, d, c]]
    return pos, np.asarray(faces, dtype=np.int64)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def anny_rest_body():
    from warpgarment.body import body_model

    return body_model("anny").body()
