"""The command line: the demo runs end to end; bad input ends in one line and exit status 2."""

import json

import numpy as np
import pytest

import usd_export
from warpgarment.cli import main


def test_demo_writes_everything(tmp_path, capsys):
    assert main(["drape-demo", "--out", str(tmp_path), "--frames", "6", "--resolution", "9",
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
    assert main(["drape-demo", "--out", str(tmp_path), "--frames", "1", "--resolution", "1",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("warpgarment: error:") and err.count("\n") == 1


def test_render_draws_nearest_surface():
    from warpgarment.render import PreviewMesh, preview

    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    near = PreviewMesh(quad * 0.5 + [0, 0, 1], faces, (1.0, 0.0, 0.0))
    far = PreviewMesh(quad, faces, (0.0, 0.0, 1.0))
    img = preview([far, near], size=64, pitch=0.0)
    centre, corner = img[32, 32], img[4, 4]
    assert centre[0] > 150 and centre[2] < 60  # red square in front
    assert corner[2] > 150 and corner[0] < 60  # blue behind, visible around it


@pytest.mark.slow
def test_garment_then_simulate(tmp_path, capsys):
    out = tmp_path / "g"
    stage = tmp_path / "g" / "garment.usda"
    assert main(["garment", "--category", "skirt", "--seed", "3", "--spacing", "0.04", "--out",
                 str(out), "--usd", str(stage), "--quiet"]) == 0
    for name in ("garment.ply", "body.ply", "pattern.png", "drape.png", "garment.json"):
        assert (out / name).stat().st_size > 0
    report = json.loads((out / "garment.json").read_text())
    assert report["largest_seam_gap"] < 1e-3 and report["largest_penetration"] < 1e-3
    assert abs(report["rest_area_ratio"] - 1) < 0.05 and report["design"]["length"] > 0
    assert report["drape_check"] == "ok" and report["largest_angle_draped_deg"] <= 150
    assert usd_export.validation_errors(stage) == []
    garment, body = usd_export.read_stage(stage)
    assert body.attributes["backend"] == "anny" and json.loads(body.attributes["shape"])
    assert garment.panel_names == ("front", "back") and garment.rest_points is not None
    # animation-ready: skinned to the body's skeleton with UsdSkel
    assert len(garment.skeleton.joint_names) > 20
    np.testing.assert_allclose(garment.joint_weights.sum(1), 1.0, atol=1e-5)
    anim = tmp_path / "anim.usda"
    assert main(["simulate", "--stage", str(stage), "--motion", "walk", "--frames", "12",
                 "--out", str(anim), "--quiet"]) == 0
    g, b = usd_export.read_stage(anim)
    assert g.points.shape[0] == 13 and b.points.shape[0] == 13
    assert usd_export.validation_errors(anim) == []
    rows = (tmp_path / "anim.csv").read_text().splitlines()
    assert len(rows) == 13 and rows[0].startswith("frame,")
    sim_report = json.loads((tmp_path / "anim.json").read_text())
    assert sim_report["min_fraction_outside"] >= 0.995
    # the body moved and the skirt followed
    assert float(np.abs(b.points[-1] - b.points[0]).max()) > 0.02
    assert float(np.abs(g.points[-1] - g.points[0]).max()) > 0.005
    # hold_out: the hands take the skirt and hold it out
    held = tmp_path / "held.usda"
    assert main(["simulate", "--stage", str(stage), "--motion", "hold_out", "--frames", "42",
                 "--out", str(held), "--quiet"]) == 0
    g, b = usd_export.read_stage(held)
    from warpgarment.body import PART_NAMES, body_model

    hands = [b.points[-1][body_model("anny").body().parts == PART_NAMES.index(h)].mean(0)
             for h in ("hand_l", "hand_r")]
    assert min(np.linalg.norm(g.points[-1] - c, axis=1).min() for c in hands) < 0.05  # radius
    assert np.abs(g.points[-1][:, 0]).max() > np.abs(g.points[0][:, 0]).max() + 0.03


@pytest.mark.slow
def test_draped_garment_starts_at_rest(tmp_path):
    """Over the first 10 frames with the body still, no vertex of a draped garment moves 2 mm:
    the user's path, the garment command's stage simulated by the simulate command."""
    stage = tmp_path / "garment.usda"
    # knee length: the hem rests on the legs
    assert main(["garment", "--category", "skirt", "--seed", "4", "--spacing", "0.04",
                 "--design", "length=0.5", "--out", str(tmp_path / "g"), "--usd", str(stage),
                 "--quiet"]) == 0
    anim = tmp_path / "still.usda"
    assert main(["simulate", "--stage", str(stage), "--motion", "still", "--frames", "10",
                 "--out", str(anim), "--quiet"]) == 0
    g, b = usd_export.read_stage(anim)
    assert float(np.abs(b.points - b.points[0]).max()) == 0.0  # the body is still
    motion = np.linalg.norm(g.points - g.points[0], axis=-1).max()
    assert motion < 2e-3


def test_missing_stage_is_status_2(tmp_path, capsys):
    assert main(["simulate", "--stage", str(tmp_path / "none.usda"), "--out",
                 str(tmp_path / "a.usda")]) == 2
    assert "no such stage" in capsys.readouterr().err


def test_stage_that_is_not_usd_is_status_2(tmp_path, capsys):
    bad = tmp_path / "notes.usda"
    bad.write_text("this is not a stage\n")
    assert main(["simulate", "--stage", str(bad), "--out", str(tmp_path / "a.usdc")]) == 2
    err = capsys.readouterr().err
    assert "not a readable USD stage" in err and err.count("\n") == 1


def test_outputs_have_the_usual_mode(tmp_path):
    import os
    import stat

    from warpgarment.io import umask, write_json

    write_json(tmp_path / "a.json", {"x": 1})
    assert stat.S_IMODE(os.stat(tmp_path / "a.json").st_mode) == 0o666 & ~umask()


def test_no_cuda_warning_on_a_cpu_machine():
    import subprocess
    import sys

    code = "import sim, torch; sim.physics_energy  ; sim.init_warp(); print('ok')"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout
    assert "CUDA driver" not in r.stderr
