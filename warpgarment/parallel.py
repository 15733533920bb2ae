"""Running many independent tasks: in this process, in local worker processes, or on a Ray
cluster. The data factory (``synth``), batch fitting (``fit --batch``) and ``eval`` share it.

A local worker uses one torch thread (W workers on W cores, instead of W x cores threads fighting)
and, on Linux, ends when the process that started it does, so an interrupted run leaves no
workers computing for nobody. On Ray each task asks for one CPU.
"""

from __future__ import annotations

import os
from typing import Callable, Iterable, Iterator, Literal

Executor = Literal["local", "ray"]


EXECUTORS = ("local", "ray")
"""Where a command's tasks run: local processes, or a Ray cluster."""


def check_executor(workers: int, executor: str) -> None:
    if int(workers) != workers or workers < 1:
        raise ValueError(f"--workers {workers!r}: expected at least 1")
    if executor not in EXECUTORS:
        raise ValueError(f"--executor {executor!r}: expected one of {', '.join(EXECUTORS)}")


def run_tasks(fn: Callable, calls: Iterable[tuple], *, workers: int = 1,
              executor: Executor = "local", ray_address: str | None = None) -> Iterator:
    """Yield ``fn(*args)`` for every ``args`` of ``calls``, in the order they finish.

    ``fn`` and its arguments must be picklable (a module-level function) unless the run stays
    in this process (``workers=1``, local). An exception of a task is raised here."""
    check_executor(workers, executor)
    calls = list(calls)
    if executor == "ray":
        yield from _ray(fn, calls, ray_address)
    elif workers <= 1:
        for args in calls:
            yield fn(*args)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                 initializer=_worker_init) as pool:
            futures = [pool.submit(fn, *args) for args in calls]
            for f in as_completed(futures):
                yield f.result()


def _worker_init() -> None:
    import signal
    import sys

    import torch

    torch.set_num_threads(1)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except OSError:
            pass


def _ray(fn, calls, address):
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray: ray is not installed (pip install -e \".[ray]\")") \
            from None
    address = address or os.environ.get("RAY_ADDRESS") or None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    try:
        remote = ray.remote(num_cpus=1)(fn)
        pending = [remote.remote(*args) for args in calls]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()
