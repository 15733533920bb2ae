"""Training data of the deformation model D, from a ``warpgarment synth`` folder and a category's
shape prior: per sample, the network's input images and, on a UV lattice of the prior's domain
(both sides), the skinned prototype, its projections into the front and back views, and the
truth (whether the garment covers each lattice point, and where that point is).

Everything 3D is in the sample camera's frame (origin at its target, x right, y up, z toward the
viewer): the normal map is in that frame, so the network predicts displacements in it too.

The table is built once per (category, data folder, prior) and kept as ``.npy`` files in a work
folder (memory-mapped while training); a rebuild happens only when its key changes.

Dimensions: N samples, S = 2 sides, Q lattice points per side, H x W image (``IMAGE_SIZE``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..body.types import translated  # noqa: F401  (re-exported: readers import it here)
from ..isp.data import SIDES, interpolate_in_faces, to_layout
from ..parallel import Executor, run_tasks

IMAGE_SIZE = 128
"""Side [px] of the network's input images (the factory renders 256; see docs/DEFORM.md)."""
GRID = 64
"""Lattice points per side and axis of the training targets."""
CHANNELS = 12
"""Input channels: normal map (3) and mask (1), front body parts and xyz (4), back (4)."""
TABLE_CHUNK = 32
"""Samples a task of :func:`build_table` makes (then written and recorded as done)."""

_CANON: dict = {}


def canonical_field():
    """The skinning field of the canonical body (built once per process)."""
    if "field" not in _CANON:
        from ..body import body_model
        from ..isp.skinning import SkinningField

        _CANON["field"] = SkinningField(body_model("anny").body())
    return _CANON["field"]


def sample_body(sample: dict):
    """The posed body of a sample (``read_sample``'s dict): Anny at its shape and pose, moved by
    the root offset."""
    from ..body import body_model

    spec = sample["body"]
    if spec.get("backend") != "anny":
        raise ValueError(f"body.json: backend {spec.get('backend')!r}; the training data is Anny's")
    body = body_model("anny").body(shape=spec["shape"], pose=spec["pose"])
    return translated(body, np.asarray(spec.get("offset", (0.0, 0.0, 0.0)), np.float64))


def resize(image: np.ndarray, size: int = IMAGE_SIZE) -> np.ndarray:
    """(H, W, C) or (H, W) float image -> size x size by area averaging."""
    import cv2

    img = np.asarray(image, np.float32)
    if img.shape[0] == size and img.shape[1] == size:
        return img
    return cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)


def input_images(normals: np.ndarray, mask: np.ndarray, body_stack: np.ndarray,
                 size: int = IMAGE_SIZE) -> np.ndarray:
    """The network's input (CHANNELS, size, size) float32 from a normal map (H, W, 3), its mask
    (H, W) and the body maps (``BodyMaps.stacked()``, (2, 4, H, W))."""
    n = np.where(np.asarray(mask, bool)[..., None], normals, 0.0)
    chans = [np.moveaxis(resize(n, size), -1, 0), resize(mask.astype(np.float32), size)[None]]
    for view in body_stack:
        chans.append(np.moveaxis(resize(np.moveaxis(view, 0, -1), size), -1, 0))
    return np.concatenate(chans).astype(np.float32)


def normalised_pixels(camera, points: np.ndarray) -> np.ndarray:
    """Projections of points (Q, 3) [m, world] in ``grid_sample``'s coordinates (-1 to 1 across
    the image, pixel centres at half-integers; ``align_corners=False``), (Q, 2)."""
    px = camera.project(points)
    return np.stack([2 * px[:, 0] / camera.width - 1, 2 * px[:, 1] / camera.height - 1], -1)


