"""The ``fit``, ``fit-batch`` and ``eval`` commands: the files a fit writes (meshes, USD, overlays,
fit.json) and the simulation that starts from them, a batch that records failures and resumes
(locally and on Ray), the published processed-folder layout, and bad input."""

import json

import numpy as np
import pytest
from test_fit import quick_settings

from warpgarment.cli import main


def test_fit_warns_when_the_settled_garment_is_not_at_rest(tiny_model, shirts, tiny_table,
                                                             tmp_path, capsys):
    from warpgarment.fit.run import fit_command

    folder = shirts / tiny_table.ids[1]
    settings = quick_settings(1, settle=2)   # two frames: no room for settling's check
    report = fit_command(folder / "normal.png", folder / "mask.png", folder / "body.json",
                         "shirt", str(tmp_path / "fit"), weights=tiny_model[1], quiet=True,
                         settings=settings)   # (out as the command line gives it: a str)
    assert report["states"]["settled"]["at_rest"] is False
    assert "settled.ply did not come to rest in 2 frames" in capsys.readouterr().err


def test_fit_command_writes_everything(tiny_model, shirts, tiny_table, tmp_path):
    _, weights = tiny_model
    folder = shirts / tiny_table.ids[1]
    out = tmp_path / "fit"
    from warpgarment.fit.run import fit_command

    report = fit_command(folder / "normal.png", folder / "mask.png", folder / "body.json",
                         "shirt", out, truth=folder / "sample.npz", weights=weights, quiet=True,
                         settings=quick_settings(5, settle=250))
    report_positions = {}
    for name in ("garment.ply", "settled.ply", "rest.ply", "pattern.png", "pattern.svg",
                 "overlay_raw.png", "overlay_finetune.png", "overlay_vertex.png",
                 "overlay_settle.png", "losses.png", "fit.json", "garment.usdc"):
        assert (out / name).is_file(), name
    assert not (out / "photo_overlay.png").exists()  # no photo given
    data = json.loads((out / "fit.json").read_text())
    assert data == json.loads(json.dumps(report))
    # two states written: garment.ply as the image shows it (after both stages), settled.ply
    # at rest (settled by default), each with its figures
    assert 1 <= data["stages"]["settle"]["iterations"] and "settle" in data["seconds"]
    import trimesh

    for state, stage in (("fitted", "vertex"), ("settled", "settle")):
        got = data["states"][state]
        assert got["stage"] == stage
        assert got["iou"] == data["stages"][stage]["iou"]
        assert got["cd_x1e3"] == data["stages"][stage]["cd_x1e3"]
        mesh = trimesh.load(out / got["file"], process=False)
        positions = report_positions[stage] = np.asarray(mesh.vertices)
        assert positions.shape == (data["vertices"], 3)
    assert np.abs(report_positions["vertex"] - report_positions["settle"]).max() > 1e-4
    settle = data["stages"]["settle"]["losses"]
    assert data["states"]["settled"]["at_rest"] is settle["at_rest"]
    # how the rest pattern was meshed: at the fitted code or blended toward a training code
    assert 0 <= data["pattern"]["latent_blend"] <= 1
    assert set(data["pattern"]["short_seams"]) <= {"side_l", "side_r", "top_l", "top_r"}
    for stage in ("raw", "finetune", "vertex", "settle"):
        assert {"iou", "cd_x1e3", "max_penetration_m"} <= set(data["stages"][stage])
        assert 0 <= data["stages"][stage]["iou"] <= 1
    # each stage records the rate and the visibility it ran with (a shirt: the defaults)
    for stage in ("finetune", "vertex"):
        assert data["stages"][stage]["lr"] == 1e-4
        assert data["stages"][stage]["visibility"] == "two_layers"
    # the stage simulates from the image's pose: the body of frame 0 is the fitted one and
    # ``still`` holds it there
    from warpgarment.commands import simulate_command
    from warpgarment.export import read_garment_stage

    stage = read_garment_stage(out / "garment.usdc")
    spec = json.loads((folder / "body.json").read_text())
    assert set(stage["pose"]) == set(spec["pose"])
    # the stage holds both states (the fitted one selected), as the PLY files have them
    assert stage["state"] == "fitted" and set(stage["states"]) == {"fitted", "settled"}
    for state, stage_name in (("fitted", "vertex"), ("settled", "settle")):
        np.testing.assert_allclose(stage["states"][state], report_positions[stage_name],
                                   atol=1e-5)
    anim = tmp_path / "still.usdc"
    simulate_command(out / "garment.usdc", anim, motion="still", frames=3, quiet=True)
    import usd_export

    frames = {a.name: a for a in usd_export.read_stage(anim)}
    body_frames = frames["body"].points
    assert body_frames.ndim == 3 and len(body_frames) == 4
    np.testing.assert_allclose(body_frames[0], stage["body_points"], atol=1e-5)
    np.testing.assert_allclose(body_frames[-1], stage["body_points"], atol=1e-4)
    # a simulation starts from the settled state by default, from the fitted one on request
    np.testing.assert_allclose(frames["garment"].points[0], report_positions["settle"],
                               atol=1e-5)
    simulate_command(out / "garment.usdc", anim, motion="still", frames=1, start="fitted",
                     quiet=True)
    first = {a.name: a for a in usd_export.read_stage(anim)}["garment"].points[0]
    np.testing.assert_allclose(first, report_positions["vertex"], atol=1e-5)
    with pytest.raises(ValueError, match="--start 'rest'"):
        simulate_command(out / "garment.usdc", anim, start="rest", quiet=True)


