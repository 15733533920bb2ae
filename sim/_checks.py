"""Input validation shared by the package: clear ``ValueError``s that name the input."""

from __future__ import annotations

import numpy as np
import torch


def as_float_array(value, name: str, *, columns: int) -> np.ndarray:
    """``value`` as a float64 numpy array of shape (N, columns), finite everywhere."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a numeric (N, {columns}) array ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != columns:
        raise ValueError(f"{name}: expected shape (N, {columns}), got {tuple(arr.shape)}")
    if not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise ValueError(f"{name}: contains NaN or inf (first at row {bad})")
    return arr


def as_faces(value, name: str, *, vertex_count: int) -> np.ndarray:
    """Triangle indices as an int32 (F, 3) array, each in [0, vertex_count), no repeats in a row."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    arr = np.asarray(value)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected triangles of shape (F, 3), got {tuple(arr.shape)}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: has no faces")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or not np.all(arr == np.round(arr)):
            raise ValueError(f"{name}: expected integer vertex indices, got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi >= vertex_count:
        raise ValueError(f"{name}: vertex index out of range [0, {vertex_count}): min {lo}, max {hi}")
    repeated = (arr[:, 0] == arr[:, 1]) | (arr[:, 1] == arr[:, 2]) | (arr[:, 0] == arr[:, 2])
    if repeated.any():
        raise ValueError(f"{name}: face {int(np.flatnonzero(repeated)[0])} repeats a vertex index")
    return arr.astype(np.int32)


def as_positions(x, name: str, *, vertex_count: int) -> torch.Tensor:
    """Positions as a contiguous (V, 3) float32/float64 CPU tensor, keeping float dtypes.

    Integer and other float inputs become float32; numpy arrays become tensors (no copy where
    possible). Gradients flow through when ``x`` is a tensor that requires them.
    """
    if not isinstance(x, torch.Tensor):
        x = torch.as_tensor(np.asarray(x))
    if x.dtype not in (torch.float32, torch.float64):
        x = x.to(torch.float32)
    if x.device.type != "cpu":
        raise ValueError(f"{name}: expected a CPU tensor, got device {x.device}")
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name}: expected shape ({vertex_count}, 3), got {tuple(x.shape)}")
    if x.shape[0] != vertex_count:
        raise ValueError(f"{name}: expected {vertex_count} vertices, got {x.shape[0]}")
    finite = torch.isfinite(x.detach())
    if not bool(finite.all()):
        bad = int(torch.nonzero(~finite.all(dim=1))[0, 0])
        raise ValueError(f"{name}: contains NaN or inf (first at vertex {bad})")
    return x.contiguous()