def bilinear_map(values: np.ndarray, domain: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a lattice map (R, R, C) over ``domain`` (row 0 at the top, as
    :func:`warpgarment.isp.data.lattice`) at UV points (Q, 2), (Q, C); clamped at the border."""
    res = values.shape[0]
    lo, hi = np.asarray(domain, np.float64)
    col = (uv[:, 0] - lo[0]) / (hi[0] - lo[0]) * res - 0.5
    row = (hi[1] - uv[:, 1]) / (hi[1] - lo[1]) * res - 0.5
    c0 = np.clip(np.floor(col).astype(np.int64), 0, res - 2)
    r0 = np.clip(np.floor(row).astype(np.int64), 0, res - 2)
    fc = np.clip(col - c0, 0, 1)[:, None]
    fr = np.clip(row - r0, 0, 1)[:, None]
    v = values
    return ((1 - fr) * ((1 - fc) * v[r0, c0] + fc * v[r0, c0 + 1]) +
            fr * ((1 - fc) * v[r0 + 1, c0] + fc * v[r0 + 1, c0 + 1]))


@dataclass
class Table:
    """D's training table (arrays may be memory-mapped)."""

    ids: list[str]
    splits: np.ndarray        # (N,) str
    images: np.ndarray        # (N, CHANNELS, H, W) float16, ground-truth normals
    estimated: np.ndarray     # (N, 4, H, W) float16: corrupt_normals' normal map and mask
    skin: np.ndarray          # (N, S, Q, 3) float32: skinned prototype, camera frame [m]
    pix_front: np.ndarray     # (N, S, Q, 2) float32: its projection, front view
    pix_back: np.ndarray      # (N, S, Q, 2) float32: back view
    occupied: np.ndarray      # (N, S, Q) bool: the garment covers the point
    positions: np.ndarray     # (N, S, Q, 3) float32: the point on the deformed garment
    uv: np.ndarray            # (S, Q, 2) float32: the lattice [m]
    domain: np.ndarray        # (2, 2)

    def __len__(self) -> int:
        return len(self.ids)


_ARRAYS = ("images", "estimated", "skin", "pix_front", "pix_back", "occupied", "positions")


def sample_targets(sample: dict, prior, body, grid: int = GRID, binding=None, *,
                   corrupt_seed: int | None = None, image_size: int = IMAGE_SIZE,
                   errors: str = "estimator"):
    """One sample's row of the table (a dict of the :class:`Table` arrays without N); its
    estimated normals drawn with ``corrupt_seed`` from the family ``errors``."""
    from ..render import Camera, body_maps
    from ..synth.corrupt import estimated_normals

    camera = Camera.from_dict(sample["camera"])
    uv = prior.lattice(grid).reshape(-1, 2)
    if binding is None:
        binding = prototype_binding(prior, grid)
    posed = binding.pose(body).reshape(len(SIDES), -1, 3)
    if "front_parts" in sample:  # the factory rendered them
        from ..render.render import BodyMaps

        maps = BodyMaps(sample["front_parts"], sample["front_xyz"].astype(np.float32),
                        sample["back_parts"], sample["back_xyz"].astype(np.float32)).stacked()
    else:
        maps = body_maps(body, camera).stacked()
    row = {"images": input_images(sample["normals"], sample["mask"], maps, image_size)}
    if corrupt_seed is not None:
        est_n, est_m = estimated_normals(sample["normals"], sample["mask"],
                                         np.random.default_rng(corrupt_seed), errors=errors)
        row["estimated"] = input_images(est_n, est_m, maps, image_size)[:4]
    back = camera.turned()
    row["skin"] = np.stack([camera.to_camera(p) for p in posed]).astype(np.float32)
    row["pix_front"] = np.stack([normalised_pixels(camera, p) for p in posed]).astype(np.float32)
    row["pix_back"] = np.stack([normalised_pixels(back, p) for p in posed]).astype(np.float32)
    canon = "canon_face_uv" in sample  # a garment cut into the canonical panels
    prefix = "canon_" if canon else ""
    names = [str(n) for n in sample[prefix + "panel_names"]]
    panel_ids = sample[prefix + "panel_ids"]
    faces = sample["faces"]
    face_uv = to_layout(sample[prefix + "face_uv"], panel_ids, names)
    pos = sample["positions"].astype(np.float64)
    side_of_panel = (np.asarray(sample["canon_panel_sides"]) if canon else
                     np.array([panel_side(n, sample["category"]) for n in names]))
    occ, xyz = [], []
    for side in SIDES:
        sel = np.flatnonzero(side_of_panel[panel_ids] == side)
        x, hit = interpolate_in_faces(uv, face_uv[sel], pos[faces[sel]])
        occ.append(hit)
        xyz.append(np.where(hit[:, None], camera.to_camera(x), 0.0))
    row["occupied"] = np.stack(occ)
    row["positions"] = np.stack(xyz).astype(np.float32)
    return row


def panel_side(name: str, category: str) -> int:
    """+1 for a front panel, -1 for a back panel (the synth data's panel names)."""
    if name.startswith("front"):
        return 1
    if name.startswith("back"):
        return -1
    raise ValueError(f"panel {name!r} of a {category}: neither a front nor a back panel")


def prototype_binding(prior, grid: int = GRID, prototype=None):
    """A prototype (the prior's, or ``prototype``: a :class:`~.predict.Prototype`) at the
    lattice points of both sides of the prior's domain, bound to the canonical skinning field:
    ``binding.pose(body)`` is (S * Q, 3)."""
    if prototype is None:
        maps, domain = prior.prototype()[0], prior.domain
    else:
        maps, domain = prototype.maps, prototype.domain
    uv = prior.lattice(grid).reshape(-1, 2)
    pts = np.concatenate([bilinear_map(maps[s], domain, uv) for s in range(len(SIDES))])
    return canonical_field().bind(pts)


def _identity(category: str, prior, grid: int, image_size: int, errors: str) -> list:
    """What every row of a table depends on besides its sample (the errors' family only where
    it is not the default, so that a table of it keeps its key)."""
    out = [category, grid, image_size, prior.domain.tolist()]
    return out if errors == "estimator" else out + [errors]


def table_key(rows: list[dict], category: str, prior, grid: int,
              image_size: int = IMAGE_SIZE, errors: str = "estimator") -> str:
    """What the table depends on: the samples' manifest rows, the prior's prototype, the
    lattice, the image size and the family of the estimated normals' errors (other categories'
    samples in the same folder do not change it)."""
    h = hashlib.sha256()
    h.update(json.dumps(rows, sort_keys=True).encode())
    h.update(np.ascontiguousarray(prior.prototype()[0]).tobytes())
    h.update(json.dumps(_identity(category, prior, grid, image_size, errors)).encode())
    return h.hexdigest()[:16]


def _row_keys(rows: list[dict], category: str, prior, grid: int, image_size: int,
              errors: str) -> list[str]:
    """One key per row: what its table row depends on (the row, the prior's prototype, the
    lattice, the image size and the errors' family)."""
    common = hashlib.sha256()
    common.update(np.ascontiguousarray(prior.prototype()[0]).tobytes())
    common.update(json.dumps(_identity(category, prior, grid, image_size, errors)).encode())
    out = []
    for r in rows:
        h = common.copy()
        h.update(json.dumps(r, sort_keys=True).encode())
        out.append(h.hexdigest()[:16])
    return out


def _reuse_rows(folder: Path, rows: list[dict], keys: list[str], arrays: dict,
                done: np.ndarray, category: str, prior, grid: int, image_size: int,
                errors: str) -> int:
    """Copy into the table being built (``arrays``, ``done``) the rows that another finished
    or partial table of the same workdir already holds for the same samples, prior, lattice and
    image size (and of the workdirs beside it: ``DATA/deform_*``), so that a dataset grown by a
    second ``synth`` run does not rebuild its old rows.
    A table records its rows' keys (``rows.json``); one written before it did is recognised
    when it is a table of the first N of ``rows`` (:func:`table_key` of them). Returns the rows
    copied."""
    index = {k: i for i, k in enumerate(keys)}
    copied = 0
    # this workdir's tables, then those of the other workdirs beside it (``DATA/deform_*``)
    others = sorted(folder.parent.glob("table-*")) + sorted(
        p for p in folder.parent.parent.glob("*/table-*") if p.parent != folder.parent)
    for other in others:
        if other == folder or not (other / "done.npy").is_file():
            continue
        if (other / "rows.json").is_file():
            theirs = json.loads((other / "rows.json").read_text())
        else:
            n = int(other.name.rsplit("-", 1)[-1]) if other.name.rsplit("-", 1)[-1].isdigit() \
                else -1
            if not 0 < n <= len(rows) or other.name != (
                    f"table-{table_key(rows[:n], category, prior, grid, image_size, errors)}-{n}"):
                continue
            theirs = keys[:n]
        their_done = np.load(other / "done.npy")
        pairs = [(index[k], j) for j, k in enumerate(theirs)
                 if k in index and j < len(their_done) and their_done[j] and not done[index[k]]]
        if not pairs:
            continue
        mine, src = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        for name, a in arrays.items():
            a[mine] = np.load(other / f"{name}.npy", mmap_mode="r")[src]
        done[mine] = True
        copied += len(pairs)
    return copied


def sample_rows(data: Path, category: str, splits=None) -> list[dict]:
    """The manifest rows of a category's samples (sorted by id), optionally of some splits."""
    from ..synth import read_manifest

    rows = read_manifest(Path(data))
    out = [r for r in sorted(rows.values(), key=lambda r: r["id"])
           if r.get("category") == category and "rejected" not in r
           and (splits is None or r.get("split") in splits)
           and (Path(data) / r["id"] / "sample.npz").is_file()]
    return out


_BINDING: dict = {}
"""The prototype binding of the table a process is making rows of (:func:`_table_rows`):
{table key: binding}, made once per process (seconds, and too large to send to workers)."""


def _table_rows(data: Path, todo: list[tuple[int, str]], prior, grid: int, key: str,
                image_size: int, errors: str) -> list[tuple[int, dict]]:
    """Table rows of some samples (index, sample id): [(index, row)] (a task of
    :func:`build_table`, whose table is ``key``)."""
    from ..synth.sample import read_sample

    if key not in _BINDING:
        _BINDING.clear()
        _BINDING[key] = prototype_binding(prior, grid)
    binding = _BINDING[key]
    out = []
    for i, sample_id in todo:
        sample = read_sample(data / sample_id)
        out.append((i, sample_targets(
            sample, prior, sample_body(sample), grid, binding,
            corrupt_seed=int(hashlib.sha256(sample_id.encode()).hexdigest()[:8], 16),
            image_size=image_size, errors=errors)))
    return out


def build_table(data, category: str, prior, workdir, *, grid: int = GRID,
                image_size: int = IMAGE_SIZE, splits=None, limit: int | None = None,
                errors: str = "estimator", progress: bool = True, workers: int = 1,
                executor: Executor = "local", ray_address: str | None = None) -> Table:
    """D's table of the category's samples in ``data`` (cached in ``workdir``; resumes an
    interrupted build); each sample's estimated normals carry the errors of the family
    ``errors`` (:data:`~warpgarment.synth.corrupt.ERRORS`). The rows are made in chunks of
    :data:`TABLE_CHUNK` samples by ``workers`` processes (or on a Ray cluster,
    :func:`~warpgarment.parallel.run_tasks`)."""
    from tqdm import tqdm

    from ..io import atomic_path

    data, workdir = Path(data), Path(workdir)
    rows = sample_rows(data, category, splits)
    if limit is not None:
        rows = rows[:limit]
    if not rows:
        raise ValueError(f"--data {data}: no {category} samples" +
                         (f" in the {'/'.join(splits)} split" if splits else ""))
    from ..synth.corrupt import ERRORS

    if errors not in ERRORS:
        raise ValueError(f"errors {errors!r}: expected one of {', '.join(ERRORS)}")
    key = table_key(rows, category, prior, grid, image_size, errors) + f"-{len(rows)}"
    folder = workdir / f"table-{key}"
    folder.mkdir(parents=True, exist_ok=True)
    n, q = len(rows), grid * grid
    shapes = {"images": ((n, CHANNELS, image_size, image_size), np.float16),
              "estimated": ((n, 4, image_size, image_size), np.float16),
              "skin": ((n, 2, q, 3), np.float32), "pix_front": ((n, 2, q, 2), np.float32),
              "pix_back": ((n, 2, q, 2), np.float32), "occupied": ((n, 2, q), np.bool_),
              "positions": ((n, 2, q, 3), np.float32)}
    done_path = folder / "done.npy"
    arrays = {}
    for name, (shape, dtype) in shapes.items():
        path = folder / f"{name}.npy"
        mode = "r+" if path.is_file() else "w+"
        arrays[name] = np.lib.format.open_memmap(path, mode=mode, dtype=dtype, shape=shape)
    done = np.load(done_path) if done_path.is_file() else np.zeros(n, bool)
    keys = _row_keys(rows, category, prior, grid, image_size, errors)
    if not (folder / "rows.json").is_file():
        with atomic_path(folder / "rows.json") as tmp:
            Path(tmp).write_text(json.dumps(keys))
    if not done.all() and _reuse_rows(folder, rows, keys, arrays, done, category, prior, grid,
                                      image_size, errors):
        for a in arrays.values():
            a.flush()
        with atomic_path(done_path) as tmp, open(tmp, "wb") as f:
            np.save(f, done)
    todo = np.flatnonzero(~done)
    if len(todo):
        chunks = [todo[k:k + TABLE_CHUNK] for k in range(0, len(todo), TABLE_CHUNK)]
        calls = [(data, [(int(i), rows[i]["id"]) for i in c], prior, grid, key, image_size,
                  errors) for c in chunks]
        bar = tqdm(total=len(todo), desc=f"table {category}", unit="sample",
                   disable=not progress)
        for got in run_tasks(_table_rows, calls, workers=workers, executor=executor,
                             ray_address=ray_address):
            for i, row in got:
                for name in shapes:
                    arrays[name][i] = row[name]
                done[i] = True
            for a in arrays.values():
                a.flush()
            with atomic_path(done_path) as tmp, open(tmp, "wb") as f:
                np.save(f, done)
            bar.update(len(got))
        bar.close()
        _BINDING.clear()
    for name in shapes:
        arrays[name] = np.load(folder / f"{name}.npy", mmap_mode="r")
    uv = np.stack([prior.lattice(grid).reshape(-1, 2)] * 2).astype(np.float32)
    return Table([r["id"] for r in rows], np.array([r["split"] for r in rows]), uv=uv,
                 domain=prior.domain, **arrays)
