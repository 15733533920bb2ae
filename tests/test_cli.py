"""The command line: the demo runs end to end; bad input ends in one line and exit status 2."""

import json

import numpy as np

import usd_export
from warpgarment.cli import main


def test_demo_writes_everything(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--frames", "6", "--resolution", "9",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "energy terms [J]: strain" in out
    for name in ("drape.ply", "drape.usda", "drape.png", "drape.json"):
        assert (tmp_path / name).stat().st_size > 0
    report = json.loads((tmp_path / "drape.json").read_text())
    assert report["frames"] == 6 and report["max_penetration"] < 1e-3
    cloth, sphere = usd_export.read_stage(tmp_path / "drape.usda")
    assert cloth.points.shape == (7, 81, 3) and sphere.collider
    assert usd_export.validation_errors(tmp_path / "drape.usda") == []
    # the cloth fell
    assert float(cloth.points[-1][:, 1].mean()) < float(cloth.points[0][:, 1].mean())


def test_bad_argument_is_one_line_and_status_2(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--frames", "1", "--resolution", "1",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("warpgarment: error:") and err.count("\n") == 1


def test_render_draws_nearest_surface():
    from warpgarment.render import PreviewMesh, render

    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    near = PreviewMesh(quad * 0.5 + [0, 0, 1], faces, (1.0, 0.0, 0.0))
    far = PreviewMesh(quad, faces, (0.0, 0.0, 1.0))
    img = render([far, near], size=64, pitch=0.0)
    centre, corner = img[32, 32], img[4, 4]
    assert centre[0] > 150 and centre[2] < 60  # red square in front
    assert corner[2] > 150 and corner[0] < 60  # blue behind, visible around it
