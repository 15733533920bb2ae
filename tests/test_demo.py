"""``warpgarment demo`` end to end with the shipped skirt model (fitting stages cut short), and
the example script that fits and animates, run on the demo's input."""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

import usd_export
from warpgarment.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from warpgarment.demo import run_demo

    out = tmp_path_factory.mktemp("demo") / "demo"
    return out, run_demo(out, frames=3, stage_iterations=3, quiet=True)


def test_demo_writes_the_scene_the_fit_and_the_walk(demo):
    out, report = demo
    assert json.loads((out / "demo.json").read_text()) == report
    for name in ("input/normal.png", "input/mask.png", "input/body.json", "fit/garment.usdc",
                 "fit/fit.json", "fit/overlay_settle.png", "walk.usdc", "walk.png", "demo.png"):
        assert (out / name).is_file(), name
    assert (out / "scene" / report["scene"] / "sample.npz").is_file()
    # the fit is scored against the scene's own truth, at every stage
    for stage in ("raw", "finetune", "vertex", "settle"):
        assert report["stages"][stage]["cd_x1e3"] > 0
        assert 0 < report["stages"][stage]["iou"] <= 1
    assert report["walk"]["frames"] == 3
    garment = {a.name: a for a in usd_export.read_stage(out / "walk.usdc")}["garment"]
    assert garment.points.shape[0] == 4
    assert usd_export.validation_errors(out / "walk.usdc") == []
    # the input normals are an estimator's, not the renderer's
    import cv2

    given = cv2.imread(str(out / "input" / "normal.png")).astype(int)
    true = cv2.imread(str(out / "scene" / report["scene"] / "normal.png")).astype(int)
    inside = cv2.imread(str(out / "input" / "mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    assert given.shape == true.shape and inside.any()
    assert np.abs(given - true)[inside].mean() > 2


def test_demo_bad_arguments(tmp_path, capsys, monkeypatch):
    import warpgarment.deform.predict as predict

    # every category ships a model: a weights folder without the jacket's stands for one that
    # does not
    monkeypatch.setattr(predict, "WEIGHTS_DIR", tmp_path / "weights")
    assert main(["demo", "--out", str(tmp_path / "d"), "--category", "jacket", "--quiet"]) == 2
    assert "no shipped deformation model" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(["demo", "--out", str(tmp_path / "d"), "--frames", "0", "--quiet"]) == 2
    assert not (tmp_path / "d").exists()


def test_example_fits_and_animates(demo, tmp_path, capsys):
    out, _ = demo
    script = runpy.run_path(str(ROOT / "examples" / "fit_and_simulate.py"))
    summary = script["main"](["--input", str(out / "input"), "--out", str(tmp_path),
                              "--iterations", "3", "--frames", "4"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == summary
    for name in ("fitted.usdc", "walk.usdc", "walk.png"):
        assert (tmp_path / name).is_file(), name
    assets = {a.name: a for a in usd_export.read_stage(tmp_path / "walk.usdc")}
    assert assets["garment"].points.shape[:2] == (5, summary["vertices"])
    assert assets["body"].points.shape[0] == 5
    # the garment follows the walking body
    g, b = assets["garment"].points, assets["body"].points
    assert np.abs(b[-1] - b[0]).max() > 1e-3
    assert np.linalg.norm(g[-1] - g[0], axis=1).mean() > 1e-4
    assert summary["walk_max_penetration_m"] < 0.02
