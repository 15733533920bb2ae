"""Warp start-up and the bridge between torch tensors and Warp arrays.

Warp is initialised lazily, on the first kernel launch, never at import. Its kernel cache lives in a
known folder: ``$WARPGARMENT_KERNEL_CACHE`` when set, otherwise ``~/.cache/warpgarment/warp`` (Warp adds a per-version subfolder),
so repeated runs (tests, CI) reuse compiled kernels.
"""

from __future__ import annotations

import contextlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import torch
import warp as wp

DEVICE = "cpu"
"""Warp device every kernel of this package runs on."""

_init_lock = threading.Lock()
_initialised = False
_pool: ThreadPoolExecutor | None = None


def kernel_cache_dir() -> Path:
    """Folder where Warp keeps compiled kernels for this package."""
    env = os.environ.get("WARPGARMENT_KERNEL_CACHE")
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "warpgarment" / "warp"


def ensure_init() -> None:
    """Initialise Warp once, quietly, with the package's kernel cache folder."""
    global _initialised
    if _initialised:
        return
    with _init_lock:
        if _initialised:
            return
        cache = kernel_cache_dir()
        cache.mkdir(parents=True, exist_ok=True)
        wp.config.kernel_cache_dir = str(cache)
        wp.config.log_level = wp.LOG_WARNING
        _quiet_init()  # every kernel of this package runs on the CPU (DEVICE)
        _initialised = True


_CUDA_WARNING = b"Could not find or load the NVIDIA CUDA driver"


def _quiet_init() -> None:
    """``wp.init()`` without the "could not load the CUDA driver" line that Warp's native code
    prints on every CPU-only machine (this package never asks for a GPU); anything else it prints
    to stderr is passed on."""
    import sys
    import tempfile

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real stderr (an embedded interpreter): nothing to filter
        wp.init()
        return
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        rest = b"".join(line for line in capture.readlines() if _CUDA_WARNING not in line)
    if rest:
        os.write(2, rest)


@contextlib.contextmanager
def torch_single_thread(active: bool = True):
    """Run torch on one thread inside the block (when ``active``), restoring the count after.

    While the simulator sweeps on two threads, torch's OpenMP workers, woken by the small tensor
    operations between sweeps, spin on the second core for a while after each one and take it
    from the sweep's worker thread."""
    if not active:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def worker_pool() -> ThreadPoolExecutor:
    """One background thread, so that two independent launches can use both CPU cores.

    Warp runs a CPU launch on the calling thread and releases the GIL while it runs.
    """
    global _pool
    if _pool is None:
        with _init_lock:
            if _pool is None:
                _pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-warp")
    return _pool


def scalar_type(dtype: torch.dtype):
    """Warp scalar type for a torch float dtype (float32 or float64)."""
    if dtype == torch.float64:
        return wp.float64
    if dtype == torch.float32:
        return wp.float32
    raise ValueError(f"expected a float32 or float64 tensor, got {dtype}")


def warp_view(t: torch.Tensor, dtype) -> wp.array:
    """Zero-copy Warp view of a contiguous CPU tensor, never aliasing torch's ``.grad``."""
    t = t.detach()
    if not t.is_contiguous():
        raise ValueError("internal: warp_view needs a contiguous tensor")
    return wp.from_torch(t, dtype=dtype, requires_grad=False)
