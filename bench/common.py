"""Shared helpers for the benchmark scripts: timing and the synthetic garment-on-body scene."""

import argparse
import hashlib
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the independent torch reference lives with the tests
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))


def median_time(fn, *, repeats: int = 15, warmup: int = 2) -> float:
    """Median wall time of fn() in seconds, after warm-up calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def tube(around: int, along: int, radius: float, height: float, y0: float = 0.0):
    """Open cylinder about the Y axis: (V, 3) vertices, (F, 3) outward faces, F = 2 around along."""
    theta = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    ys = np.linspace(y0, y0 + height, along + 1)
    yy, tt = np.meshgrid(ys, theta, indexing="ij")
    verts = np.stack([radius * np.sin(tt), yy, radius * np.cos(tt)], -1).reshape(-1, 3)
    faces = []
    for i in range(along):
        for j in range(around):
            a = i * around + j
            b = i * around + (j + 1) % around
            c, d = a + around, b + around
            faces += [[a, b, c], [b, d, c]]
    return verts, np.asarray(faces, dtype=np.int64)


def garment_on_body(triangles: int = 20000, body_vertices: int = 10000, seed: int = 0):
    """A wrinkled tube garment (about ``triangles`` faces) around a capsule torso (about
    ``body_vertices`` vertices); its rest shape is the smooth tube slightly larger, and about a
    tenth of its vertices are within a few millimetres of (or inside) the body."""
    import trimesh

    rng = np.random.default_rng(seed)
    rings = int(round(np.sqrt(body_vertices / 2)))
    body = trimesh.creation.capsule(height=0.5, radius=0.15, count=[2 * rings, rings])
    body.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # Z -> Y
    around = 100
    along = max(1, triangles // (2 * around))
    rest, faces = tube(around, along, radius=0.158, height=0.5, y0=-0.25)
    theta = np.arctan2(rest[:, 0], rest[:, 2])
    wrinkle = 0.006 * np.sin(9 * theta) * np.cos(14 * rest[:, 1]) + rng.normal(0, 0.001, len(rest))
    x = rest.copy()
    x[:, [0, 2]] *= (1.0 + (wrinkle - 0.004) / 0.158)[:, None]
    x[:, 1] *= 0.99
    return np.asarray(body.vertices), np.asarray(body.faces), rest, faces, x


def timing_parser(doc: str, repeats: int = 15) -> argparse.ArgumentParser:
    """A parser for a timing bench: --repeats (timed calls per figure, their median reported)."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--repeats", type=int, default=repeats)
    return p


def samples_parser(doc: str) -> argparse.ArgumentParser:
    """A parser for a bench that fits samples of a synth folder: --data, the sample ids,
    --category and --threads."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("ids", nargs="+")
    p.add_argument("--category", default="shirt")
    p.add_argument("--threads", type=int, default=2)
    return p


def observed_sample(data, sid: str):
    """(sample, Observation, truth) of sample ``sid`` of the folder ``data``: estimated-style
    normals (the corruption seeded by the id), the sample's body and camera; ``truth`` holds
    the true positions, faces and mask for :func:`warpgarment.fit.run.metrics`."""
    from warpgarment.deform.data import sample_body
    from warpgarment.fit import Observation
    from warpgarment.render import Camera
    from warpgarment.synth.corrupt import corrupt_normals
    from warpgarment.synth.sample import read_sample

    s = read_sample(Path(data) / sid)
    rng = np.random.default_rng(int(hashlib.sha256(sid.encode()).hexdigest()[:8], 16) + 1)
    n, m = corrupt_normals(s["normals"], s["mask"], rng, boundary=False)
    obs = Observation(n, m, sample_body(s), Camera.from_dict(s["camera"]))
    truth = {"positions": s["positions"], "faces": s["faces"], "mask": s["mask"]}
    return s, obs, truth


def prior_folders(parser, folders, category: str, limit: int | None = None):
    """(folder, garment records) of each synth folder given to an ISP bench, the first ``limit``
    garments of each; a folder without the category's garments is the parser's error."""
    from warpgarment.isp.data import read_garments

    for data in folders:
        records = read_garments(Path(data), category, None)[:limit]
        if not records:
            parser.error(f"--data {data}: no {category} garments")
        yield data, records


def panel_iou(pred, truth) -> float:
    """IoU of two panels' occupancy maps, both sides together (as ``eval-isp`` measures)."""
    inter = sum((a & b).sum() for a, b in zip(pred, truth))
    union = sum((a | b).sum() for a, b in zip(pred, truth))
    return float(inter / max(union, 1))


def write_json_lines(out, lines) -> None:
    """A bench's JSON lines written to ``out`` (a temporary name moved into place); none given:
    nothing."""
    if out:
        import json

        from warpgarment.io import atomic_path

        with atomic_path(Path(out)) as tmp:
            Path(tmp).write_text("".join(json.dumps(x) + "\n" for x in lines))


def prior_parser(doc: str) -> argparse.ArgumentParser:
    """A parser for a bench of an ISP prior on synth folders: --category, --data (repeatable),
    --weights, --limit, --threads and --out (the JSON lines)."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--category", required=True)
    p.add_argument("--data", required=True, action="append", help="a synth folder (repeatable)")
    p.add_argument("--weights", default=None, help="ISP weights (default: the shipped prior)")
    p.add_argument("--limit", type=int, default=None, help="the first N garments of a folder")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=None, help="the JSON lines written to this file too")
    return p
