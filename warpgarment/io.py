"""File helpers: atomic writes and mesh files."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np


GARMENT_STATES = ("settled", "fitted")
"""The states a fitted garment is written in: at rest on the still body (``settled.ply``), and as
the image shows it after both fitting stages (``garment.ply``); a fit's USD stage holds both as
the variants of its garment's ``state`` variant set."""

_umask: list = []


def umask() -> int:
    """The process's file-creation mask (read once)."""
    if not _umask:
        current = os.umask(0o022)
        os.umask(current)
        _umask.append(current)
    return _umask[0]


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (same suffix); move it into place on success.

    The parent folder is created. On an exception the temporary file is removed and ``path`` is
    left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes 0600; outputs get the usual mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def atomic_folder(path):
    """Yield a temporary folder beside ``path``; on success it replaces ``path`` (an existing
    folder there is removed first). On an exception the temporary folder is removed and ``path``
    is left as it was."""
    import shutil

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~umask())  # mkdtemp makes 0700; outputs get the usual mode
        if path.exists():
            shutil.rmtree(path)
        tmp.rename(path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def ply_bytes(vertices, faces) -> bytes:
    """Binary little-endian PLY of a triangle mesh (float32 positions); the bytes depend only on
    the inputs, so the same mesh always gives the same file."""
    v = np.ascontiguousarray(vertices, dtype="<f4")
    f = np.asarray(faces, dtype=np.int64)
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
    rows = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rows["n"] = 3
    rows["i"] = f
    return header.encode("ascii") + v.tobytes() + rows.tobytes()


def write_ply(path, vertices, faces) -> None:
    """:func:`ply_bytes` written atomically to ``path``."""
    data = ply_bytes(vertices, faces)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def json_text(data: dict) -> str:
    """The project's JSON layout: sorted keys, two-space indent, a final newline."""
    import json

    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def write_json(path, data: dict) -> None:
    """JSON file, written atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json_text(data))


def read_json_file(path, name: str, error=ValueError):
    """The parsed JSON of the file ``path``; ``error`` with a message starting with ``name``
    (the input as the user knows it) if the file is missing, not text or not JSON."""
    import json

    path = Path(path)
    if not path.is_file():
        raise error(f"{name}: no such file")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise error(f"{name}: not JSON ({exc.msg} at line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise error(f"{name}: not a text file") from None


def code_revision() -> str | None:
    """The git commit of the checkout this package runs from ("+dirty" when its tracked files
    differ from it), or None outside a git checkout."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


def record_card_eval(weights_dir: Path, category: str, weights, result: dict,
                     command: str) -> None:
    """Add an evaluation's ``result`` and its ``command`` to the card (``.json``) beside the
    weights (``weights``; None: the shipped ``weights_dir/<category>.safetensors``)."""
    import json

    path = (Path(weights) if weights is not None else
            Path(weights_dir) / f"{category}.safetensors").with_suffix(".json")
    card = json.loads(path.read_text()) if path.is_file() else {"category": category}
    card.setdefault("eval", []).append({**result, "command": command})
    write_json(path, card)


def read_weights(path, *, weights_dir: Path, category: str, kind: str, what: str,
                 command: str) -> tuple[dict, dict, dict]:
    """(tensors, metadata, card) of a safetensors weights file: ``path`` or the shipped
    ``weights_dir/<category>.safetensors``. ``kind`` is the metadata key the file's writer
    stores its JSON under, ``what`` names the model in errors ("ISP prior"), ``command`` the
    command that trains it; the card is the JSON beside the weights (empty if none). Raises
    FileNotFoundError for a missing file and ValueError for one of another kind or category."""
    import json

    from safetensors import safe_open
    from safetensors.torch import load_file

    path = Path(path) if path is not None else Path(weights_dir) / f"{category}.safetensors"
    if not path.is_file():
        shipped = sorted(p.stem for p in Path(weights_dir).glob("*.safetensors"))
        raise FileNotFoundError(f"{what} weights for {category!r}: {path} does not exist "
                                f"(shipped: {shipped}; train them with warpgarment {command})")
    with safe_open(str(path), framework="pt") as f:
        meta = json.loads((f.metadata() or {}).get(kind, "null"))
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: not {what} weights (no {kind!r} metadata)")
    if meta["category"] != category:
        raise ValueError(f"{path}: holds the {meta['category']!r} {what}, not {category!r}")
    card_path = path.with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.is_file() else {}
    return load_file(str(path)), meta, card


def _numpy_safe_globals() -> list:
    """What a torch file's pickle needs to rebuild numpy arrays and scalars, nothing else."""
    found = [np.ndarray, np.dtype, np.zeros(1).__reduce__()[0], np.float64(1).__reduce__()[0]]
    for t in (np.float16, np.float32, np.float64, np.int8, np.int16, np.int32, np.int64,
              np.uint8, np.uint16, np.uint32, np.uint64, np.bool_, np.str_, np.bytes_):
        found.append(type(np.dtype(t)))
    return found


def load_torch(path):
    """A torch file's content, read with ``torch.load(weights_only=True)`` and numpy's array and
    scalar types allowed explicitly: tensors, containers, numbers, strings and numpy arrays come
    back; a file that names any other class or function raises ``pickle.UnpicklingError``
    before anything of it runs."""
    import torch

    with torch.serialization.safe_globals(_numpy_safe_globals()):
        return torch.load(path, map_location="cpu", weights_only=True)
