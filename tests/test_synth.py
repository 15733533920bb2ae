"""The data factory: a tiny dataset's layout and contents, byte-identical reruns (in this process
and in worker processes), resuming, Ray, bad input, drape checks, estimated-normal imitation."""

import dataclasses
import hashlib
import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from warpgarment.cli import main
from warpgarment.pattern import CATEGORIES
from warpgarment.synth import (SAMPLE_KEYS, SynthConfig, check_drape, corrupt_normals,
                               read_manifest, read_sample, synthesize)
from warpgarment.synth.sample import CANONICAL_KEYS, OPTIONAL_KEYS

TINY = dict(category="skirt", count=2, seed=5, samples_per_garment=2, size=64, spacing=0.05)


def _digests(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.parent != folder}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    report = synthesize(SynthConfig(**TINY), out, quiet=True)
    return out, report


def test_tiny_dataset_layout(tiny):
    out, report = tiny
    assert report["samples_made"] == 4 and report["rejected"] == 0
    rows = read_manifest(out)
    assert len(rows) == 4
    for sid, row in rows.items():
        folder = out / sid
        assert sorted(p.name for p in folder.iterdir()) == ["body.json", "garment.ply",
                                                             "mask.png", "normal.png",
                                                             "sample.npz"]
        assert stat.S_IMODE(os.stat(folder / "sample.npz").st_mode) & 0o044  # readable by others
        s = read_sample(folder)
        assert set(SAMPLE_KEYS) - OPTIONAL_KEYS <= set(s)
        v, f = s["positions"], s["faces"]
        assert v.shape == s["rest_positions"].shape and f.max() < len(v)
        assert s["face_uv"].shape == (len(f), 3, 2) and s["uv"].shape == (len(v), 2)
        assert s["mask"].shape == (64, 64) and s["mask"].any()
        assert np.allclose(np.linalg.norm(s["normals"][s["mask"]], axis=-1), 1, atol=1e-4)
        assert (s["normals"][~s["mask"]] == 0).all()
        assert s["front_parts"].max() <= 16 and s["front_xyz"].dtype == np.float16
        assert s["body"]["backend"] == "anny" and s["body"]["camera"]["width"] == 64
        assert row["split"] in ("train", "val", "test") and row["motion"]
        # the garment moved with the body: the deformed state is not the rest state
        assert np.abs(s["positions"] - s["rest_positions"]).max() > 0.01
        # the body.json's body, rebuilt, is the stored one
    first = read_sample(out / sorted(rows)[0])
    from warpgarment.body import body_model

    b = first["body"]
    rebuilt = body_model("anny").body(shape=b["shape"], pose=b["pose"]).vertices + b["offset"]
    assert np.abs(rebuilt - first["body_vertices"]).max() < 1e-5
    # a garment's samples share its split
    by_garment = {}
    for row in rows.values():
        by_garment.setdefault(row["garment"], set()).add(row["split"])
    assert all(len(s) == 1 for s in by_garment.values())
    assert (out / "preview.png").is_file()
    # the folder records the command that makes it, which the training cards quote
    from warpgarment.isp.train import data_command

    run, = json.loads((out / "synth.json").read_text())["runs"]
    assert run["command"] == SynthConfig(**TINY).command(out) and "revision" in run
    assert data_command(out, "skirt") == run["command"]


def test_a_resumed_run_keeps_the_revisions_that_made_the_folder(tmp_path, monkeypatch):
    import warpgarment.io as io
    from warpgarment.isp.train import data_revision
    from warpgarment.synth.run import record_run

    def run(config, revision):
        monkeypatch.setattr(io, "code_revision", lambda: revision)
        record_run(config, tmp_path)
        return {(r["category"], r["seed"]): r
                for r in json.loads((tmp_path / "synth.json").read_text())["runs"]}

    first = SynthConfig(category="skirt", count=200)
    run(first, "aaa")
    runs = run(SynthConfig(category="skirt", count=600), "bbb")   # extended by other code
    assert runs["skirt", 0]["revision"] == "bbb"
    assert runs["skirt", 0]["earlier_revisions"] == ["aaa"]
    assert runs["skirt", 0]["command"] == SynthConfig(category="skirt", count=600).command(
        tmp_path)
    runs = run(SynthConfig(category="skirt", count=600), "ccc")   # and again
    assert runs["skirt", 0]["earlier_revisions"] == ["aaa", "bbb"]
    runs = run(SynthConfig(category="skirt", count=600), "ccc")   # resumed by the same code
    assert runs["skirt", 0]["earlier_revisions"] == ["aaa", "bbb"]
    runs = run(SynthConfig(category="shirt", count=5), "ccc")     # another category: its own
    assert "earlier_revisions" not in runs["shirt", 0]
    assert data_revision(tmp_path, "skirt") == "aaa bbb ccc"
    assert data_revision(tmp_path, "shirt") == "ccc"