def test_fit_command_refuses_bad_input(tiny_model, shirts, tiny_table, tmp_path, capsys):
    """Exit 2, one line naming the file and the problem, nothing left behind."""
    _, weights = tiny_model
    folder = shirts / tiny_table.ids[1]
    args = ["fit", "--normal", str(folder / "normal.png"), "--mask", str(folder / "mask.png"),
            "--body", str(folder / "body.json"), "--category", "shirt", "--weights",
            str(weights), "--out", str(tmp_path / "fit"), "--quiet"]
    bad = tmp_path / "bad"
    empty = tmp_path / "empty.png"
    import cv2

    cv2.imwrite(str(empty), np.zeros((64, 64), np.uint8))
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.full((10, 10), 255, np.uint8))
    body = json.loads((folder / "body.json").read_text())
    del body["camera"]
    no_camera = tmp_path / "body.json"
    no_camera.write_text(json.dumps(body))
    body = json.loads((folder / "body.json").read_text())
    name = next(iter(body["shape"]))
    body["shape"][name] = 1.5
    out_of_range = tmp_path / "range.json"
    out_of_range.write_text(json.dumps(body))
    body["shape"][name], body["pose"] = 0.5, "x"
    bad_pose = tmp_path / "pose.json"
    bad_pose.write_text(json.dumps(body))
    not_image = tmp_path / "text.png"
    not_image.write_text("hello")
    # a third of the mask's pixels grey (128, 128, 128): zero vectors, no direction
    rgb = cv2.imread(str(folder / "normal.png"))
    rows, cols = np.nonzero(cv2.imread(str(folder / "mask.png"), cv2.IMREAD_GRAYSCALE) > 127)
    rgb[rows[::3], cols[::3]] = 128
    grey = tmp_path / "grey.png"
    cv2.imwrite(str(grey), rgb)
    cases = [("--mask", empty, "empty"), ("--mask", small, "10 x 10"),
             ("--body", no_camera, "missing key(s) ['camera']"),
             ("--body", out_of_range, f"shape '{name}' = 1.5, expected a number in [0, 1]"),
             ("--body", bad_pose, "pose is str 'x'"),
             ("--normal", grey, f"{len(rows[::3])} mask pixels have no normal"),
             ("--normal", not_image, "not an image"),
             ("--normal", tmp_path / "nope.png", "no such file"),
             ("--category", "hat", "invalid choice: 'hat'")]
    for flag, value, message in cases:
        capsys.readouterr()
        a = list(args)
        a[a.index("--out") + 1] = str(bad)
        a[a.index(flag) + 1] = str(value)
        try:
            status = main(a)
        except SystemExit as exc:  # argparse's own errors (an unknown category)
            status = exc.code
        assert status == 2, flag
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert message in err and str(value) in err, err
        assert not bad.exists()
    assert main(args[:args.index("--weights")] + ["--weights", str(tmp_path / "w.safetensors"),
                                                   "--out", str(bad)]) == 2
    assert "train-deform" in capsys.readouterr().err and not bad.exists()
    missing = tmp_path / "isp.safetensors"
    assert main(args[:args.index("--out")] + ["--isp", str(missing), "--out", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "train-isp" in err and str(missing) in err and not bad.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".bad")]


