import os
from pathlib import Path

import numpy as np
import pytest
import torch

os.environ.setdefault("WARPGARMENT_KERNEL_CACHE",
                      str(Path(__file__).resolve().parents[1] / ".cache" / "warp"))
os.environ.setdefault("WARPGARMENT_PRIOR_CACHE",
                      str(Path(__file__).resolve().parents[1] / ".cache" / "isp"))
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


@pytest.fixture
def tracings(monkeypatch):
    """Stand-ins for ``ShapePrior.pattern`` and ``warpgarment.sewing.sew``: ``.tried`` records
    each tracing that ``ShapePrior.mesh`` tries as (resolution, project, opening), and a pattern
    sews where ``.sews(tried[-1])`` is true (set it in the test)."""
    import types

    import warpgarment.sewing as sewing_module
    from warpgarment.isp.prior import ShapePrior

    real_sew, real_pattern = sewing_module.sew, ShapePrior.pattern
    state = types.SimpleNamespace(tried=[], sews=lambda tracing: True)

    def pattern(self, z, resolution=None, **kwargs):
        state.tried.append((resolution, kwargs["project"], kwargs["opening"]))
        return real_pattern(self, z, resolution, **kwargs)

    def sew(pattern_, spacing):
        if not state.sews(state.tried[-1]):
            raise ValueError("could not be sewn: a stand-in")
        return real_sew(pattern_, spacing)

    monkeypatch.setattr(ShapePrior, "pattern", pattern)
    monkeypatch.setattr(sewing_module, "sew", sew)
    return state


@pytest.fixture(scope="session")
def anny_rest_body():
    from warpgarment.body import body_model

    return body_model("anny").body()


# -- a tiny deformation model D (shared by the D and fitter tests) ------------------------------

def _tiny_config():
    from warpgarment.deform import DeformConfig

    return DeformConfig(normal_encoder="convnext_zepto_rms", body_encoder="convnext_zepto_rms",
                        feature=32, embed=16, width=64, layers=4, image_size=64)


TINY_GRID = 16


@pytest.fixture(scope="session")
def shirts(tmp_path_factory):
    """Two shirts, two deformed states each, 64 px."""
    from warpgarment.synth import SynthConfig, synthesize

    out = tmp_path_factory.mktemp("shirts")
    synthesize(SynthConfig(category="shirt", count=2, seed=3, samples_per_garment=2, size=64,
                           spacing=0.05), out, quiet=True)
    return out


@pytest.fixture(scope="session")
def shirt_prior():
    from warpgarment.isp import ShapePrior

    return ShapePrior.load("shirt")


@pytest.fixture(scope="session")
def tiny_table(shirts, shirt_prior, tmp_path_factory):
    """D's table of the two shirts (a 16 x 16 lattice, 64 px images)."""
    from warpgarment.deform.data import build_table
    from warpgarment.deform.train import _load

    work = tmp_path_factory.mktemp("work")
    return _load(build_table(shirts, "shirt", shirt_prior, work, grid=TINY_GRID, image_size=64,
                             progress=False))


@pytest.fixture(scope="session")
def tiny_deform(tiny_table):
    """A tiny D trained on two samples (one per garment) with their true normals."""
    torch.manual_seed(0)
    from warpgarment.deform import DeformNet, DeformSettings
    from warpgarment.deform.train import _batch, _losses

    net = DeformNet(_tiny_config())
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    settings = DeformSettings(points=128)
    idx = np.array([0, 2])
    rng = np.random.default_rng(0)
    history = []
    for step in range(400):
        if step == 300:
            for g in opt.param_groups:
                g["lr"] = 5e-4
        images, t = _batch(tiny_table, idx, rng, settings, augment=False,
                           estimated=np.zeros(2, bool))
        loss, parts = _losses(net, images, t, settings)
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(parts)
    return net.eval(), history




@pytest.fixture(scope="session")
def tiny_model(tiny_deform, shirt_prior, tmp_path_factory):
    """The tiny D as a loaded model and its weights file."""
    from warpgarment.deform import DeformationModel
    from warpgarment.deform.predict import save_weights

    path = tmp_path_factory.mktemp("d") / "shirt.safetensors"
    save_weights(tiny_deform[0], "shirt", path)
    return DeformationModel.load("shirt", path, prior=shirt_prior), path


SLOW_FIXTURES = {"shirts", "tiny_table", "tiny_deform", "tiny_model", "tiny", "records",
                 "tiny_prior", "skirt", "demo"}
"""Fixtures that synthesise data, drape garments or train a model: a test using one of them is
in the slow tier (``pytest -m "not slow"`` runs the rest)."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _torch_threads():
    """Every test starts on the suite's two torch threads (results of the simulator depend on the
    thread count, and some code under test changes it)."""
    torch.set_num_threads(2)
    yield