def test_recorded_command_makes_the_same_config(tmp_path):
    import shlex

    from warpgarment.cli import build_parser
    from warpgarment.cli.data import synth_config

    template = Path(__file__).resolve().parents[2] / "shared" / "patterns" / "skirt_4_panels.json"
    config = SynthConfig(category="skirt", count=7, seed=3, samples_per_garment=2, size=96,
                         spacing=0.041, shape=(("age", 0.4), ("weight", 0.523456789)),
                         designs="all", templates=(str(template),), holdout=("skirt_8_panels",),
                         motions=("walk", "twirl"))
    words = shlex.split(config.command(tmp_path / "out"))
    assert words[0] == "warpgarment"
    assert synth_config(build_parser().parse_args(words[1:])) == config
    plain = SynthConfig(category="shirt", count=2)
    assert synth_config(build_parser().parse_args(shlex.split(plain.command("d"))[1:])) == plain
    assert plain.command("d") == ("warpgarment synth --category shirt --count 2 --seed 0 "
                                  "--samples-per-garment 6 --out d")


def test_rerun_in_workers_is_byte_identical_and_resumes(tiny, tmp_path):
    out, _ = tiny
    again = tmp_path / "again"
    report = synthesize(SynthConfig(**TINY), again, workers=2, quiet=True)
    assert report["samples_made"] == 4
    assert _digests(again) == _digests(out)
    # resume: a finished run does nothing; a lost sample is made again, the same
    assert synthesize(SynthConfig(**TINY), again, quiet=True)["garments_run"] == 0
    lost = sorted(read_manifest(again))[1]
    for p in (again / lost).iterdir():
        p.unlink()
    (again / lost).rmdir()
    report = synthesize(SynthConfig(**TINY), again, quiet=True)
    assert report["garments_run"] == 1 and report["samples_made"] == 1
    assert _digests(again) == _digests(out)
    assert not [p for p in again.iterdir() if p.name.startswith(".") and p.name != ".lock"]


@pytest.mark.slow
def test_a_garments_rest_does_not_depend_on_its_samples(tiny, tmp_path):
    # ISP learns the rest states alone: one small sample a garment makes the same rests
    out, _ = tiny
    config = SynthConfig(**{**TINY, "samples_per_garment": 1, "size": 32})
    assert synthesize(config, tmp_path / "one", quiet=True)["samples_made"] == 2
    for sid in read_manifest(tmp_path / "one"):
        one, full = read_sample(tmp_path / "one" / sid), read_sample(out / sid)
        assert one["mask"].shape == (32, 32)
        for key in ("rest_positions", "faces", "face_uv", "panel_ids", "garment_seed"):
            assert np.array_equal(one[key], full[key]), key


def test_ray_executor_matches_local(tiny, tmp_path):
    pytest.importorskip("ray")
    out, _ = tiny
    report = synthesize(SynthConfig(**TINY), tmp_path / "ray", executor="ray", quiet=True)
    assert report["samples_made"] == 4
    assert _digests(tmp_path / "ray") == _digests(out)


