"""Running the factory: executors (this process, local worker processes, a Ray cluster), the
manifest, resuming, the progress bar and the run's contact sheet.

``DIR/manifest.jsonl`` holds one JSON line per sample (id, garment, category, garment_seed,
body_seed, motion, frame, yaw, pitch, split, vertices, penetration_m, attempts, seconds) and one
line per rejected garment (id, garment, category, rejected: the reasons, attempts, seconds). It is
appended to as garments finish and rewritten sorted by id at the end of a run.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

import numpy as np

from ..parallel import Executor, check_executor, run_tasks
from .factory import SynthConfig, garment_id, garment_task, sample_id, write_folder


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file, expected a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {out}: cannot be created ({exc.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: cannot be written")


def read_manifest(out: Path) -> dict[str, dict]:
    """Rows of ``out/manifest.jsonl`` by id (a later line for the same id wins)."""
    rows = {}
    path = Path(out) / "manifest.jsonl"
    if path.is_file():
        for line in path.read_text().splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:  # a line cut short by an interruption
                continue
            rows[row["id"]] = row
    return rows


def _pending(config: SynthConfig, out: Path, rows: dict) -> list[int]:
    """Garments of the run not finished in ``out``."""
    todo = []
    for index in range(config.count):
        gid = garment_id(config, index)
        if gid in rows and "rejected" in rows[gid]:
            continue
        ids = [sample_id(config, index, k) for k in range(config.samples_per_garment)]
        if all(i in rows and (out / i / "sample.npz").is_file() for i in ids):
            continue
        todo.append(index)
    return todo


def _existing(config: SynthConfig, out: Path, index: int) -> frozenset:
    return frozenset(i for i in (sample_id(config, index, k)
                                 for k in range(config.samples_per_garment))
                     if (out / i / "sample.npz").is_file())


def synthesize(config: SynthConfig, out, *, workers: int = 1, executor: Executor = "local",
               ray_address: str | None = None, quiet: bool = False) -> dict:
    """Make (or finish) a dataset in ``out``: the samples, the manifest and ``preview.png``.

    Returns the run's summary: garments and samples made and skipped, rejections, seconds and
    samples per hour. A second run into a folder that a run is writing is refused.
    """
    out = Path(out)
    check_executor(workers, executor)
    _check_out(out)
    with _lock(out):
        return _synthesize(config, out, workers=workers, executor=executor,
                           ray_address=ray_address, quiet=quiet)


@contextlib.contextmanager
def _lock(out: Path):
    """Hold ``out/.lock`` for the run: a second run into the same folder is refused (their
    samples would be the same, but their work would be done twice)."""
    import fcntl

    fh = open(out / ".lock", "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise ValueError(f"--out {out}: another synth run is writing to it") from None
    try:
        yield
    finally:
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()


def _synthesize(config, out, *, workers, executor, ray_address, quiet) -> dict:
    from tqdm import tqdm

    from ..io import atomic_path

    record_run(config, out)
    rows = read_manifest(out)
    todo = _pending(config, out, rows)
    t0 = time.perf_counter()
    made = rejected = 0
    tasks = run_tasks(garment_task, [(config, i, _existing(config, out, i)) for i in todo],
                      workers=workers, executor=executor, ray_address=ray_address)
    bar = tqdm(total=len(todo), desc=f"synth {config.category}", unit="garment", disable=quiet)
    with open(out / "manifest.jsonl", "a") as manifest:
        for task_rows, files in tasks:
            for sid, sample in files.items():
                write_folder(out / sid, sample)
            made += len(files)
            rejected += sum("rejected" in r for r in task_rows)
            for r in task_rows:
                rows[r["id"]] = r
                manifest.write(json.dumps(r, sort_keys=True) + "\n")
            manifest.flush()
            bar.update(1)
            bar.set_postfix(samples=made, rejected=rejected)
    bar.close()
    seconds = time.perf_counter() - t0
    with atomic_path(out / "manifest.jsonl") as tmp:
        tmp.write_text("".join(json.dumps(rows[k], sort_keys=True) + "\n" for k in sorted(rows)))
    ids = [sample_id(config, i, k) for i in range(config.count)
           for k in range(config.samples_per_garment)]
    present = [i for i in ids if (out / i / "sample.npz").is_file()]
    if present:
        write_preview(out, present[:: max(1, len(present) // 6)][:6])
    return {"category": config.category, "garments": config.count,
            "garments_run": len(todo), "samples_made": made, "rejected": rejected,
            "samples_total": len(present), "seconds": seconds,
            "samples_per_hour": made / seconds * 3600 if seconds > 0 and made else 0.0}


def record_run(config: SynthConfig, out: Path) -> None:
    """Add the run to ``out/synth.json`` (``runs``: per category and seed the command that
    makes it, the code's revision and the date; a later run of the same category and seed, which
    resumes or extends it, replaces its entry and keeps the revisions that made the garments
    already there in ``earlier_revisions``)."""
    import datetime

    from .. import __version__
    from ..io import code_revision, read_json_file, write_json

    path = out / "synth.json"
    runs = read_json_file(path, str(path))["runs"] if path.is_file() else []
    key = (config.category, config.seed)
    earlier = {rev for r in runs if (r["category"], r["seed"]) == key
               for rev in [r.get("revision"), *r.get("earlier_revisions", [])] if rev}
    runs = [r for r in runs if (r["category"], r["seed"]) != key]
    revision = code_revision()
    run = {"category": config.category, "seed": config.seed, "command": config.command(out),
           "revision": revision, "warpgarment": __version__,
           "date": datetime.date.today().isoformat()}
    if earlier - {revision}:
        run["earlier_revisions"] = sorted(earlier - {revision})
    runs.append(run)
    write_json(path, {"runs": sorted(runs, key=lambda r: (r["category"], r["seed"]))})


def read_runs(data, category: str) -> list[dict]:
    """The runs of ``category`` that ``data/synth.json`` records (none for a folder made before
    runs were recorded)."""
    from ..io import read_json_file

    path = Path(data) / "synth.json"
    if not path.is_file():
        return []
    return [r for r in read_json_file(path, str(path)).get("runs", [])
            if r.get("category") == category]


def write_preview(out: Path, ids: list[str]) -> None:
    """``out/preview.png``: per sample a row of normal map, mask, front and back part maps and
    the front xyz map."""
    import cv2

    from ..render import contact_sheet, save_png
    from .sample import read_sample

    tiles = []
    for sid in ids:
        s = read_sample(out / sid)
        normal = cv2.cvtColor(cv2.imread(str(out / sid / "normal.png")), cv2.COLOR_BGR2RGB)
        mask = np.repeat(s["mask"][..., None].astype(np.uint8) * 255, 3, axis=2)

        def parts(p):
            img = cv2.applyColorMap((p.astype(np.int32) * 15 % 256).astype(np.uint8),
                                    cv2.COLORMAP_JET)
            img[p == 0] = 0
            return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

        xyz = s["front_xyz"].astype(np.float32)
        fg = s["front_parts"] > 0
        lo, hi = xyz[fg].min(0), xyz[fg].max(0)
        xyz_img = np.zeros_like(xyz)
        xyz_img[fg] = (xyz[fg] - lo) / np.maximum(hi - lo, 1e-6)
        row = [normal, mask, parts(s["front_parts"]), parts(s["back_parts"]),
               (xyz_img * 255).astype(np.uint8)]
        tile = np.concatenate(row, axis=1)
        cv2.putText(tile, sid, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                    cv2.LINE_AA)
        tiles.append(tile)
    save_png(out / "preview.png", contact_sheet(tiles, columns=1))