def test_fit_and_eval_take_the_prior_d_was_trained_with(shirt_prior, tmp_path):
    """``--isp``: D is paired with the given shape prior (a retrained one), not the shipped."""
    import torch

    from warpgarment.fit.run import load_model
    from warpgarment.isp import ShapePrior

    fewer = ShapePrior("shirt", shirt_prior.net, torch.from_numpy(shirt_prior.latents[:3]),
                       shirt_prior.labels, shirt_prior.domain, shirt_prior.prototype()[0],
                       shirt_prior.coverage)
    fewer.save(tmp_path / "isp.safetensors")
    paired = load_model("shirt", None, str(tmp_path / "isp.safetensors"))
    assert len(paired.prior.latents) == 3
    assert len(load_model("shirt", None).prior.latents) == len(shirt_prior.latents) > 3
    from warpgarment.cli import build_parser

    for command in ("fit", "eval"):
        args = build_parser().parse_args([command, "--category", "shirt", "--out", "o",
                                          "--isp", "p.safetensors"])
        assert args.isp == "p.safetensors"


def test_eval_command(tiny_model, tmp_path, capsys):
    """One short run: every row, its files, the settings it ran by; bad input refused before any
    work (the settings themselves: ``test_the_settings_of_each_category_and_a_users_overrides``;
    the stage-B starts: ``test_stage_b_starts_from_both_and_keeps_the_lower_end``)."""
    _, weights = tiny_model
    out = tmp_path / "eval"
    args = ["eval", "--category", "shirt", "--count", "1", "--seed", "3", "--normals",
            "estimated", "--out", str(out), "--weights", str(weights), "--set",
            "stage_a.iterations=3", "--set", "stage_b.iterations=3", "--size", "64", "--quiet"]
    assert main(args + ["--set", "stage_b.weights.crush=1e4"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["count"] == 1 and line["normals"] == "estimated"
    for row in ("raw", "finetune_only", "vertex_only", "both", "settled", "truth_settled"):
        assert set(line[row]) == {"cd_x1e3", "iou"} and 0 <= line[row]["iou"] <= 1
    for name in ("eval.md", "eval.json", "samples.jsonl", "best_worst.png"):
        assert (out / name).is_file(), name
    assert "| settled |" in (out / "eval.md").read_text()
    assert line["visibility"] == "two_layers" and line["stage_b_start"] == "finetune"  # a shirt
    assert line["stage_a_lr"] == line["stage_b_lr"] == 1e-4
    assert line["stage_b_weights"]["crush"] == 1e4  # what was set is recorded
    rec = json.loads((out / "samples.jsonl").read_text().splitlines()[0])
    assert rec["settle"]["frames"] >= 1 and "stage_b" not in rec  # one start: nothing to record
    assert main(args[:args.index("--count")] + args[args.index("--seed") + 2:]) == 2
    assert "--data DIR" in capsys.readouterr().err  # neither --count/--seed nor --data
    assert main(args + ["--data", str(tmp_path / "none")]) == 2
    assert "not a folder" in capsys.readouterr().err
    for bad, says in ((["--count", "0"], "--count 0"), (["--set", "settle.frames=-1"],
                                                         "settle.frames"),
                      (["--set", "stage_a.lr=0"], "stage_a.lr"), (["--set", "crush"], "--set")):
        assert main(args + bad) == 2
        assert says in capsys.readouterr().err
    assert not (tmp_path / "eval2").exists()


def test_fit_batch_fits_each_folder_records_failures_and_resumes(tiny_model, shirts, tiny_table,
                                                                 tmp_path, capsys):
    import shutil

    from warpgarment.fit.run import fit_batch

    _, weights = tiny_model
    batch = tmp_path / "batch"
    for sid in tiny_table.ids[:2]:
        shutil.copytree(shirts / sid, batch / sid)
    broken = batch / "broken"
    shutil.copytree(shirts / tiny_table.ids[0], broken)
    (broken / "mask.png").write_text("not a png")
    (batch / "notes").mkdir()  # no image: not part of the batch
    out = tmp_path / "out"
    quick = dict(settings=quick_settings(3, settle=2), weights=weights, quiet=True)
    summary = fit_batch(batch, "shirt", out, **quick)
    assert summary["images"] == 3 and summary["fitted"] == 2 and summary["failed"] == 1
    rows = {r["id"]: r for r in map(json.loads, (out / "batch.jsonl").read_text().splitlines())}
    assert "not an image" in rows["broken"]["error"]
    for sid in tiny_table.ids[:2]:
        assert (out / sid / "garment.usdc").is_file()
        for prefix in ("", "settled_"):  # the fitted and the settled garment
            # sample.npz beside the image: the truth
            assert 0 <= rows[sid][prefix + "iou"] <= 1 and rows[sid][prefix + "cd_x1e3"] > 0
    assert not (out / "broken").exists()
    # a second run fits only what is missing
    again = fit_batch(batch, "shirt", out, **quick)
    assert again["skipped"] == 2 and again["failed"] == 1 and again["fitted"] == 0
    # the command line: the summary line, status 1 while an image failed; bad use is status 2
    args = ["fit", "--batch", str(batch), "--category", "shirt", "--out", str(out),
            "--weights", str(weights), "--set", "settle.frames=0", "--quiet"]
    assert main(args) == 1
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["failed"] == 1
    assert main(args + ["--mask", str(batch / "x.png")]) == 2
    assert "--batch" in capsys.readouterr().err
    assert main(args[:2] + [str(tmp_path / "none")] + args[3:]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["fit", "--category", "shirt", "--out", str(out)]) == 2
    assert "--normal is required" in capsys.readouterr().err


def test_fit_batch_on_ray_matches_local_workers(tiny_model, shirts, tiny_table, tmp_path):
    pytest.importorskip("ray")
    import shutil

    from warpgarment.fit.run import fit_batch

    _, weights = tiny_model
    batch = tmp_path / "batch"
    for sid in tiny_table.ids[:2]:
        shutil.copytree(shirts / sid, batch / sid)
    quick = dict(settings=quick_settings(3, settle=2), weights=weights, quiet=True, workers=2)
    local = fit_batch(batch, "shirt", tmp_path / "local", **quick)
    remote = fit_batch(batch, "shirt", tmp_path / "ray", executor="ray", **quick)
    assert local["fitted"] == remote["fitted"] == 2
    rows = [{r["id"]: r for r in map(json.loads, (tmp_path / name / "batch.jsonl").read_text()
                                     .splitlines())} for name in ("local", "ray")]
    for sid in tiny_table.ids[:2]:
        assert (tmp_path / "ray" / sid / "garment.usdc").is_file()
        assert rows[1][sid]["iou"] == pytest.approx(rows[0][sid]["iou"], abs=2e-3)


def test_fit_processed_folder(tiny_model, tmp_path, monkeypatch, capsys):
    """``fit --processed``: the published layout in, the fit and the inputs made from it out."""
    from test_processed import anny_as_smpl, published_scene

    import warpgarment.fit.processed as processed

    _, weights = tiny_model
    smpl = anny_as_smpl(tmp_path / "ANNY_AS_SMPL.npz")
    published_scene(tmp_path / "photo", smpl, label=60)
    real_convert = processed.convert_processed

    def short_convert(*args, **kwargs):
        return real_convert(*args, **kwargs, registration={"joint_iterations": 20,
                                                           "surface_iterations": 20})

    monkeypatch.setattr(processed, "convert_processed", short_convert)
    out = tmp_path / "fit"
    base = ["fit", "--processed", str(tmp_path / "photo"), "--category", "shirt", "--weights",
            str(weights), "--out", str(out), "--quiet", "--set", "settle.frames=2", "--set",
            "stage_a.iterations=3", "--set", "stage_b.iterations=3"]
    assert main(base) == 2
    assert "needs --smpl-model" in capsys.readouterr().err and not out.exists()
    assert main(base + ["--smpl-model", str(smpl), "--normal", "n.png"]) == 2
    assert "not --normal" in capsys.readouterr().err and not out.exists()
    assert main(base + ["--smpl-model", str(smpl)]) == 0
    report = json.loads((out / "fit.json").read_text())
    assert report["processed"]["image"] == "img"
    assert report["processed"]["label_agreement_iou"] > 0.9
    for name in ("normal.png", "mask.png", "body.json", "processed.json"):
        assert (out / "inputs" / name).is_file(), name
    assert (out / "garment.usdc").is_file()