@pytest.mark.parametrize("args, message", [
    (["--category", "hat", "--count", "1"], "--category 'hat'"),
    (["--category", "skirt", "--count", "0"], "--count 0"),
    (["--category", "skirt", "--count", "1", "--shape", "height=0.95"], "height=0.95"),
    (["--category", "skirt", "--count", "1", "--shape", "wings=0.5"], "unknown phenotype"),
    (["--category", "skirt", "--count", "1", "--samples-per-garment", "0"],
     "--samples-per-garment"),
])
def test_bad_synth_arguments(args, message, tmp_path, capsys):
    assert main(["synth", *args, "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_synth_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["synth", "--category", "skirt", "--count", "1", "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("category", CATEGORIES)
def test_drapes_of_other_seeds_pass_the_factory_checks(category, anny_rest_body):
    from warpgarment.body.measure import measure
    from warpgarment.garment import drape
    from warpgarment.pattern import make_pattern

    for seed in (17, 23):
        g = drape(make_pattern(category, measure(anny_rest_body), seed=seed), anny_rest_body,
                  spacing=0.04)
        assert check_drape(g, anny_rest_body) == "", (category, seed)
    # a garment that slid down the body (a snug waistband at the hips' widest girth did) is not
    # kept
    fallen = dataclasses.replace(g, rest_positions=g.rest_positions - [0.0, 0.35, 0.0])
    drop = float(np.median(g.uv[:, 1] - g.rest_positions[:, 1])) + 0.35
    assert check_drape(fallen, anny_rest_body) == f"slid {drop * 100:.0f} cm down the body"


def _sphere_normals(size=96):
    y, x = (np.mgrid[:size, :size] + 0.5 - size / 2) / (size * 0.4)
    r2 = x**2 + y**2
    mask = r2 < 1
    n = np.stack([x, -y, np.sqrt(np.clip(1 - r2, 0, 1))], -1)
    n[~mask] = 0
    return n.astype(np.float32), mask


def test_corrupt_normals():
    n, mask = _sphere_normals()
    a, ma = corrupt_normals(n, mask, np.random.default_rng(3))
    b, mb = corrupt_normals(n, mask, np.random.default_rng(3))
    assert np.array_equal(a, b) and np.array_equal(ma, mb)            # seeded
    assert np.allclose(np.linalg.norm(a[ma], axis=-1), 1, atol=1e-4)
    assert (a[~ma] == 0).all()
    both = ma & mask
    angle = np.degrees(np.arccos(np.clip((a[both] * n[both]).sum(-1), -1, 1)))
    assert 1.0 < angle.mean() < 15.0                                   # visibly, not wildly off
    iou = (ma & mask).sum() / (ma | mask).sum()
    assert 0.85 < iou < 1.0                                            # boundary moved a little
    c, mc = corrupt_normals(n, mask, np.random.default_rng(3), strength=0.0)
    assert np.array_equal(c, n) and np.array_equal(mc, mask)
    with pytest.raises(ValueError, match="mask"):
        corrupt_normals(n, mask[:10], np.random.default_rng(0))


def test_error_families():
    from warpgarment.synth.corrupt import ERRORS, estimated_normals

    n, mask = _sphere_normals()
    spread = {}
    for errors in ERRORS:
        angles, ious = [], []
        for seed in range(16):
            a, ma = estimated_normals(n, mask, np.random.default_rng(seed), errors=errors)
            b, mb = estimated_normals(n, mask, np.random.default_rng(seed), errors=errors)
            assert np.array_equal(a, b) and np.array_equal(ma, mb)          # seeded
            assert np.allclose(np.linalg.norm(a[ma], axis=-1), 1, atol=1e-4)
            assert (a[~ma] == 0).all()
            both = ma & mask
            angles.append(np.degrees(np.arccos(np.clip((a[both] * n[both]).sum(-1), -1,
                                                       1))).mean())
            ious.append((ma & mask).sum() / (ma | mask).sum())
        assert 1.0 < min(angles) and max(angles) < 15.0                     # off, not wildly
        assert 0.8 < min(ious) and max(ious) < 1.0                          # the boundary moved
        spread[errors] = (np.ptp(angles), np.ptp(ious))
        # only the normals are estimated: the given mask is kept
        _, kept = estimated_normals(n, mask, np.random.default_rng(0), errors=errors,
                                    boundary=False)
        assert np.array_equal(kept, mask)
    # the wide family spans more than the estimator's, in the normals and at the boundary
    assert spread["wide"][0] > spread["estimator"][0]
    assert spread["wide"][1] > spread["estimator"][1]
    # the default family is the estimator imitation itself
    a, ma = estimated_normals(n, mask, np.random.default_rng(5))
    b, mb = corrupt_normals(n, mask, np.random.default_rng(5))
    assert np.array_equal(a, b) and np.array_equal(ma, mb)
    with pytest.raises(ValueError, match="errors 'sapiens'"):
        estimated_normals(n, mask, np.random.default_rng(0), errors="sapiens")


def test_split_is_a_function_of_the_garment_seed():
    from warpgarment.synth import split_of

    splits = [split_of(s) for s in range(2000)]
    assert splits == [split_of(s) for s in range(2000)]
    share = {k: splits.count(k) / len(splits) for k in ("train", "val", "test")}
    assert 0.07 < share["test"] < 0.13 and 0.03 < share["val"] < 0.07
    assert json.dumps(share)


SHARED = Path(__file__).resolve().parents[2] / "shared" / "patterns"


def test_design_sources_are_checked_and_drawn_by_index(tmp_path):
    with pytest.raises(ValueError, match="--designs 'mine'"):
        SynthConfig(category="skirt", count=1, designs="mine")
    with pytest.raises(ValueError, match="--motions \\['dance'\\]"):
        SynthConfig(category="skirt", count=1, motions=("walk", "dance"))
    from warpgarment.synth.factory import _motion_poses

    wide = SynthConfig(category="skirt", count=1, motions=("twirl", "step_stop"))
    assert {_motion_poses(wide, i)[0] for i in range(12)} == {"twirl", "step_stop"}
    assert SynthConfig(category="skirt", count=1, designs="wide").template_files() is not None
    with pytest.raises(ValueError, match="no trousers template"):
        SynthConfig(category="trousers", count=1, designs="templates",
                    templates=(str(tmp_path / "skirt_x.json"),))
    if not SHARED.is_dir():
        pytest.skip("no shared/patterns")
    from warpgarment.synth.factory import design_source

    skirts = [p.stem for p in SynthConfig(category="skirt", count=1,
                                          designs="templates").template_files()]
    assert "skirt_4_panels" in skirts and "tee" not in skirts
    held = SynthConfig(category="skirt", count=1, designs="templates",
                       holdout=("skirt_4_panels",))
    assert "skirt_4_panels" not in [p.stem for p in held.template_files()]
    mixed = SynthConfig(category="skirt", count=40, designs="all", seed=2)
    drawn = [design_source(mixed, i) for i in range(40)]
    assert drawn == [design_source(mixed, i) for i in range(40)]
    assert 8 < sum(d is None for d in drawn) < 32
    assert not any(d and "skirt_4_panels" in d for d in
                   (design_source(held, i) for i in range(20)))


@pytest.mark.slow
def test_a_template_garment_is_cut_into_canonical_panels(tmp_path):
    path = SHARED / "skirt_4_panels.json"
    if not path.is_file():
        pytest.skip("no shared/patterns")
    from warpgarment.isp.data import read_garments

    out = tmp_path / "syn"
    main(["synth", "--category", "skirt", "--count", "1", "--samples-per-garment", "1",
          "--size", "64", "--spacing", "0.05", "--designs", "templates", "--template",
          str(path), "--out", str(out), "--quiet"])
    (row,) = read_manifest(out).values()
    assert row["design_source"] == "template" and row["template"] == "skirt_4_panels"
    s = read_sample(out / row["id"])
    assert CANONICAL_KEYS <= set(s)
    assert s["canon_face_uv"].shape == s["face_uv"].shape
    # the waistband the cut garment was simulated with (its waistband panel's faces)
    assert s["face_stiffness"].shape == (len(s["faces"]),) and (s["face_stiffness"] > 1).any()
    assert set(s["canon_panel_ids"]) == {0, 1} and list(s["canon_panel_sides"]) == [1, -1]
    (rec,) = read_garments(out, "skirt", splits=None)
    assert [p.name for p in rec.pattern.panels] == ["front", "back"]
    for p in rec.pattern.panels:
        assert set(p.labels) == {"hem", "waist", "side_l", "side_r"}
    # the sample's own sewing coordinates stay the rest metric: four source panels
    assert len(s["panel_names"]) == 4


@pytest.mark.slow
def test_hands_hold_a_skirt_out():
    """``hold_out``: a hand takes the skirt at its moment and the cloth moves out with it (the
    hand, 11 cm out by the end, is still at the cloth, which reaches 5 cm further out than the
    skirt at rest), with no vertex in the body."""
    import io

    from warpgarment.body import PART_NAMES, body_model, builtin_motion
    from warpgarment.synth.factory import garment_task

    assert [h.part for h in builtin_motion("hold_out").holds] == ["hand_l", "hand_r"]
    config = SynthConfig(category="skirt", count=1, seed=3, samples_per_garment=2,
                         motions=("hold_out",))
    rows, files = garment_task(config, 0)
    assert [r["motion"] for r in rows] == ["hold_out"] * 2
    assert max(r["penetration_m"] for r in rows) < 1e-3
    last = np.load(io.BytesIO(files[rows[-1]["id"]]["sample.npz"]))
    body, x, rest_x = last["body_vertices"], last["positions"], last["rest_positions"]
    parts = body_model("anny").body().parts
    gaps = [np.linalg.norm(x - body[parts == PART_NAMES.index(h)].mean(0), axis=1).min()
            for h in ("hand_l", "hand_r")]
    assert min(gaps) < 0.025, gaps
    assert np.abs(x[:, 0]).max() > np.abs(rest_x[:, 0]).max() + 0.05
